"""The committed environment-level vehicle references are what commonroad-vehicle-models gives.

`crates/racesim/tests/vehicle_drift.rs` compares the simulator's single-track and drift models,
driven through the environment, to `crates/racesim/tests/data/vehicle_env_reference.toml`; this
test regenerates the file's derivative samples and single-track drives in full, and the first
0.2 s of every drift drive (its 64-substep reference integration takes about 20 s in full), from
the installed package, and checks they match. Skipped when the package is absent (it is in the
`dev` extra).
"""

import tomllib

import pytest

pytest.importorskip("vehiclemodels")

from vehicle_env_reference import (  # noqa: E402
    DRIFT_DRIVES,
    GOLDEN,
    SINGLE_TRACK_DRIVES,
    derivative_samples,
    drift_drive,
    single_track_drive,
)

DRIFT_STEPS_CHECKED = 20


@pytest.fixture(scope="module")
def golden() -> dict:
    return tomllib.loads(GOLDEN.read_text())


def test_derivative_samples_are_the_packages(golden: dict) -> None:
    saved = golden["drift_derivative"]
    fresh = derivative_samples()
    assert len(saved) == len(fresh)
    for s, f in zip(saved, fresh, strict=True):
        assert s["variant"] == f["variant"]
        assert s["state"] == f["state"] and s["input"] == f["input"]
        assert s["derivative"] == pytest.approx(f["derivative"], rel=1e-12, abs=1e-12)


@pytest.mark.parametrize(
    ("table", "drives", "run", "steps"),
    [
        ("single_track", SINGLE_TRACK_DRIVES, single_track_drive, None),
        ("drift", DRIFT_DRIVES, drift_drive, DRIFT_STEPS_CHECKED),
    ],
)
def test_drives_are_the_packages(golden: dict, table: str, drives: list, run, steps) -> None:
    by_name = {d["name"]: d for d in golden[table]}
    assert sorted(by_name) == sorted(d.name for d in drives)
    for d in drives:
        commands, states = run(d, steps)
        saved = by_name[d.name]
        assert [list(c) for c in commands] == saved["commands"][: len(commands)], d.name
        for k, (ours, theirs) in enumerate(zip(states, saved["states"], strict=False)):
            assert ours == pytest.approx(theirs, rel=0, abs=1e-12), (d.name, k)
