# One-command entry points. Every target sets up what it needs (idempotently) first.
#   make train   set up, then train a Dreamer agent (python -m dreamer.train; TRAIN_AGENT below)
#   make test    set up, then run every test (cargo test --workspace + pytest, then the
#                determinism tests again with the ISA capped: test-portable)
#   make bench   set up, then run the simulator and agent benchmarks
#   make lint    cargo fmt --check, cargo clippy -D warnings, cargo doc -D warnings, ruff
#   make wheel   build the abi3 wheel and the sdist into dist/ (maturin)
#   make wheel-check  install them into fresh venvs as a user would (scripts/wheel_check.sh)
#   make lock    re-resolve uv.lock to the newest versions pyproject.toml allows
#
# Nothing here relies on a tool found on PATH except cargo and python3 (>= 3.11): uv is
# bootstrapped into .tools/ (a venv this Makefile owns, so PEP 668 and `pip --user` never
# matter), the Python dependencies are installed from the lock (uv.lock) into .venv, and the
# extension is built by the maturin installed there. Every tool is called by its path.
SHELL := /bin/bash
PYTHON ?= python3
VENV ?= .venv
TOOLS ?= .tools
UV_VERSION ?= 0.13.15
PY := $(VENV)/bin/python
UV := $(TOOLS)/bin/uv
# The venv links to the interpreter itself, not to whatever PATH entry (a shim, a temporary
# folder) named it, so it keeps working when PATH changes.
PYTHON_REAL := $(shell $(PYTHON) -c 'import os, sys; print(os.path.realpath(sys.executable))')
# A venv whose interpreter is gone (moved or removed) is rebuilt, not trusted by its stamps.
$(shell test -x $(PY) || rm -f $(VENV)/.deps $(VENV)/.ext)
# uv must never fetch an interpreter of its own: the venv uses the python3 this Makefile was given.
export UV_PYTHON_DOWNLOADS := never
# Every extra: the tests exercise all of them (see pyproject.toml for what each one is for).
EXTRAS := --extra train --extra video --extra sb3 --extra sweep --extra dev
# Extra arguments for the training job, e.g. make train ARGS="--agent multimodal --minutes 120".
ARGS ?=
# `make train`'s agent when ARGS names none (a --resume takes the run's own from its config.json):
# the LiDAR agent, which laps the training track within the cpu preset's 60 minutes also on a
# 2-core CPU without AMX or AVX512-BF16 (README, "The two commands"); the paper's multimodal
# agent needs about two hours there (make train ARGS="--agent multimodal --minutes 120").
TRAIN_AGENT ?= lidar
TRAIN_DEFAULTS = $(if $(filter --agent% --resume,$(ARGS)),,--agent $(TRAIN_AGENT))
# The extension is rebuilt when any of these change (and only then).
RUST_SOURCES := $(shell find crates -name '*.rs' -o -name Cargo.toml) Cargo.toml Cargo.lock

.PHONY: setup train test test-rust test-python test-portable bench lint lock clean wheel wheel-check

# uv, in a venv of our own. Falls back to `pip install --target` for a python3 without ensurepip.
$(UV):
	@$(PYTHON) -c 'import sys; sys.exit(sys.version_info < (3, 11))' || \
		{ echo "racesim needs Python >= 3.11; $(PYTHON) is $$($(PYTHON) --version)" >&2; exit 1; }
	@if $(PYTHON) -m venv $(TOOLS) 2>/dev/null; then \
		$(TOOLS)/bin/python -m pip install --quiet --disable-pip-version-check "uv==$(UV_VERSION)"; \
	else \
		rm -rf $(TOOLS); \
		$(PYTHON) -m pip install --quiet --disable-pip-version-check --target $(TOOLS)/lib "uv==$(UV_VERSION)" && \
		mkdir -p $(TOOLS)/bin && ln -sf ../lib/bin/uv $(UV); \
	fi
	@test -x $(UV) || { echo "could not bootstrap uv into $(TOOLS)" >&2; exit 1; }

# The locked Python dependencies (uv links them from its cache: fast after the first time),
# compiled to bytecode once here (uv leaves that to the first import, which cannot keep it where
# PYTHONDONTWRITEBYTECODE is set: then every process compiled torch again, ~10 s each).
$(VENV)/.deps: pyproject.toml uv.lock | $(UV)
	test -x $(PY) || $(UV) venv --quiet --clear --python $(PYTHON_REAL) $(VENV)
	$(UV) sync --quiet --locked --no-install-project --compile-bytecode $(EXTRAS) --python $(PY)
	touch $@

# The extension, built in release mode into the venv (maturin installs with uv: --uv).
$(VENV)/.ext: $(VENV)/.deps $(RUST_SOURCES)
	PATH=$(abspath $(TOOLS))/bin:$(abspath $(VENV))/bin:$$PATH VIRTUAL_ENV=$(abspath $(VENV)) \
		$(VENV)/bin/maturin develop --uv --release --quiet
	touch $@

setup: $(VENV)/.ext

# RACESIM_MAKE_TRAIN: a stopped run then names `make train ARGS="... --resume"` as its resume command.
train: setup
	RACESIM_MAKE_TRAIN=1 $(PY) -m dreamer.train $(TRAIN_DEFAULTS) $(ARGS)

test-rust:
	cargo test --workspace --quiet

test-python: setup
	$(PY) -m pytest -q --durations=15

# The bit-for-bit tests again with the ISA capped as on a CPU without AVX-512, AVX512-BF16 or AMX
# (oneDNN, ATen and MKL each read their cap; `--precision auto` then picks fp32, as there): a
# claim that holds only on the developers' CPU fails here (issue 28).
PORTABLE_ISA := ONEDNN_MAX_CPU_ISA=AVX2 ATEN_CPU_CAPABILITY=avx2 MKL_ENABLE_INSTRUCTIONS=AVX2
test-portable: setup
	$(PORTABLE_ISA) $(PY) -m pytest -q -m determinism

test: setup test-rust test-python test-portable

bench: setup
	cargo bench -p racesim
	$(PY) -m racesim.bench
	$(PY) -m dreamer.bench

lint: $(VENV)/.deps
	cargo fmt --all --check
	cargo clippy --workspace --all-targets -- -D warnings
	RUSTDOCFLAGS="-D warnings" cargo doc --workspace --no-deps --quiet
	$(VENV)/bin/ruff check python tests scripts
	$(VENV)/bin/ruff format --check python tests scripts

# What `pip install racesim` installs: one abi3 wheel (CPython >= 3.11) and the sdist, in dist/.
# The wheel is compiled in the same target dir and profile as `setup`'s extension (so it costs no
# second compile); `setup` first, as `uv sync` would otherwise leave the dev venv without racesim.
wheel: setup
	rm -f dist/racesim-*.whl dist/racesim-*.tar.gz
	$(VENV)/bin/maturin build --release --quiet --interpreter $(PY) --out dist
	$(VENV)/bin/maturin sdist --out dist

# The wheel with only its core dependencies, and ".[train]" from the sdist, each in a fresh venv.
wheel-check: wheel | $(UV)
	scripts/wheel_check.sh

# Upgrading the lock: re-resolve, then run `make test` and commit uv.lock if it passes.
lock: | $(UV)
	$(UV) lock --upgrade --python $(PYTHON)

clean:
	rm -rf $(VENV) $(TOOLS) target
