"""compare, sweep, analyze and inspect: what the CLI writes or prints."""

from __future__ import annotations

import json
import os
import tempfile

import numpy as np
import pytest

import tddob
from conftest import PANDA, PAPER, ROOT, read_csv


def tddob_temp_folders():
    return {p for p in os.listdir(tempfile.gettempdir()) if p.startswith("tddob-python-")}


def test_compare_equals_the_clis_metrics(cli, tmp_path):
    controllers = ["pd", "td-delayed", "td-direct"]
    cli("compare", PAPER, "--controllers", ",".join(controllers), "--out", tmp_path / "cli", "--no-recording")
    before = tddob_temp_folders()
    result = tddob.compare(PAPER, controllers=controllers)
    assert tddob_temp_folders() == before, "the temporary folder is removed"
    assert list(result) == controllers
    for c in controllers:
        with open(tmp_path / "cli" / c / "metrics.json") as f:
            assert result[c] == json.load(f), c
    # A diverged controller is None, as in the CLI's table.
    diverging = tddob.compare(PAPER, controllers="td-delayed,td-direct",
                              set={"controller.nominal_scale": 3.0, "controller.switch_on_time": 0.0})
    assert diverging == {"td-delayed": None, "td-direct": None}
    # With out, the CLI's folders.
    tddob.compare(PAPER, controllers=["pd"], out=tmp_path / "py")
    assert (tmp_path / "py" / "pd" / "trajectory.csv").read_bytes() == (tmp_path / "cli" / "pd" / "trajectory.csv").read_bytes()


def test_sweep_rows_are_the_summarys(cli, tmp_path):
    values = ["0.5", "1", "1.5"]
    cli("sweep", PAPER, "--grid", "controller.nominal_scale=" + ",".join(values), "--set", "duration=6", "-j", "2",
        "--out", tmp_path / "cli")
    with open(tmp_path / "cli" / "summary.json") as f:
        summary = json.load(f)
    before = tddob_temp_folders()
    rows = tddob.sweep(PAPER, grid={"controller.nominal_scale": ["0.5", 1, 1.5]}, set={"duration": 6}, jobs=2)
    assert tddob_temp_folders() == before
    # The grid values are the CLI's text; 1 (an int) is written "1" as on the command line.
    assert rows == summary["runs"]
    assert [r["values"]["controller.nominal_scale"] for r in rows] == values
    assert all(not r["diverged"] and r["rms_error"] > 0 for r in rows)
    with pytest.raises(tddob.SceneError, match="at least one value"):
        tddob.sweep(PAPER, grid={"controller.kp": []})


def test_analyze_is_the_json_report(cli):
    for scene in (PAPER, PANDA):
        printed = json.loads(cli("analyze", scene, "--json").stdout)
        assert tddob.analyze(scene).json == printed, scene.name
    report = tddob.analyze(PAPER, set={"controller.nominal_scale": 3.0})
    assert report["stable"] is False and report["spectral_radius"] > 1.0


def test_inspect_has_the_dynamic_terms_as_arrays(cli):
    urdf = ROOT / "robots" / "example-robot-data" / "robots" / "panda_description" / "urdf" / "panda.urdf"
    lock = ["panda_finger_joint1=0.02", "panda_finger_joint2=0.02"]
    q = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
    qd = [0.1, -0.2, 0.3, 0.1, 0.0, 0.2, -0.1]
    args = ["inspect", urdf, "--json", "--q", ",".join(map(str, q)), "--qd", ",".join(map(str, qd))]
    for entry in lock:
        args += ["--lock", entry]
    printed = json.loads(cli(*args).stdout)
    report = tddob.inspect(urdf, q=np.array(q), qd=qd, lock={"panda_finger_joint1": 0.02, "panda_finger_joint2": 0.02})
    M, g, c = report["M"], report["g"], report["c"]
    assert M.shape == (7, 7) and g.shape == (7,) and c.shape == (7,)
    assert np.array_equal(M, np.array(printed["mass_matrix"]))
    assert np.array_equal(g, np.array(printed["gravity_torque"]))
    assert np.array_equal(c, np.array(printed["coriolis_torque"]))
    assert np.allclose(M, M.T) and np.all(np.linalg.eigvalsh(M) > 0)
    for key in ("robot", "dofs", "joints", "links", "total_mass", "warnings"):
        assert report[key] == printed[key], key
    with pytest.raises(tddob.SceneError, match="expected 7 values"):
        tddob.inspect(urdf, q=[0.0, 1.0], lock=lock)
