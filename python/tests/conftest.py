"""Shared fixtures: the pamsnake command line (to compare with) and fast settings."""

import os
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

# Short simulations keep the suite fast; every comparison uses the same ones.
FAST = {"sim.duration_s": 0.3, "sim.settle_s": 0.1}


@pytest.fixture(scope="session")
def cli():
    """A function running the `pamsnake` binary (PAMSNAKE_BIN, or the
    repository's target/release/pamsnake, built if missing)."""
    exe = os.environ.get("PAMSNAKE_BIN")
    if exe is None:
        exe = str(ROOT / "target" / "release" / "pamsnake")
        if not Path(exe).exists():
            subprocess.run(["cargo", "build", "--release", "--bin", "pamsnake"], cwd=ROOT, check=True)

    def run(*args, check=True, cwd=None):
        p = subprocess.run([exe, *map(str, args)], capture_output=True, text=True, cwd=cwd)
        if check and p.returncode != 0:
            raise AssertionError(f"pamsnake {' '.join(map(str, args))} exited {p.returncode}: {p.stderr}")
        return p

    return run


def sets(overrides):
    """`--set k=v` words for a mapping (floats as Python's shortest repr)."""
    words = []
    for k, v in overrides.items():
        words += ["--set", f"{k}={v!r}" if isinstance(v, float) else f"{k}={v}"]
    return words


def cell(text):
    """A CSV cell as the value it stands for (empty: NaN)."""
    if text == "":
        return float("nan")
    return float(text)
