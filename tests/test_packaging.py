"""What the package says about itself: one version, the commands it installs, its usage lines,
the CPU its benchmarks name. (Installing the wheel and the sdist into fresh venvs is CI's
`make wheel-check`, scripts/wheel_check.sh: too slow for a test.)"""

from __future__ import annotations

import importlib
import tomllib
from importlib import metadata
from pathlib import Path

import pytest

import racesim
from racesim.cpu import parse_cpuinfo

ROOT = Path(__file__).resolve().parent.parent


def _toml(name: str) -> dict:
    return tomllib.loads((ROOT / name).read_text())


def test_the_version_is_defined_once_in_the_cargo_workspace():
    cargo = _toml("Cargo.toml")["workspace"]["package"]["version"]
    project = _toml("pyproject.toml")["project"]
    assert "version" not in project and "version" in project["dynamic"]
    assert racesim.__version__ == cargo == metadata.version("racesim")
    for path in (ROOT / "python").rglob("*.py"):  # no second copy typed in Python
        assert f'"{cargo}"' not in path.read_text(), path


def test_every_script_names_a_callable_and_is_installed():
    scripts = _toml("pyproject.toml")["project"]["scripts"]
    assert set(scripts) == {"racesim-bench", "dreamer-train", "dreamer-evaluate",
                            "dreamer-experiments"}  # fmt: skip
    installed = {
        ep.name: ep.value
        for ep in metadata.entry_points(group="console_scripts")
        if ep.dist is not None and ep.dist.name == "racesim"
    }
    assert installed == scripts  # the installed metadata is this pyproject's
    for target in scripts.values():
        module, _, attr = target.partition(":")
        assert callable(getattr(importlib.import_module(module), attr)), target


@pytest.mark.parametrize("argv0", ["/any/where/racesim/bench.py", "/venv/bin/racesim-bench"])
def test_racesim_bench_usage_names_the_command_that_runs_it(argv0, monkeypatch, capsys):
    from racesim import bench

    monkeypatch.setattr("sys.argv", [argv0])
    with pytest.raises(SystemExit):
        bench.main(["--help"])
    usage = capsys.readouterr().out.splitlines()[0]
    expected = "racesim-bench" if argv0.endswith("racesim-bench") else "python -m racesim.bench"
    assert usage.startswith(f"usage: {expected} "), usage


SAPPHIRE_RAPIDS = """processor	: 0
vendor_id	: GenuineIntel
cpu family	: 6
model		: 143
model name	: Intel(R) Xeon(R) Platinum 8481C CPU @ 2.70GHz
flags		: fpu sse2 avx avx2 avx512f avx512bw avx512_bf16 amx_bf16 amx_tile amx_int8

processor	: 1
vendor_id	: GenuineIntel
"""
ZEN4 = """processor	: 0
vendor_id	: AuthenticAMD
cpu family	: 25
model		: 17
model name	: AMD EPYC 9B14
flags		: fpu avx avx2 avx512f avx512_bf16 avx512_vnni
"""
EPYC = """processor	: 0
vendor_id	: AuthenticAMD
cpu family	: 25
model		: 1
model name	: AMD EPYC 7B13
flags		: fpu sse2 avx avx2 fma
"""


def test_the_cpu_line_names_the_flags_that_decide_the_learners_path():
    amx = parse_cpuinfo(SAPPHIRE_RAPIDS, cores=2)
    assert amx.flags == {"avx2": True, "avx512f": True, "avx512_bf16": True, "amx": True}
    assert amx.describe() == (
        "Intel(R) Xeon(R) Platinum 8481C CPU @ 2.70GHz (GenuineIntel family 6 model 143), "
        "2 cores; avx2 yes, avx512f yes, avx512_bf16 yes, amx yes"
    )
    zen4 = parse_cpuinfo(ZEN4, cores=2)  # bf16 dot products without AMX tiles
    assert zen4.flags == {"avx2": True, "avx512f": True, "avx512_bf16": True, "amx": False}
    epyc = parse_cpuinfo(EPYC, cores=2)
    assert epyc.flags == {"avx2": True, "avx512f": False, "avx512_bf16": False, "amx": False}
    assert epyc.describe().endswith("avx2 yes, avx512f no, avx512_bf16 no, amx no")
    assert parse_cpuinfo("", cores=1).describe().endswith("1 cores; flags unknown")


@pytest.mark.parametrize(
    "args, want",
    [
        ("", "-m dreamer.train --agent lidar"),
        ("--seed 3", "-m dreamer.train --agent lidar --seed 3"),
        ("--agent multimodal", "-m dreamer.train --agent multimodal"),
        ("--agent=camera --minutes 5", "-m dreamer.train --agent=camera --minutes 5"),
        ("--logdir runs/x --resume", "-m dreamer.train --logdir runs/x --resume"),
    ],
)
def test_make_train_picks_the_lidar_agent_unless_told_or_resuming(args, want):
    """`make train`'s command line (make -n: printed, not run): the LiDAR agent when ARGS names
    no agent; an --agent in ARGS is the only one; a --resume gets none (the run's config.json
    holds its agent, and a different one would be refused)."""
    import os
    import shutil
    import subprocess

    make = shutil.which("make")
    if make is None:
        pytest.skip("make is not installed")
    env = {k: v for k, v in os.environ.items() if not k.startswith("MAKE")}
    out = subprocess.run(
        [make, "-n", "-s", "-C", str(ROOT), "train", f"ARGS={args}"],
        capture_output=True, text=True, env=env, timeout=60, check=True,
    ).stdout  # fmt: skip
    line = next(x for x in out.splitlines() if "-m dreamer.train" in x)
    assert " ".join(line.split()).endswith(want), line
