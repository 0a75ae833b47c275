"""evaluate, simulate, optimize and sweep give the command line's numbers, bit for bit."""

import csv
import json
import math

import numpy as np
import pamsnake
import pytest

from conftest import FAST, ROOT, cell, sets

SWEEP = """
[sim]
duration_s = 0.3
settle_s = 0.1

[sweep]
equality = true
points = 3

[sweep.variables]
h1_mm = [70.0, 130.0]
lm0_mm = [50.0, 70.0]
k_n_per_mm = [0.2, 0.6]
"""


def same(a, b):
    """Equal as floats, NaN equal to NaN."""
    return (math.isnan(a) and math.isnan(b)) or a == b


def test_evaluate_equals_sweep_results(cli, tmp_path):
    study = tmp_path / "s.toml"
    study.write_text(SWEEP)
    cli("sweep", study, "--out", tmp_path / "run", "--backend", "cpu")
    with open(tmp_path / "run" / "results.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 27
    designs = {k: np.array([float(r[k]) for r in rows]) for k in ["h1_mm", "lm0_mm", "k_n_per_mm"]}
    base = pamsnake.Scenario(FAST)
    out = pamsnake.evaluate(designs, base, backend="cpu", derive_h2=True, invalid="skip")
    skipped = [r["status"] == "skipped" for r in rows]
    assert any(skipped) and not all(skipped)
    assert list(out["status"]) == [r["status"] for r in rows]
    for i, r in enumerate(rows):
        assert out["h2_mm"][i] == float(r["h2_mm"])
        for col in pamsnake.outcome_columns()[:9]:
            assert same(out[col][i], cell(r[col])), (i, col, out[col][i], r[col])
        if r["status"] != "skipped":
            for col in ["steps", "rejected_steps", "rhs_evaluations"]:
                assert out[col][i] == int(r[col]), (i, col)
            assert out["integrator"][i] == r["integrator"]


def test_evaluate_equals_simulate_json(cli):
    designs = {"robot.h1_mm": [100.0, 140.0], "robot.links": [2, 3], "gait.amplitude_deg": [20.0, 35.5]}
    out = pamsnake.evaluate(designs, pamsnake.Scenario(FAST), backend="cpu")
    for i in range(2):
        row = {k: v[i] for k, v in designs.items()}
        j = json.loads(cli("simulate", "--json", *sets(FAST), *sets(row)).stdout)
        for col in pamsnake.outcome_columns():
            if col == "failed_at_s":
                assert j[col] is None and math.isnan(out[col][i])
                continue
            want = j[col]
            got = out[col][i]
            if want is None:
                assert math.isnan(got) or math.isinf(got)
            else:
                assert got == want, (i, col)


def test_simulate_equals_trajectory_csv(cli, tmp_path):
    scenario = pamsnake.Scenario(FAST, **{"robot.links": 3})
    traj = pamsnake.simulate(scenario, every=20)
    path = tmp_path / "t.csv"
    cli("simulate", *sets({**FAST, "robot.links": 3}), "--trajectory", path, "--every", 20)
    with open(path, newline="") as f:
        reader = csv.reader(f)
        header = next(reader)
        rows = list(reader)
    assert list(traj) == header
    assert len(traj["t_s"]) == len(rows) > 5
    for c, name in enumerate(header):
        col = traj[name]
        if name.startswith("state"):
            assert col.dtype == object
            assert list(col) == [r[c] for r in rows]
        else:
            assert col.dtype == np.float64
            assert all(same(x, cell(r[c])) for x, r in zip(col, rows)), name


def test_simulate_rk4_every(cli, tmp_path):
    over = {**FAST, "sim.integrator": "rk4"}
    traj = pamsnake.simulate(pamsnake.Scenario(over), every=200)
    path = tmp_path / "t.csv"
    cli("simulate", *sets({**FAST}), "--set", "sim.integrator=rk4", "--trajectory", path, "--every", 200)
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    assert [cell(r["vt_mm_s"]) for r in rows] == list(traj["vt_mm_s"])


TINY = {
    "search.generations": 2,
    "search.population": 6,
    "search.polish": "false",
    "sim.duration_s": 0.3,
    "sim.settle_s": 0.1,
}


def test_optimize_writes_what_the_command_writes(cli, tmp_path):
    cli("optimize", *sets(TINY), "--out", tmp_path / "cli", "--backend", "cpu", "--quiet")
    r = pamsnake.optimize(out=tmp_path / "py", overrides=TINY, backend="cpu", quiet=True)
    assert r["out"] == tmp_path / "py" and not r["interrupted"]
    assert r["evaluations"] >= 12 and r["generations"] == 2
    for name in ["evaluations.csv", "progress.csv", "best.csv"]:
        assert (tmp_path / "py" / name).read_bytes() == (tmp_path / "cli" / name).read_bytes(), name
    assert r["best"]["mean_vt_mm_s"] > 0
    assert "mean_vt_mm_s" in r["table"]


def test_sweep_writes_what_the_command_writes(cli, tmp_path):
    study = tmp_path / "s.toml"
    study.write_text(SWEEP)
    cli("sweep", study, "--out", tmp_path / "cli", "--backend", "cpu")
    r = pamsnake.sweep(study, out=tmp_path / "py", backend="cpu")
    assert r["rows"] == r["total"] == 27
    assert r["results"].read_bytes() == (tmp_path / "cli" / "results.csv").read_bytes()


def test_sweep_at_one_lane_writes_the_same_results(tmp_path):
    study = tmp_path / "s.toml"
    study.write_text(SWEEP)
    wide = pamsnake.sweep(study, out=tmp_path / "wide", backend="cpu")
    one = pamsnake.sweep(study, out=tmp_path / "one", backend="cpu", lanes=1)
    assert one["results"].read_bytes() == wide["results"].read_bytes()
    run = json.loads((tmp_path / "one" / "run.json").read_text())
    assert "scalar × 1 lanes" in json.dumps(run, ensure_ascii=False), run


def test_command_errors_are_config_errors(tmp_path):
    with pytest.raises(pamsnake.ConfigError, match="unknown key `generatoins` in \\[search\\]"):
        pamsnake.optimize(out=tmp_path / "x", overrides={"search.generatoins": 2}, backend="cpu")
    with pytest.raises(pamsnake.ConfigError, match="did you mean `h1_mm`"):
        pamsnake.optimize(out=tmp_path / "x", overrides={"robot.h1": 100.0}, backend="cpu")
    with pytest.raises(pamsnake.ConfigError, match="--seed"):
        pamsnake.optimize(out=tmp_path / "x", seed=-1, backend="cpu")
    (tmp_path / "used").mkdir()
    (tmp_path / "used" / "f").write_text("x")
    with pytest.raises(pamsnake.ConfigError, match="holds files pamsnake did not write"):
        pamsnake.optimize(out=tmp_path / "used", overrides=TINY, backend="cpu")
    with pytest.raises(pamsnake.ConfigError, match="cannot read"):
        pamsnake.sweep(tmp_path / "missing.toml", out=tmp_path / "y", backend="cpu")


def test_fit_returns_what_fit_json_holds(cli, tmp_path):
    """`pamsnake.fit` runs the command and returns its fit.json: estimates
    inside their intervals, the summary's numbers, the camera transform."""
    src = ROOT / "sweeps" / "fit"
    (tmp_path / "experiment.csv").write_bytes((src / "experiment.csv").read_bytes())
    text = (src / "fit.toml").read_text()
    text = text.replace("population = 10\ngenerations = 12", "population = 4\ngenerations = 2\npolish = 2\nuncertainty = \"linear\"")
    assert "uncertainty" in text
    study = tmp_path / "fit.toml"
    study.write_text(text)
    r = pamsnake.fit(study, out=tmp_path / "out", quiet=True)
    assert r["out"] == tmp_path / "out"
    with open(tmp_path / "out" / "fit.json") as f:
        doc = json.load(f)
    assert r["variables"] == doc["variables"]
    assert r["uncertainty"] == "linear"
    names = [v["name"] for v in r["variables"]]
    assert names == ["ground.mu_n", "ground.mu_f", "ground.mu_b", "control.kp_nm_per_rad"]
    summary = (tmp_path / "out" / "summary.txt").read_text()
    for v in r["variables"]:
        lo, hi = v["interval"]["two_sigma"]
        assert lo <= v["estimate"] <= hi
        assert f"{v['estimate']:.5f}" in summary
    assert r["trials"][0]["transform"]["frame"] == "rigid"
    assert r["command"][:2] == ["pamsnake", "fit"]
    with pytest.raises(pamsnake.ConfigError, match="names nothing this study reads"):
        study.write_text(text.replace("cm_x_mm", "cm_q_mm"))
        pamsnake.fit(study, out=tmp_path / "out2", quiet=True)
