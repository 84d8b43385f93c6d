"""Warnings go through Python's `warnings` module as `tddob.TddobWarning`, issued by every call
that returns `.warnings`, and stay in `.warnings`."""

from __future__ import annotations

import warnings

import pytest

import tddob
from conftest import PAPER, PANDA, ROOT

# m̂ = 3 m: the analysis predicts an unstable loop (spectral radius 2.38), and the torque
# limit bounds it into a saturated limit cycle, so the run finishes (and warns).
UNSTABLE = {"controller.nominal_scale": 3.0, "controller.torque_limit": 5.0}
PREDICTS = "the analysis predicts an unstable loop (spectral radius 2.3827 ≥ 1)"


def messages(record):
    assert all(w.category is tddob.TddobWarning for w in record)
    return [str(w.message) for w in record]


def test_the_category_is_a_user_warning():
    assert issubclass(tddob.TddobWarning, UserWarning)
    assert tddob.TddobWarning.__module__ == "tddob"


def test_run_warns_each_of_its_warnings_at_the_callers_line():
    with pytest.warns(tddob.TddobWarning, match="predicts an unstable loop") as record:
        run = tddob.run(PAPER, set=UNSTABLE)
    assert messages(record) == run.warnings == run.metrics["warnings"]
    assert any(PREDICTS in w for w in run.warnings)
    # Attributed to the line that called tddob.run, not to tddob's own code.
    assert {w.filename for w in record} == {__file__}


def test_a_run_with_nothing_to_say_warns_nothing():
    with warnings.catch_warnings():
        warnings.simplefilter("error", tddob.TddobWarning)
        assert tddob.run(PAPER).warnings == []


def test_a_diverged_run_warns_before_it_raises():
    with pytest.warns(tddob.TddobWarning, match="predicts an unstable loop") as record:
        with pytest.raises(tddob.DivergedError) as diverged:
            tddob.run(PAPER, set={"controller.nominal_scale": 3.0})
    assert messages(record) == diverged.value.warnings


def test_compare_warns_each_variants_warnings_by_name():
    with pytest.warns(tddob.TddobWarning) as record:
        result = tddob.compare(PAPER, ["td-direct", "pd"], set=UNSTABLE)
    assert messages(record) == result.warnings
    assert any(w.startswith("td-direct: controller: ") and PREDICTS in w for w in result.warnings)
    assert dict(result)["td-direct"]["warnings"]


def test_sweep_warns_once_per_text_with_its_runs():
    grid = {"controller.nominal_scale": [1.0, 3.0]}
    with pytest.warns(tddob.TddobWarning) as record:
        rows = tddob.sweep(PAPER, grid=grid, set={"controller.torque_limit": 5.0}, jobs=1)
    assert messages(record) == rows.warnings
    # Only the m̂ = 3 m run (run 1) predicts an unstable loop.
    assert [w for w in rows.warnings if "unstable" in w] == [f"run 1: controller: {PREDICTS}; see `tddob analyze` (the torque limits may bound it into a saturated limit cycle, a chatter the run does not count as divergence: see saturated_fraction)"]


def test_analyze_warns_what_a_run_would():
    with pytest.warns(tddob.TddobWarning) as record:
        report = tddob.analyze(PAPER, set=UNSTABLE)
    assert messages(record) == report.warnings
    assert report.warnings == tddob.run(PAPER, set=UNSTABLE).warnings


def test_an_experiment_warns_when_built():
    with pytest.warns(tddob.TddobWarning) as record:
        e = tddob.Experiment(PANDA)
    assert messages(record) == e.warnings
    assert {w.filename for w in record} == {__file__}


def test_inspect_warns_what_the_loader_repaired_or_ignored():
    urdf = ROOT / "robots" / "example-robot-data" / "robots" / "panda_description" / "urdf" / "panda.urdf"
    lock = {"panda_finger_joint1": 0.02, "panda_finger_joint2": 0.02}
    with pytest.warns(tddob.TddobWarning) as record:
        report = tddob.inspect(urdf, lock=lock)
    assert messages(record) == report["warnings"]
    assert any("<safety_controller> ignored" in w for w in report["warnings"])


def test_warnings_can_be_silenced_or_raised_as_python_users_do():
    with warnings.catch_warnings():
        warnings.simplefilter("error", tddob.TddobWarning)
        with pytest.raises(tddob.TddobWarning, match="unstable"):
            tddob.run(PAPER, set=UNSTABLE)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", tddob.TddobWarning)
        assert tddob.run(PAPER, set=UNSTABLE).warnings
