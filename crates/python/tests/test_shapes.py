"""Results shaped for numpy and pandas: `Run.signal`, `to_pandas()` of compare and sweep,
`analyze` with numpy arrays and complex eigenvalues."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

import tddob
from conftest import PAPER, PANDA



@pytest.fixture(scope="module")
def panda():
    with pytest.warns(tddob.TddobWarning):
        return tddob.run(PANDA, set={"duration": 2.5})


def test_signal_is_the_joints_columns_stacked(panda):
    e = panda.signal("e")
    joints = [f"panda_joint{i}" for i in range(1, 8)]
    assert isinstance(e, np.ndarray) and isinstance(e, tddob.Signal)
    assert e.shape == (len(panda), 7) and e.dtype == np.float64
    assert e.joints == panda.joints == joints and e.name == "e"
    for i, j in enumerate(joints):
        assert np.array_equal(e[:, i], panda.trajectory[f"e.{j}"])
    # The tracking error is the reference less the position, column by column.
    assert np.array_equal(e, panda.signal("q_ref") - panda.signal("q"))
    # A pickled signal keeps its names.
    back = pickle.loads(pickle.dumps(e))
    assert np.array_equal(back, e) and back.joints == joints


def test_the_joint_names_follow_an_index_of_the_columns(panda):
    e = panda.signal("e")
    joints = list(e.joints)
    # A column slice, list, mask or int keeps the names of the columns it picks, in its order.
    assert e[:, ::-1].joints == joints[::-1]
    assert e[:, [3, 1]].joints == [joints[3], joints[1]]
    assert e[:, 1:3].joints == joints[1:3]
    assert e[:, np.arange(7) % 2 == 0].joints == joints[::2]
    assert e[:, 2].joints == [joints[2]] and np.array_equal(e[:, 2], panda.trajectory[f"e.{joints[2]}"])
    assert e[:, 2][10:20].joints == [joints[2]]
    # An index of the rows only keeps them all (a sample: one entry per joint).
    assert e[10:20].joints == e[[0, 5]].joints == e[5].joints == joints
    assert e[5, [6, 0]].joints == [joints[6], joints[0]]
    # An elementwise result keeps them; the names of the picked columns survive a pickle.
    assert (e * 2.0).joints == np.abs(e).joints == joints
    assert pickle.loads(pickle.dumps(e[:, [3, 1]])).joints == [joints[3], joints[1]]
    # Where the columns are no longer the joints, there are no names.
    square = e[:7]  # 7 × 7: the shape alone cannot tell a transpose
    for x in (e.T, np.transpose(e), square.T, e.swapaxes(0, 1), e.mean(axis=1), square.mean(axis=1),
              e.reshape(-1), e[..., 1], e[:, None]):
        assert isinstance(x, tddob.Signal) and x.joints is None, x.shape


def test_an_unknown_signal_names_the_known_ones(panda):
    with pytest.raises(ValueError, match=r"^signal: unknown 'x'; expected one of q, qd, "):
        panda.signal("x")


def test_analyze_has_complex_eigenvalues_and_arrays():
    report = tddob.analyze(PAPER)
    poles = report["eigenvalues"]
    assert poles.dtype == np.complex128
    assert np.array_equal(poles.real, [p[0] for p in report.json["eigenvalues"]])
    assert np.array_equal(poles.imag, [p[1] for p in report.json["eigenvalues"]])
    # The spectral radius is the largest pole modulus.
    assert np.max(np.abs(poles)) == pytest.approx(report["spectral_radius"], rel=1e-12)
    curves = report["frequency_response"]
    curve = next(iter(next(iter(curves.values())).values()))
    assert isinstance(curve["frequency_hz"], np.ndarray) and curve["frequency_hz"].dtype == np.float64
    assert curve["magnitude"].shape == curve["frequency_hz"].shape
    ranges = report["nominal_scale_ranges"]
    assert isinstance(ranges, np.ndarray) and ranges.shape[1] == 2


def test_compare_to_pandas_is_one_row_per_variant():
    pd = pytest.importorskip("pandas")
    result = tddob.compare(PAPER, ["pd", "td-direct"])
    frame = result.to_pandas()
    assert list(frame.index) == ["pd", "td-direct"] and frame.index.name == "controller"
    column = "joints.y.windows.dob_on.rms_error"
    for variant in frame.index:
        assert frame.loc[variant, column] == result[variant]["joints"]["y"]["windows"]["dob_on"]["rms_error"]
    # Flat columns: no dict left in a cell.
    assert not any(isinstance(v, dict) for v in frame.to_numpy().ravel())
    # With the DOB on, the TD-DOB tracks better than PD alone.
    assert frame.loc["td-direct", column] < frame.loc["pd", column]


def test_sweep_to_pandas_is_one_row_per_run_with_the_grid_values():
    pd = pytest.importorskip("pandas")
    rows = tddob.sweep(PAPER, grid={"controller.kp": [50, 100], "controller.kd": [10.0]}, jobs=1)
    frame = rows.to_pandas()
    assert list(frame.index) == [0, 1] and frame.index.name == "run"
    assert list(frame["controller.kp"]) == [50, 100] and list(frame["controller.kd"]) == [10.0, 10.0]
    for r in rows:
        for key, value in r["metrics"].items():
            assert frame.loc[r["run"], key] == value
        assert frame.loc[r["run"], "rms_error"] == r["rms_error"]
    assert not any(isinstance(v, dict) for v in frame.to_numpy().ravel())
