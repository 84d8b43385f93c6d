"""Copies and snapshots: `copy.deepcopy`, pickle, `get_state()`/`set_state()` of Controller,
Estimator and Experiment; a copy steps on bit for bit as the original."""

from __future__ import annotations

import copy
import hashlib
import os
import pickle
import re

import numpy as np
import pytest

import tddob
from conftest import PAPER, PANDA, ROOT

COLLISION = ROOT / "scenes" / "arms" / "panda-collision.toml"


def same(a, b):
    """Bit for bit: the same values and the same signs of zero."""
    return np.array_equal(a, b) and np.array_equal(np.signbit(a), np.signbit(b))


def same_trajectory(a, b):
    assert list(a) == list(b)
    for column in a:
        assert same(a[column], b[column]), column


@pytest.mark.parametrize("how", ["deepcopy", "copy", "pickle", "state"])
def test_a_copied_experiment_steps_on_bit_for_bit(how):
    with pytest.warns(tddob.TddobWarning):
        e = tddob.Experiment(PANDA, set={"duration": 3.0})
    e.run(1500)  # 1.5 s: the payload attaches at 2 s, on the copy's watch
    if how == "deepcopy":
        c = copy.deepcopy(e)
    elif how == "copy":
        c = copy.copy(e)
    elif how == "pickle":
        with pytest.warns(tddob.TddobWarning):
            c = pickle.loads(pickle.dumps(e))
    else:
        with pytest.warns(tddob.TddobWarning):
            c = tddob.Experiment(PANDA, set={"duration": 3.0})
        c.set_state(e.get_state())
    assert c.k == e.k == 1500 and c.time == e.time
    for key in ("q", "qd", "tau_ext_hat", "torque"):
        assert same(c.state[key], e.state[key]), key
    # The branch goes on through the payload's pick-up at 2 s exactly as the original.
    same_trajectory(c.run(1000), e.run(1000))
    same_trajectory(c.trajectory, e.trajectory)
    assert c.metrics() == e.metrics()


def test_branches_are_independent():
    e = tddob.Experiment(PAPER)
    e.run(300)
    branch = copy.deepcopy(e)
    branch.run(10)
    assert (e.k, branch.k) == (300, 310)
    # set_state goes back as well as forward, to the same bits.
    back = e.get_state()
    later = e.run(50)
    e.set_state(back)
    assert e.k == 300
    same_trajectory(e.run(50), later)


def test_an_experiments_state_is_plain_data_and_refused_for_another_scene():
    e = tddob.Experiment(PAPER)
    e.run(5)
    state = e.get_state()
    digest = hashlib.sha256(PAPER.read_bytes()).hexdigest()
    assert state == {
        "kind": "Experiment",
        "recipe": {"scene": os.path.abspath(PAPER), "set": [], "hash": digest},
        "k": 5,
    }
    other = tddob.Experiment(PAPER, set={"controller.kp": 50})
    with pytest.raises(ValueError, match="^state: of the scene .* not this experiment's"):
        other.set_state(state)


def test_a_pickled_experiment_loads_from_another_folder(tmp_path, monkeypatch):
    e = tddob.Experiment(PAPER)
    e.run(7)
    blob = pickle.dumps(e)
    monkeypatch.chdir(tmp_path)
    c = pickle.loads(blob)
    assert c.k == 7
    same_trajectory(c.run(20), e.run(20))


@pytest.fixture
def edited(tmp_path):
    """A copy of the paper's scene in a folder of its own, and how to change its kp."""
    scene = tmp_path / "plant2.toml"
    scene.write_bytes(PAPER.read_bytes())

    def edit():
        text = scene.read_text()
        assert "kp = 100.0" in text
        scene.write_text(text.replace("kp = 100.0", "kp = 50.0"))

    return scene, edit


def test_a_copy_or_pickle_of_an_experiment_refuses_an_edited_scene(edited):
    scene, edit = edited
    e = tddob.Experiment(scene)
    e.run(10)
    # Unchanged, a pickle steps on bit for bit.
    same_trajectory(pickle.loads(pickle.dumps(e)).run(20), copy.deepcopy(e).run(20))
    blob = pickle.dumps(e)
    edit()
    message = rf"^{re.escape(str(scene))}: changed since the object was made; a copy would not step on like the original$"
    with pytest.raises(ValueError, match=message):
        pickle.loads(blob)
    with pytest.raises(ValueError, match=message):
        copy.deepcopy(e)
    with pytest.raises(ValueError, match=message):
        copy.copy(e)
    # Back to an earlier sample is a build from the file too.
    with pytest.raises(ValueError, match=message):
        e.set_state({**e.get_state(), "k": 5})
    # The original steps on (forward needs no file).
    assert len(e.run(5)["t"]) == 5 and e.k == 15


def test_a_pickled_scene_controller_refuses_an_edited_scene(edited):
    scene, edit = edited
    c = tddob.Controller.from_scene(scene)
    for _ in range(10):
        c.step([0.0], [0.0], [0.0])
    # Unchanged, the loaded one steps on bit for bit.
    loaded = pickle.loads(pickle.dumps(c))
    for k in range(10):
        assert same(loaded.step([0.01 * k], [0.0], [0.0]), c.step([0.01 * k], [0.0], [0.0])), k
    blob = pickle.dumps(c)
    edit()
    with pytest.raises(ValueError, match=rf"^{re.escape(str(scene))}: changed since the object was made"):
        pickle.loads(blob)


def closed_loop(controller, steps, plant):
    """Drives a unit mass (the paper's plant: x'' = τ/m, m = 1, T = 1 ms) with the controller."""
    taus = []
    for _ in range(steps):
        tau = controller.step(plant["q"], plant["qd"], q_ref=[1.0])
        plant["qd"] = plant["qd"] + 0.001 * tau
        plant["q"] = plant["q"] + 0.001 * plant["qd"]
        taus.append(tau.copy())
    return np.array(taus)


@pytest.mark.parametrize("how", ["deepcopy", "pickle", "state"])
def test_a_copied_controller_steps_on_bit_for_bit(how):
    c = tddob.Controller("td-delayed", kp=100.0, kd=20.0, nominal_inertia=1.0, period=0.001,
                         q_filter={"type": "low-pass", "order": 2, "bandwidth": 200.0})
    plant = {"q": np.zeros(1), "qd": np.zeros(1)}
    closed_loop(c, 100, plant)
    if how == "deepcopy":
        d = copy.deepcopy(c)
    elif how == "pickle":
        d = pickle.loads(pickle.dumps(c))
    else:
        d = tddob.Controller(**c.get_state()["recipe"]["parameters"])
        d.set_state(c.get_state())
    twin = {k: v.copy() for k, v in plant.items()}
    assert same(closed_loop(d, 200, twin), closed_loop(c, 200, plant))
    assert same(d.d_hat, c.d_hat) and d.k == c.k == 300


def test_a_scene_controller_with_compensation_and_its_estimator_copy_bit_for_bit():
    # The momentum observer's τ̂_ext taken off the torque: the law carries an estimator state.
    scene = {"duration": 0.3, "estimator.compensate": True}
    with pytest.warns(tddob.TddobWarning):
        e = tddob.Experiment(COLLISION, set=scene)
    c = tddob.Controller.from_scene(COLLISION, set=scene)
    est = tddob.Estimator.from_scene(COLLISION, set=scene)
    assert c.get_state()["estimator"] is None  # before the first sample
    rows = e.run(300)
    joints = e.joints
    q = np.column_stack([rows[f"q.{j}"] for j in joints])
    qd = np.column_stack([rows[f"qd.{j}"] for j in joints])
    tau = np.column_stack([rows[f"tau.{j}"] for j in joints])
    for k in range(150):
        c.step(q[k], qd[k])
        est.update(q[k], qd[k], tau[k - 1] if k else np.zeros(len(joints)))
    assert c.get_state()["estimator"] and est.get_state()["state"]
    c2, est2 = pickle.loads(pickle.dumps((c, est)))
    c3, est3 = copy.deepcopy((c, est))
    for k in range(150, 300):
        args = (q[k], qd[k])
        a, b, d = c.step(*args), c2.step(*args), c3.step(*args)
        assert same(a, b) and same(a, d), k
        t = tau[k - 1]
        a, b, d = est.update(q[k], qd[k], t), est2.update(q[k], qd[k], t), est3.update(q[k], qd[k], t)
        assert same(a, b) and same(a, d), k


def test_a_state_of_another_shape_is_refused_by_name():
    c = tddob.Controller("pd", kp=1.0, kd=1.0, nominal_inertia=1.0, joints=2)
    state = tddob.Controller("pd", kp=1.0, kd=1.0, nominal_inertia=1.0, joints=3).get_state()
    with pytest.raises(ValueError, match=r'^state\["torque"\]: expected 2 values, got 3'):
        c.set_state(state)
    with pytest.raises(ValueError, match=r'^state: no "k"$'):
        c.set_state({})
