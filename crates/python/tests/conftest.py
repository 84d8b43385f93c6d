"""Shared fixtures: the workspace root, the CLI binary and CSV reading."""

from __future__ import annotations

import csv
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[3]
SCENES = ROOT / "scenes"
PAPER = SCENES / "paper" / "plant2-damped.toml"
PANDA = SCENES / "arms" / "panda-payload.toml"


def cli_path() -> Path:
    explicit = os.environ.get("TDDOB_CLI")
    if explicit:
        return Path(explicit)
    target = Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
    return target / "debug" / "tddob"


@pytest.fixture(scope="session")
def cli():
    """Runs the `tddob` binary (built by `cargo build -p tddob`); returns the CompletedProcess."""
    path = cli_path()
    if not path.exists():
        pytest.fail(f"the CLI binary {path} is missing: run `cargo build -p tddob` first (or set TDDOB_CLI)")

    def run(*args, check=True):
        p = subprocess.run([str(path), *map(str, args)], capture_output=True, text=True, cwd=ROOT)
        if check and p.returncode != 0:
            raise AssertionError(f"tddob {' '.join(map(str, args))} exited {p.returncode}: {p.stderr}")
        return p

    return run


def cli_error(process) -> str:
    """The one-line message the CLI printed after `error: `."""
    lines = [l for l in process.stderr.splitlines() if l.startswith("error: ")]
    assert lines, process.stderr
    return lines[-1][len("error: "):]


def read_csv(path: Path):
    """(header, {column: float64 array}) of a trajectory.csv."""
    with open(path, newline="") as f:
        header = next(csv.reader(f))
    data = np.loadtxt(path, delimiter=",", skiprows=1, dtype=np.float64, ndmin=2)
    return header, {name: data[:, i] for i, name in enumerate(header)}


def assert_same_trajectory(trajectory, header, columns):
    assert list(trajectory) == header
    for name in header:
        a, b = trajectory[name], columns[name]
        assert a.dtype == np.float64
        # Bit for bit: same values, and same signs of zero.
        assert np.array_equal(a, b), name
        assert np.array_equal(np.signbit(a), np.signbit(b)), name


def pytest_configure(config):
    # Scenes warn (an unstable prediction, an ignored URDF tag) as tddob.TddobWarning; the tests
    # that are about warnings catch them with pytest.warns, the rest need not show them.
    config.addinivalue_line("filterwarnings", "ignore::tddob.TddobWarning")
