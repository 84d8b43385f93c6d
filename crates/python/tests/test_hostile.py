"""Hostile arguments from Python: clear exceptions, never a crash, a NaN or a silent zero."""

from __future__ import annotations

import numpy as np
import pytest

import tddob
from conftest import PAPER, ROOT

PANDA = ROOT / "scenes" / "arms" / "panda-payload.toml"


def law(**kw):
    args = dict(variant="td-delayed", kp=100.0, kd=20.0, nominal_inertia=1.0, period=0.01)
    args.update(kw)
    return tddob.Controller(**args)


def test_a_huge_joint_count_is_refused_before_any_allocation():
    with pytest.raises(ValueError, match="joints"):
        law(joints=10**9)
    with pytest.raises(ValueError, match="share a name"):
        law(joints=["a", "a"])


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_a_non_finite_measurement_is_an_error_and_the_law_is_left_as_it_was(bad):
    c = law()
    with pytest.raises(ValueError, match=r"q\[0\]: must be finite"):
        c.step(bad, 0.0, q_ref=1.0)
    with pytest.raises(ValueError, match=r"qd\[0\]"):
        c.step(0.0, bad, q_ref=1.0)
    tau = c.step(0.0, 0.0, q_ref=1.0)
    assert np.isfinite(tau).all() and tau[0] == pytest.approx(100.0)


def test_an_estimator_refuses_a_non_finite_sample():
    e = tddob.Estimator.from_scene(str(PANDA))
    with pytest.raises(ValueError, match="must be finite"):
        e.update(np.full(7, np.nan), np.zeros(7), np.zeros(7))
    assert np.isfinite(e.update(np.zeros(7), np.zeros(7), np.zeros(7))).all()


def test_a_variant_that_reads_a_sensor_needs_that_reading():
    with pytest.raises(ValueError, match="qdd"):
        law(variant="td-direct").step(0.0, 0.0, q_ref=1.0)
    with pytest.raises(ValueError, match="tau_ext"):
        law(variant="td-ideal").step(0.0, 0.0, q_ref=1.0)
    for model_based in ["pd-gravity", "computed-torque"]:
        with pytest.raises(ValueError, match="from_scene"):
            law(variant=model_based)


def test_numpy_values_are_scene_values():
    a = tddob.run(str(PAPER), set={"duration": np.float64(0.5), "controller.kp": np.int64(80)})
    b = tddob.run(str(PAPER), set={"duration": 0.5, "controller.kp": 80})
    assert np.array_equal(a.trajectory["q.y"], b.trajectory["q.y"])
    rows = tddob.sweep(
        str(PAPER),
        grid={"controller.nominal_scale": np.linspace(0.5, 1.5, 3)},
        set={"duration": 0.5},
    )
    assert len(rows) == 3
