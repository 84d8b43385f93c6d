"""examples/mujoco_panda.py: the TD-DOB on MuJoCo's Panda beats PD + gravity (needs mujoco)."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("mujoco")

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "mujoco_panda.py"


def load_example():
    spec = importlib.util.spec_from_file_location("mujoco_panda", EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_td_dob_beats_pd_gravity_on_mujoco(capsys):
    results = load_example().main([])
    printed = capsys.readouterr().out
    assert "| TD-DOB (td-delayed) |" in printed and "| PD + gravity |" in printed
    td, pd = results["td-delayed"], results["pd-gravity"]
    for window in ("all", "after_pickup"):
        assert td["mujoco"][window] < 0.1 * pd["mujoco"][window], (window, results)
        # Two simulators of one URDF agree on what the same law does.
        for r in (td, pd):
            assert r["mujoco"][window] == pytest.approx(r["rapier"][window], rel=0.1), (window, results)


def test_the_example_runs_as_a_script():
    p = subprocess.run([sys.executable, str(EXAMPLE), "--duration", "2.5"], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    assert "smaller than PD + gravity's" in p.stdout
