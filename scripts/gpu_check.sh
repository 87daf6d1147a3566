#!/usr/bin/env bash
# The GPU check of issue 13, one prepared run of a few minutes on one H100:
#   1. python -m dreamer.bench --device cuda --presets paper   (every variant: world-model and
#      imagination ms per update, updates/s, peak GPU memory, policy ms per env step)
#   2. a timed end-to-end run of paper-preset updates (replay sampling on the background
#      thread, pinned host-to-device copies, Agent.train_step), printed against the goal of
#      200,000 updates in 2 h (>= 27.8 updates/s; racing_dreamer took ~48 h on a V100).
# It needs only torch and numpy (no simulator: the batches are synthetic). It fails loudly,
# before measuring anything, when CUDA is absent.
#
# Usage: scripts/gpu_check.sh [OUTDIR]   (JSON rows and the log go to OUTDIR, default runs/gpu_check/)
#   UPDATES=2000 AGENTS="multimodal lidar" PYTHON=python3 scripts/gpu_check.sh
set -euo pipefail
cd "$(dirname "$0")/.."
OUTDIR=${1:-runs/gpu_check}
UPDATES=${UPDATES:-2000}
AGENTS=${AGENTS:-"multimodal lidar"}
if [[ -z "${PYTHON:-}" ]]; then
    PYTHON=python3
    [[ -x .venv/bin/python ]] && PYTHON=.venv/bin/python
fi
export PYTHONPATH="$PWD/python${PYTHONPATH:+:$PYTHONPATH}" PYTHONUNBUFFERED=1
mkdir -p "$OUTDIR"
exec > >(tee "$OUTDIR/gpu_check.log") 2>&1

"$PYTHON" - <<'PY' || { echo "gpu_check: CUDA is not available; nothing was measured" >&2; exit 1; }
import sys
import torch
if not torch.cuda.is_available():
    print(f"torch {torch.__version__}: torch.cuda.is_available() is False", file=sys.stderr)
    sys.exit(1)
p = torch.cuda.get_device_properties(0)
print(f"torch {torch.__version__}, CUDA {torch.version.cuda}, {p.name}, "
      f"{p.total_memory / 2**30:.0f} GiB, {p.multi_processor_count} SMs, "
      f"bf16 {torch.cuda.is_bf16_supported()}")
PY
command -v nvidia-smi >/dev/null && nvidia-smi --query-gpu=name,driver_version,clocks.sm,clocks.mem --format=csv

echo "== 1. per-update timings, paper preset, every variant"
# One round (a GPU machine is not shared: the rounds of a CPU bench are for a shared one).
"$PYTHON" -m dreamer.bench --device cuda --presets paper --updates 20 --rounds 1 \
    --json "$OUTDIR/bench_paper.json"

echo "== 2. timed run: $UPDATES paper-preset updates per agent, end to end"
# shellcheck disable=SC2086
"$PYTHON" -m dreamer.bench --device cuda --presets paper --agents $AGENTS \
    --timed-run "$UPDATES" --json "$OUTDIR/timed_paper.json"
echo "gpu_check: done; rows in $OUTDIR/"
