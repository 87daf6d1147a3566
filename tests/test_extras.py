"""`pip install racesim` alone: the simulator works, and each optional module names its extra.

The interpreter is started isolated (`-I -S`: no site-packages, no PYTHONPATH) with a path that
holds only racesim's core dependencies (numpy, gymnasium and what they need, found from the
installed metadata), linked from this venv: what a user gets from `pip install racesim`.
"""

from __future__ import annotations

import json
import subprocess
import sys
from importlib import metadata
from pathlib import Path

import pytest
from packaging.requirements import Requirement

import racesim

SOURCE_ROOT = Path(racesim.__file__).resolve().parent.parent  # python/: racesim and dreamer


def _core_distributions() -> set[str]:
    """racesim's dependency closure without extras (evaluated for this interpreter)."""
    seen: set[str] = set()
    todo = [Requirement(r) for r in metadata.requires("racesim") or []]
    while todo:
        req = todo.pop()
        if req.marker is not None and not req.marker.evaluate({"extra": ""}):
            continue
        name = metadata.distribution(req.name).metadata["Name"].lower()
        if name in seen:
            continue
        seen.add(name)
        todo += [Requirement(r) for r in metadata.requires(name) or []]
    return seen


def _top_level_entries(dist: str) -> set[Path]:
    """The files and folders a distribution installs at the top of site-packages."""
    d = metadata.distribution(dist)
    entries = set()
    for f in d.files or []:
        top = f.parts[0]
        if top.endswith((".dist-info", ".pth")) or top in ("..", "__pycache__"):
            continue
        entries.add(Path(d.locate_file(top)))
    return entries


@pytest.fixture(scope="module")
def core_site(tmp_path_factory) -> Path:
    site = tmp_path_factory.mktemp("core_site")
    dists = _core_distributions()
    assert {"numpy", "gymnasium"} <= dists and "torch" not in dists
    for dist in dists:
        for entry in _top_level_entries(dist):
            (site / entry.name).symlink_to(entry)
    return site


def _run(site: Path, code: str) -> dict:
    """Run `code` in the core-only interpreter; it prints one JSON object."""
    prelude = f"import sys, json; sys.path[:0] = [{str(site)!r}, {str(SOURCE_ROOT)!r}]\n"
    out = subprocess.run(
        [sys.executable, "-I", "-S", "-c", prelude + code],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1])


def _import_error(module: str) -> str:
    return (
        "try:\n"
        f"    import {module}\n"
        "    print(json.dumps({'error': None}))\n"
        "except ImportError as err:\n"
        "    print(json.dumps({'error': str(err)}))\n"
    )


def test_core_install_steps_the_simulator_without_optional_packages(core_site):
    result = _run(
        core_site,
        "import importlib.util, numpy as np, racesim\n"
        "env = racesim.RaceVectorEnv(2, track='training', sensors=('lidar', 'state'), seed=0)\n"
        "obs, _ = env.reset(seed=0)\n"
        "obs, r, term, trunc, info = env.step(np.tile([[0.5, 0.0]], (2, 1)).astype(np.float32))\n"
        "absent = [m for m in ('torch', 'imageio', 'stable_baselines3', 'ray')\n"
        "          if importlib.util.find_spec(m) is not None]\n"
        "print(json.dumps({'lidar': list(obs['lidar'].shape), 'reward': r.tolist(),\n"
        "                  'found_optional': absent}))\n",
    )
    assert result["found_optional"] == []  # the interpreter really lacks every extra
    assert result["lidar"] == [2, 1080]
    assert all(abs(x) < 1.0 for x in result["reward"])


@pytest.mark.parametrize(
    ("module", "extra"),
    [("racesim.sb3", "sb3"), ("dreamer", "train"), ("dreamer.train", "train")],
)
def test_module_without_its_extra_names_the_extra(core_site, module, extra):
    error = _run(core_site, _import_error(module))["error"]
    assert error is not None, f"{module} imported without its extra"
    assert f"pip install 'racesim[{extra}]'" in error


def test_video_without_its_extra_names_the_extra(core_site):
    result = _run(
        core_site,
        "import numpy as np, tempfile, os\n"
        "from racesim.video import write_frames\n"
        "frames = [np.zeros((8, 8, 3), np.uint8)] * 2\n"
        "out = {}\n"
        "for suffix in ('.gif', '.mp4'):\n"
        "    try:\n"
        "        write_frames(os.path.join(tempfile.mkdtemp(), 'v' + suffix), frames)\n"
        "        out[suffix] = None\n"
        "    except ImportError as err:\n"
        "        out[suffix] = str(err)\n"
        "print(json.dumps(out))\n",
    )
    for suffix in (".gif", ".mp4"):
        assert result[suffix] is not None and "pip install 'racesim[video]'" in result[suffix]
