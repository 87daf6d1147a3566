"""The committed vehicle reference trajectories are what commonroad-vehicle-models gives.

The Rust test `crates/racesim/tests/vehicle.rs` compares the simulator's vehicle models to
`crates/racesim/tests/data/vehicle_reference.toml`; this test regenerates that file's
trajectories from the installed reference (`vehicle_dynamics_st`, `vehicle_dynamics_ks`, RK4)
and checks they match, so the file cannot drift from the reference. Skipped when the package
is absent (it is in the `dev` extra).
"""

import tomllib

import pytest

pytest.importorskip("vehiclemodels")

from vehicle_reference import (  # noqa: E402
    GOLDEN,
    KINEMATIC_SCENARIOS,
    SCENARIOS,
    kinematic_trajectory,
    trajectory,
)


def _check(saved: list[dict], scenarios: list, run) -> None:
    by_name = {s["name"]: s for s in saved}
    assert sorted(by_name) == sorted(s.name for s in scenarios)
    for sc in scenarios:
        inputs, states = run(sc)
        entry = by_name[sc.name]
        key = "inputs" if "inputs" in entry else "commands"
        assert [list(u) for u in inputs] == entry[key], sc.name
        for k, (ours, theirs) in enumerate(zip(states, entry["states"], strict=True)):
            assert ours == pytest.approx(theirs, rel=0, abs=1e-12), (sc.name, k)


def test_golden_file_matches_the_installed_reference() -> None:
    golden = tomllib.loads(GOLDEN.read_text())
    _check(golden["scenario"], SCENARIOS, trajectory)
    _check(golden["kinematic"], KINEMATIC_SCENARIOS, kinematic_trajectory)
