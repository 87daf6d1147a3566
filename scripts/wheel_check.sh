#!/usr/bin/env bash
# What a user gets from `pip install`: the wheel and the sdist that `make wheel` put in dist/,
# each installed into a fresh venv (run by `make wheel-check` and CI's .ci/run).
#   1. the abi3 wheel with only its core dependencies (no extras): Gymnasium's env checker on
#      gymnasium.make("racesim/Race-v0"), a RaceVectorEnv stepped, and `import dreamer`,
#      `python -m dreamer.train --help` and `dreamer-train` failing with a message naming the
#      `train` extra (scripts/wheel_smoke.py core);
#   2. `pip install ".[train]"` in the unpacked sdist, which builds the extension from the
#      sdist's sources: `python -m dreamer.train --help` works (wheel_smoke.py train).
# Installs use the uv that the Makefile bootstrapped (.tools/) and its cache, with the versions
# pinned by uv.lock (the cache holds them after `make setup`).
# The sdist is compiled from its own sources in target/sdist-check/, with a cargo target dir of
# its own there, first copied from target/release so the dependencies that `make setup` compiled
# are not compiled again. Cargo hashes path crates relative to their workspace, so the sdist's
# crates and the repository's share unit names: in the repository's own target dir the sdist's
# files (dated 2006 by maturin) would look older than the repository's build and never be
# compiled, and every later `make setup` would rebuild. The unpacked sources are dated now, and
# unpacked again only when the sdist changed, so an unchanged sdist compiles nothing twice.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$PWD
uv=$root/.tools/bin/uv
python_real=$(.venv/bin/python -c 'import os, sys; print(os.path.realpath(sys.executable))')
export UV_PYTHON_DOWNLOADS=never
shopt -s nullglob
wheels=(dist/racesim-*-abi3-*.whl)
sdists=(dist/racesim-*.tar.gz)
if [[ ${#wheels[@]} -ne 1 || ${#sdists[@]} -ne 1 ]]; then
  echo "wheel_check: expected one wheel and one sdist in dist/ (make wheel), found:" \
       "${wheels[*]:-no wheel} ${sdists[*]:-no sdist}" >&2
  exit 1
fi
wheel=$root/${wheels[0]}
sdist=$root/${sdists[0]}

work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
# The locked versions of everything, as constraints (they pin, they do not add packages).
"$uv" export --quiet --locked --all-extras --no-hashes --no-emit-project \
  --format requirements-txt -o "$work/constraints.txt"

start=$SECONDS
"$uv" venv --quiet --python "$python_real" "$work/core"
"$uv" pip install --quiet --python "$work/core/bin/python" -c "$work/constraints.txt" "$wheel"
if "$uv" pip show --quiet --python "$work/core/bin/python" torch 2>/dev/null; then
  echo "wheel_check: the core install pulled in torch" >&2
  exit 1
fi
(cd "$work" && "$work/core/bin/python" "$root/scripts/wheel_smoke.py" core)
echo "wheel_check: core venv from $(basename "$wheel") in $((SECONDS - start)) s"

start=$SECONDS
check=$root/target/sdist-check
sum=$(sha256sum "$sdist" | cut -d' ' -f1)
if [[ "$(cat "$check/sdist.sha256" 2>/dev/null)" != "$sum" ]]; then
  rm -rf "$check/src" && mkdir -p "$check/src"
  tar -xzf "$sdist" -C "$check/src"
  find "$check/src" -exec touch {} +  # newer than any build of the repository's sources
  echo "$sum" > "$check/sdist.sha256"
fi
if [[ ! -d "$check/target/release" && -d target/release ]]; then
  mkdir -p "$check/target" && cp -a target/release "$check/target/release"
fi
src=("$check"/src/racesim-*/)
"$uv" venv --quiet --python "$python_real" "$work/train"
(cd "${src[0]}" && CARGO_TARGET_DIR=$check/target "$uv" pip install --quiet \
  --python "$work/train/bin/python" -c "$work/constraints.txt" \
  --build-constraint "$work/constraints.txt" ".[train]")
(cd "$work" && "$work/train/bin/python" "$root/scripts/wheel_smoke.py" train)
echo "wheel_check: \".[train]\" from $(basename "$sdist") in $((SECONDS - start)) s"
