"""The pneumatic actuator from Python: its keys in Scenario and evaluate, its
metrics as arrays (NaN in PD mode), its trajectory columns, and the CLI's
numbers."""

import json

import numpy as np
import pamsnake
import pytest

AIR = {"actuator.kind": "pneumatic", "sim.duration_s": 1.0, "sim.settle_s": 0.5}
AIR_METRICS = ["air_nl", "exergy_j", "exergy_cost_of_transport", "max_pressure_kpa"]


def test_pneumatic_keys_and_metrics_as_arrays(cli):
    base = pamsnake.Scenario(AIR)
    out = pamsnake.evaluate({"supply_kpa": [150.0, 300.0], "c_dm3_s_bar": [0.05, 0.2]}, base, backend="cpu")
    assert list(out["status"]) == ["ok", "ok"]
    for col in AIR_METRICS + ["max_joint_deg"]:
        assert out[col].dtype == np.float64 and np.all(np.isfinite(out[col])), col
    assert np.all(out["max_pressure_kpa"] <= np.array([150.0, 300.0]) + 1e-9)
    # The same design through the command line gives the same numbers.
    p = cli("simulate", "--json", "--set", 'actuator.kind="pneumatic"', "--set", "sim.duration_s=1",
            "--set", "sim.settle_s=0.5", "--set", "valve.supply_kpa=150", "--set", "valve.c_dm3_s_bar=0.05")
    v = json.loads(p.stdout)
    for col in ["mean_vt_mm_s", "air_nl", "max_pressure_kpa"]:
        assert out[col][0] == v[col], col


def test_pd_designs_have_no_air_metrics():
    out = pamsnake.evaluate({"h1_mm": [100.0]}, pamsnake.Scenario({"sim.duration_s": 0.3, "sim.settle_s": 0.1}), backend="cpu")
    for col in AIR_METRICS:
        assert np.isnan(out[col][0]), col
    assert np.isfinite(out["max_joint_deg"][0])


def test_a_key_of_the_other_actuator_is_refused():
    with pytest.raises(pamsnake.ConfigError, match="read only with `actuator.kind"):
        pamsnake.Scenario({"muscle.r0_mm": 6.0})


def test_a_pneumatic_trajectory_has_pressure_columns():
    t = pamsnake.simulate(pamsnake.Scenario(AIR), every=50)
    assert "p1L_kpa" in t and "u1R" in t and "eps1L" in t
    assert t["p1L_kpa"][0] == 0.0 and t["p1L_kpa"].max() > 50.0
