"""What the module refuses rather than resolving silently: an environment that would turn the
recording off, and a nominal inertia outside the range a scene accepts."""

from __future__ import annotations

import pytest

import tddob

PAPER = tddob.scene("paper/plant2-damped.toml")


@pytest.mark.parametrize("value", ["off", "0", "false", "No"])
def test_a_recording_with_rerun_turned_off_in_the_environment_is_refused(
    tmp_path, monkeypatch, value
):
    monkeypatch.setenv("RERUN", value)
    with pytest.raises(tddob.OutputError, match=f"RERUN={value} is set"):
        tddob.run(PAPER, out=tmp_path / "rec", recording=True)
    assert not (tmp_path / "rec").exists()
    # Without a recording the run does not depend on the variable.
    run = tddob.run(PAPER, out=tmp_path / "plain")
    assert run.metrics["joints"]


@pytest.mark.parametrize("m_hat", [5e-324, 1e-10, 1e10, 1e300])
def test_a_controller_refuses_the_nominal_inertia_a_scene_refuses(m_hat):
    with pytest.raises(ValueError, match="nominal_inertia"):
        tddob.Controller(variant="td-delayed", kp=1.0, kd=1.0, nominal_inertia=m_hat, period=0.01)


def test_a_controller_takes_the_bounds_themselves():
    for m_hat in (1e-9, 1e9):
        controller = tddob.Controller(
            variant="td-delayed", kp=1.0, kd=1.0, nominal_inertia=m_hat, period=0.01
        )
        assert controller is not None
