"""pamsnake.sensitivity: the command's sensitivity.csv as columns, and the
Sobol estimates equal to SALib's on the same samples (where SALib is
installed)."""

import csv
import math

import numpy as np
import pytest

import pamsnake

VARIABLES = {"k_n_per_mm": [0.2, 0.8], "mu_b": [0.05, 0.5], "frequency_hz": [0.5, 2.0]}


def study(tmp_path, sampler="saltelli\"\ncount = 32"):
    p = tmp_path / "sa.toml"
    ranges = "\n".join(f"{k} = [{a}, {b}]" for k, (a, b) in VARIABLES.items())
    p.write_text(
        "[robot]\nlinks = 2\n[sim]\nduration_s = 0.3\nsettle_s = 0.1\n"
        f"[sweep]\nsampler = \"{sampler}\nseed = 3\n[sweep.variables]\n{ranges}\n"
    )
    return p


def test_sensitivity_returns_the_commands_file_as_columns(tmp_path, cli):
    r = pamsnake.sweep(study(tmp_path), out=tmp_path / "run", backend="cpu")
    s = pamsnake.sensitivity(r["out"], metrics=["mean_vt", "work"], resamples=200)
    assert s["metric"] == ["mean_vt"] * 3 + ["work"] * 3
    assert s["variable"] == list(VARIABLES) * 2
    assert all(0.0 <= x <= 1.5 for x in s["ST"])
    assert all(c > 0 for c in s["ST_conf"])
    assert s["base_rows"] == [32.0] * 6 and s["note"] == [""] * 6
    # The command line on the same folder writes the same file.
    before = (r["out"] / "sensitivity.csv").read_text()
    cli("sensitivity", r["out"], "--metrics", "mean_vt,work", "--resamples", "200")
    assert (r["out"] / "sensitivity.csv").read_text() == before


def test_bad_sensitivity_input_raises_config_error(tmp_path):
    with pytest.raises(pamsnake.ConfigError, match="unknown metric"):
        r = pamsnake.sweep(study(tmp_path), out=tmp_path / "run", backend="cpu")
        pamsnake.sensitivity(r["out"], metrics=["speed"])


def test_sobol_estimates_equal_salibs_on_the_same_samples(tmp_path):
    sobol = pytest.importorskip("SALib.analyze.sobol")
    r = pamsnake.sweep(study(tmp_path), out=tmp_path / "run", backend="cpu")
    s = pamsnake.sensitivity(r["out"], metrics=["mean_vt"], resamples=1000)
    with open(r["results"], newline="") as f:
        rows = sorted(csv.DictReader(f), key=lambda row: int(row["index"]))
    y = np.array([float(row["mean_vt_mm_s"]) for row in rows])
    problem = {"num_vars": 3, "names": list(VARIABLES), "bounds": list(VARIABLES.values())}
    ref = sobol.analyze(problem, y, calc_second_order=False, num_resamples=1000, seed=1)
    np.testing.assert_allclose(s["S1"], ref["S1"], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(s["ST"], ref["ST"], rtol=1e-9, atol=1e-12)
    # Bootstraps of other random draws: the same size of interval.
    for ours, theirs in [(s["S1_conf"], ref["S1_conf"]), (s["ST_conf"], ref["ST_conf"])]:
        for a, b in zip(ours, theirs):
            assert 0.7 < a / b < 1.4, (ours, theirs)


def test_morris_measures_equal_salibs_on_the_same_samples(tmp_path):
    morris = pytest.importorskip("SALib.analyze.morris")
    r = pamsnake.sweep(study(tmp_path, "morris\"\ntrajectories = 12"), out=tmp_path / "run", backend="cpu")
    s = pamsnake.sensitivity(r["out"], metrics=["mean_vt"])
    with open(r["results"], newline="") as f:
        rows = sorted(csv.DictReader(f), key=lambda row: int(row["index"]))
    y = np.array([float(row["mean_vt_mm_s"]) for row in rows])
    # SALib reads the inputs to find which variable moved and which way.
    x = np.array([[float(row[k]) for k in VARIABLES] for row in rows])
    problem = {"num_vars": 3, "names": list(VARIABLES), "bounds": list(VARIABLES.values())}
    ref = morris.analyze(problem, x, y, num_levels=4, num_resamples=1000, seed=1)
    # Both in the metric's unit per variable's whole range (Δ in the unit cube).
    for k in ["mu_star", "mu", "sigma"]:
        np.testing.assert_allclose(s[k], ref[k], rtol=1e-9, atol=1e-12)
    assert not any(math.isnan(c) for c in s["mu_star_conf"])
