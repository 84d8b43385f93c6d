"""Every bad argument is a ValueError or TypeError that names it (issue 27, class 9), and a
nested dict in `set=` merges into the scene's table."""

from __future__ import annotations

import os

import numpy as np
import pytest

import tddob
from conftest import PAPER, ROOT

URDF = ROOT / "robots" / "planar_2link" / "planar_2link.urdf"
BYTES = os.fsencode(PAPER)

# (label, call, exception, what the message starts with or holds): data, one line a case.
CASES = [
    ("int key in set", lambda: tddob.run(PAPER, set={1: 2}), TypeError, "set: keys must be str (override names"),
    ("int key nested in set", lambda: tddob.run(PAPER, set={"controller": {1: 2}}), TypeError, 'set "controller": keys must be str'),
    ("set=42", lambda: tddob.run(PAPER, set=42), TypeError, "set: give a dict {key: value} or a list"),
    ("set=bytes", lambda: tddob.run(PAPER, set=b"controller.kp=1"), TypeError, "set: give a dict"),
    ("an int in the set list", lambda: tddob.run(PAPER, set=["controller.kp=1", 2]), TypeError, 'set[1]: expected a "key=value" string, got int'),
    ("an empty nested dict", lambda: tddob.run(PAPER, set={"controller": {}}), ValueError, 'set "controller": an empty dict changes nothing'),
    ("an object in set", lambda: tddob.run(PAPER, set={"controller.kp": object()}), TypeError, 'set "controller.kp": cannot write'),
    ("a scalar grid value", lambda: tddob.sweep(PAPER, grid={"controller.kp": 50}), TypeError, 'grid "controller.kp": give a list of values'),
    ("a dict grid value", lambda: tddob.sweep(PAPER, grid={"controller.kp": {"a": 1}}), TypeError, 'grid "controller.kp": give a list of values'),
    ("an int grid key", lambda: tddob.sweep(PAPER, grid={1: [1, 2]}), TypeError, "grid: keys must be str"),
    ("grid not a dict", lambda: tddob.sweep(PAPER, grid=[50, 100]), TypeError, "grid: give a dict"),
    ("an object among grid values", lambda: tddob.sweep(PAPER, grid={"controller.kp": [1, object()]}), TypeError, 'grid "controller.kp"[1]: cannot write'),
    ("a bytes scene (run)", lambda: tddob.run(BYTES), TypeError, "scene: expected a path"),
    ("a bytes scene (compare)", lambda: tddob.compare(BYTES, ["pd"]), TypeError, "scene: expected a path"),
    ("a bytes scene (sweep)", lambda: tddob.sweep(BYTES, grid={"controller.kp": [1]}), TypeError, "scene: expected a path"),
    ("a bytes scene (analyze)", lambda: tddob.analyze(BYTES), TypeError, "scene: expected a path"),
    ("a bytes scene (Experiment)", lambda: tddob.Experiment(BYTES), TypeError, "scene: expected a path"),
    ("a bytes scene (Controller)", lambda: tddob.Controller.from_scene(BYTES), TypeError, "scene: expected a path"),
    ("a bytes scene (Estimator)", lambda: tddob.Estimator.from_scene(BYTES), TypeError, "scene: expected a path"),
    ("an int scene", lambda: tddob.run(3), TypeError, "scene: expected a path"),
    ("a bytes out", lambda: tddob.run(PAPER, out=b"here"), TypeError, "out: expected a path"),
    ("a bytes urdf", lambda: tddob.inspect(os.fsencode(URDF)), TypeError, "urdf: expected a path"),
    ("a bytes package path", lambda: tddob.inspect(URDF, package_paths=[b"robots"]), TypeError, "package_paths[0]: expected a path"),
    ("package_paths=42", lambda: tddob.inspect(URDF, package_paths=42), TypeError, "package_paths: expected a list of paths"),
    ("controllers=42", lambda: tddob.compare(PAPER, controllers=42), TypeError, "controllers: expected a list of str, got int"),
    ("an int controller", lambda: tddob.compare(PAPER, controllers=["pd", 1]), TypeError, "controllers[1]: expected a str, got int"),
    ("an int lock key", lambda: tddob.inspect(URDF, lock={1: 0.0}), TypeError, "lock: keys must be str (joint names)"),
    ("a str lock value", lambda: tddob.inspect(URDF, lock={"shoulder": "x"}), TypeError, 'lock "shoulder": expected a number'),
    ("a bool lock value", lambda: tddob.inspect(URDF, lock={"shoulder": True}), TypeError, 'lock "shoulder": expected a number'),
    ("an int key in q_filter", lambda: tddob.Controller("td-delayed", 1, 1, 1, q_filter={1: 2}), TypeError, "q_filter: a dict: keys must be str"),
    ("recording='yes' (run)", lambda: tddob.run(PAPER, recording="yes"), TypeError, "recording: expected a bool, got str"),
    ("recording=1 (compare)", lambda: tddob.compare(PAPER, ["pd"], recording=1), TypeError, "recording: expected a bool, got int"),
    ("wraps_position='yes'", lambda: tddob.Controller("pd", 1, 1, 1, wraps_position="yes"), TypeError, "wraps_position: expected a bool or a sequence of 1 bools, got str"),
    ("an int in wraps_position", lambda: tddob.Controller("pd", [1, 1], [1, 1], [1, 1], wraps_position=[True, 1]), TypeError, "wraps_position[1]: expected a bool, got int"),
    ("three wraps_position for two joints", lambda: tddob.Controller("pd", [1, 1], [1, 1], [1, 1], wraps_position=[True] * 3), ValueError, "wraps_position: expected 2 values, got 3"),
    ("a bytes scene name", lambda: tddob.scene(b"paper/plant2-damped.toml"), TypeError, "scene: expected a str"),
    ("an int scene name", lambda: tddob.scene(3), TypeError, "scene: expected a str"),
    ("samples=10**30", lambda: tddob.analyze(PAPER, samples=10**30), ValueError, "samples: must be <= 1000, got 1000000000000000000000000000000"),
    ("samples=1001", lambda: tddob.analyze(PAPER, samples=1001), ValueError, "samples: must be <= 1000, got 1001"),
    ("signal(None)", lambda: tddob.run(PAPER, set={"duration": 0.05}).signal(None), TypeError, "signal: expected a str, got NoneType"),
    ("signal(5)", lambda: tddob.run(PAPER, set={"duration": 0.05}).signal(5), TypeError, "signal: expected a str, got int"),
    ("a bytes Model urdf", lambda: tddob.Model(os.fsencode(URDF)), TypeError, "urdf: expected a path"),
]


@pytest.mark.parametrize("label, call, kind, message", CASES, ids=[c[0] for c in CASES])
def test_a_bad_argument_is_a_type_or_value_error_naming_it(label, call, kind, message):
    with pytest.raises(kind) as raised:
        call()
    assert type(raised.value) in (kind, tddob.SceneError), label
    assert message in str(raised.value), (label, str(raised.value))


def test_a_nested_dict_in_set_merges_into_the_scenes_table():
    dotted = tddob.run(PAPER, set={"controller.kp": 50})
    nested = tddob.run(PAPER, set={"controller": {"kp": 50}})
    # The rest of [controller] (variant, kd, m̂, switch-on) stays: the same run, bit for bit.
    for column in dotted.trajectory:
        assert np.array_equal(dotted.trajectory[column], nested.trajectory[column]), column
    assert not np.array_equal(nested.trajectory["q.y"], tddob.run(PAPER).trajectory["q.y"])


def test_a_nested_dict_merges_at_any_depth():
    run = tddob.run(PAPER, set={"metrics": {"windows": {"dob_on": [8.0, 10.0]}}})
    windows = run.metrics["joints"]["y"]["windows"]
    # dob_off is the scene's, dob_on the override's.
    assert windows["dob_off"]["start"] == 3.0 and windows["dob_off"]["end"] == 5.0
    assert windows["dob_on"]["start"] == 8.0 and windows["dob_on"]["end"] == 10.0


def test_a_table_is_replaced_whole_by_its_toml_text():
    # The documented way to replace rather than merge: the table's TOML text as a str.
    text = tddob.run(PAPER, set={"metrics.windows": "{ late = [9.0, 10.0] }"})
    assert set(text.metrics["joints"]["y"]["windows"]) >= {"late"}
    assert "dob_off" not in text.metrics["joints"]["y"]["windows"]
