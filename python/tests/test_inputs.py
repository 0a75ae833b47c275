"""Inputs: dicts and DataFrames, and every kind of bad input raising the documented exception."""

import re

import numpy as np
import pamsnake
import pytest

from conftest import FAST, ROOT

BASE = pamsnake.Scenario(FAST)


def cli_message(cli, *args):
    """The message of `pamsnake …`'s error line, without `error: ` and the origin."""
    p = cli(*args, check=False)
    assert p.returncode == 2, p.stderr
    line = [l for l in p.stderr.splitlines() if l.startswith("error: ")][0]
    return line[len("error: "):]


def test_dict_of_lists_arrays_and_scalar_types():
    a = pamsnake.evaluate({"h1_mm": [100.0, 120.0]}, BASE, backend="cpu")
    b = pamsnake.evaluate({"robot.h1_mm": np.array([100, 120], dtype=np.int32)}, BASE, backend="cpu")
    c = pamsnake.evaluate({"h1_mm": np.array([100.0, 120.0], dtype=np.float32)}, BASE, backend="cpu")
    for col in pamsnake.outcome_columns():
        np.testing.assert_array_equal(a[col], b[col])
        np.testing.assert_array_equal(a[col], c[col])
    assert list(a) == pamsnake.outcome_columns()
    assert a["status"].dtype == object and a["steps"].dtype == np.int64


def test_dataframe_input():
    pd = pytest.importorskip("pandas")
    df = pd.DataFrame({"h1_mm": [100.0, 120.0, 130.0], "links": [2, 3, 4]})
    out = pamsnake.evaluate(df, BASE, backend="cpu")
    ref = pamsnake.evaluate({c: df[c].to_numpy() for c in df.columns}, BASE, backend="cpu")
    for col in pamsnake.outcome_columns():
        np.testing.assert_array_equal(out[col], ref[col])
    table = pd.DataFrame(out)
    assert list(table["status"]) == ["ok"] * 3


def test_results_do_not_depend_on_chunk_or_order():
    h1 = np.linspace(90.0, 140.0, 7)
    a = pamsnake.evaluate({"h1_mm": h1}, BASE, backend="cpu", chunk=2)
    b = pamsnake.evaluate({"h1_mm": h1[::-1]}, BASE, backend="cpu")
    np.testing.assert_array_equal(a["mean_vt_mm_s"], b["mean_vt_mm_s"][::-1])


def test_names_and_empty_designs():
    out = pamsnake.evaluate({"sim.integrator": ["stiff", "rk4"]}, BASE, backend="cpu")
    assert list(out["integrator"]) == ["stiff", "rk4"]
    empty = pamsnake.evaluate({"h1_mm": []}, BASE, backend="cpu")
    assert all(len(v) == 0 for v in empty.values())


def test_unknown_keys_say_did_you_mean(cli):
    with pytest.raises(pamsnake.ConfigError, match=r"did you mean `robot.h1_mm`") as e:
        pamsnake.evaluate({"h1": [1.0]}, BASE)
    assert e.value.origin == 'designs["h1"]'
    with pytest.raises(pamsnake.ConfigError) as e:
        pamsnake.evaluate({"robot.h1": [1.0]}, BASE)
    assert "did you mean `h1_mm`" in e.value.message
    # The command line's message for the same key.
    assert cli_message(cli, "simulate", "--set", "robot.h1=1") == f"--set robot.h1=1: {e.value.message}"
    with pytest.raises(pamsnake.ConfigError, match="did you mean"):
        pamsnake.Scenario(**{"robot.lm0": 60.0})


def test_nan_and_infinite_values(cli):
    for bad in [np.nan, np.inf]:
        with pytest.raises(pamsnake.ConfigError) as e:
            pamsnake.evaluate({"h1_mm": [100.0, bad]}, BASE)
        assert e.value.origin == 'designs["h1_mm"][1]'
        text = "nan" if np.isnan(bad) else "inf"
        assert cli_message(cli, "simulate", "--set", f"robot.h1_mm={text}") == f"--set robot.h1_mm={text}: {e.value.message}"
    with pytest.raises(ValueError, match="must be finite, not NaN"):
        pamsnake.Scenario(**{"robot.h1_mm": float("nan")})


def test_wrong_dtypes():
    with pytest.raises(pamsnake.ConfigError, match='must be a number, not "a"'):
        pamsnake.evaluate({"h1_mm": ["a", "b"]}, BASE)
    with pytest.raises(pamsnake.ConfigError, match="must be a number, not boolean true"):
        pamsnake.evaluate({"h1_mm": np.array([True])}, BASE)
    with pytest.raises(pamsnake.ConfigError, match="has dtype complex128"):
        pamsnake.evaluate({"h1_mm": np.array([1 + 2j])}, BASE)
    with pytest.raises(pamsnake.ConfigError, match="has dtype datetime64"):
        pamsnake.evaluate({"h1_mm": np.array(["2020-01-01"], dtype="datetime64[D]")}, BASE)
    with pytest.raises(pamsnake.ConfigError, match="written as an integer"):
        pamsnake.evaluate({"links": [2.0, 3.0]}, BASE)
    with pytest.raises(pamsnake.ConfigError, match="must be one of \"stiff\", \"rk4\""):
        pamsnake.evaluate({"sim.integrator": ["rk5"]}, BASE)
    with pytest.raises(pamsnake.ConfigError, match="1-D"):
        pamsnake.evaluate({"h1_mm": [[1.0, 2.0]]}, BASE)
    with pytest.raises(pamsnake.ConfigError, match="must be a mapping"):
        pamsnake.evaluate([1.0, 2.0], BASE)
    with pytest.raises(pamsnake.ConfigError, match="must be a number or a name, not a value of type dict"):
        pamsnake.evaluate({"h1_mm": np.array([{}], dtype=object)}, BASE)


def test_ragged_columns():
    with pytest.raises(pamsnake.ConfigError, match="ragged") as e:
        pamsnake.evaluate({"h1_mm": [100.0, 110.0], "w_mm": [20.0]}, BASE)
    assert e.value.origin == 'designs["w_mm"]'
    with pytest.raises(pamsnake.ConfigError):
        pamsnake.evaluate({"h1_mm": [[1.0], [1.0, 2.0]]}, BASE)


def test_invalid_designs_raise_or_skip():
    with pytest.raises(pamsnake.ConfigError, match=re.escape("exceeds h1/2")) as e:
        pamsnake.evaluate({"h1_mm": [120.0, 60.0]}, BASE)
    assert e.value.origin == "designs row 1"
    with pytest.raises(pamsnake.ConfigError) as e:
        pamsnake.evaluate({"m_kg": [0.1, -1.0]}, BASE)
    assert e.value.origin == 'designs["m_kg"][1]' and "must be positive" in e.value.message
    out = pamsnake.evaluate({"h1_mm": [120.0, 60.0]}, BASE, backend="cpu", invalid="skip")
    assert list(out["status"]) == ["ok", "skipped"]
    assert np.isnan(out["mean_vt_mm_s"][1]) and out["steps"][1] == 0
    with pytest.raises(pamsnake.ConfigError, match="derived"):
        pamsnake.evaluate({"h2_mm": [30.0]}, BASE, derive_h2=True)
    with pytest.raises(pamsnake.ConfigError, match="given twice"):
        pamsnake.evaluate({"h1_mm": [100.0], "robot.h1_mm": [100.0]}, BASE)


def test_derive_h2_is_the_papers_equality():
    out = pamsnake.evaluate({"lm0_mm": [60.0, 66.4], "ls0_mm": [15.0, 14.0]}, BASE, backend="cpu", derive_h2=True)
    np.testing.assert_array_equal(out["h2_mm"], [37.5, 40.2])


def test_bad_arguments(cli):
    with pytest.raises(pamsnake.ConfigError, match="backend must be"):
        pamsnake.evaluate({"h1_mm": [100.0]}, BASE, backend="tpu")
    with pytest.raises(pamsnake.ConfigError, match="no f32 mode") as e:
        pamsnake.evaluate({"h1_mm": [100.0]}, BASE, backend="cpu", precision="f32")
    assert cli_message(cli, "check", "--backend", "cpu", "--precision", "f32") == e.value.message
    with pytest.raises(pamsnake.ConfigError, match="threads"):
        pamsnake.evaluate({"h1_mm": [100.0]}, BASE, backend="cpu", threads=0)
    with pytest.raises(pamsnake.ConfigError, match="every"):
        pamsnake.simulate(BASE, every=0)


def test_lane_widths(cli):
    """Every lane width gives the same bits; a width the CPU lacks, or no
    width at all, is refused with the command line's message."""
    designs = {"h1_mm": np.linspace(90.0, 140.0, 7), "links": [2, 3, 2, 5, 2, 3, 2]}
    one = pamsnake.evaluate(designs, BASE, backend="cpu", lanes=1)
    widest = pamsnake.evaluate(designs, BASE, backend="cpu", lanes="auto")
    for col in pamsnake.outcome_columns():
        np.testing.assert_array_equal(one[col], widest[col])
    assert "scalar × 1 lanes" in pamsnake.describe_backend("cpu", lanes=1)
    assert pamsnake.describe_backend("cpu", lanes="auto") == pamsnake.describe_backend("cpu")
    with pytest.raises(pamsnake.ConfigError, match="3 is not a lane width") as e:
        pamsnake.evaluate(designs, BASE, backend="cpu", lanes=3)
    assert e.value.message in cli_message(cli, "simulate", "--lanes", "3")
    with pytest.raises(pamsnake.ConfigError, match="auto, 1, 2, 4 or 8"):
        pamsnake.describe_backend("cpu", lanes="wide")


def test_scenario_files_and_round_trip(cli, tmp_path):
    s = pamsnake.Scenario.from_toml(ROOT / "sweeps" / "paper-module.toml", **{"sim.duration_s": 4.0})
    assert s.get("robot.h1_mm") == s.get("h1_mm") == 111.4
    assert s.get("links") == 2 and isinstance(s.get("links"), int)
    assert s.get("sim.integrator") == "stiff"
    path = tmp_path / "s.toml"
    path.write_text(s.to_toml())
    assert pamsnake.Scenario.from_toml(path).to_dict() == s.to_dict()
    assert s.to_dict()["sim.duration_s"] == 4.0
    assert s.replace(h1_mm=120.0).get("h1_mm") == 120.0
    assert pamsnake.Scenario({"robot.h1_mm": 100.0}) == pamsnake.Scenario(h1_mm=100.0)
    bad = tmp_path / "bad.toml"
    bad.write_text("[robot]\nh1_mm = 100.0\nlinsk = 3\n")
    with pytest.raises(pamsnake.ConfigError) as e:
        pamsnake.Scenario.from_toml(bad)
    assert e.value.line == 3
    assert cli_message(cli, "simulate", bad) == str(e.value)
    with pytest.raises(pamsnake.ConfigError, match="cannot read"):
        pamsnake.Scenario.from_toml(tmp_path / "missing.toml")
    # A file scenario, a path and a mapping all serve as the base.
    a = pamsnake.evaluate({"h1_mm": [100.0]}, {**FAST}, backend="cpu")
    b = pamsnake.evaluate({"h1_mm": [100.0]}, BASE, backend="cpu")
    assert a["mean_vt_mm_s"][0] == b["mean_vt_mm_s"][0]
