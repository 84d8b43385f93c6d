"""`tddob.Controller` and `tddob.Estimator`: the Rust law, bit for bit, driven from Python.

Two checks:
1. The paper scene (plant 2, td-direct) closed in Python: the linear plant
   `m q̈ + b q̇ + k q = τ + τ_ext` integrated here exactly as crates/sim/src/linear.rs does
   (RK4 substeps of at most 0.25 ms, the same operations in the same order, the disturbance
   profiles of crates/sim/src/profile.rs, `math.sin` = the same libm `sin` as Rust's), driven
   by `Controller.step`, gives the CLI's trajectory.csv bit for bit.
2. `tddob.Experiment` stepped with its measured state fed to `Controller.from_scene` and
   `Estimator.from_scene`: the torques and estimates equal the rows' (arms too, and the
   model-based variants).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import tddob
from conftest import PANDA, PAPER, SCENES, read_csv

MAX_SUBSTEP = 2.5e-4  # crates/sim/src/linear.rs


def rust_round(x: float) -> float:
    """f64::round: half away from zero."""
    return math.copysign(math.floor(abs(x) + 0.5), x)


def on_grid(t: float, step: float) -> float:
    """tddob_sim::on_grid."""
    k = rust_round(t / step) if math.isfinite(t) else t
    if math.isfinite(t) and abs(t / step - k) < 1e-6:
        return k * step
    return t


class LinearPlant:
    """crates/sim/src/linear.rs, operation for operation (plant 2: m = 1, b = 2, k = 10, a
    −1 N step from 0 and a 0.5 N sine at 0.2 Hz, as scenes/paper/plant2-damped.toml)."""

    def __init__(self, mass, damping, stiffness, disturbance, position=0.0):
        self.m, self.b, self.k = mass, damping, stiffness
        self.disturbance = disturbance
        self.time, self.q, self.v, self.torque = 0.0, position, 0.0, 0.0

    def external(self, t):
        total = -0.0  # Rust's f64 Sum starts at -0.0
        for kind, start, end_or_freq, value in self.disturbance:
            if kind == "step":
                total += value if (t >= start and t < end_or_freq) else 0.0
            else:  # sine: amplitude * sin(TAU * frequency * (t - start) + phase), phase 0
                total += value * math.sin(math.tau * end_or_freq * (t - start) + 0.0) if t >= start else 0.0
        return total

    def acceleration(self, t, q, v, torque):
        return (torque + self.external(t) - self.b * v - self.k * q) / self.m

    def step(self, torque, duration):
        n = int(max(math.ceil(duration / MAX_SUBSTEP), 1.0))
        h = duration / n
        t0 = self.time
        q, v = self.q, self.v
        f = lambda t, q, v: (v, self.acceleration(t, q, v, torque))
        for i in range(n):
            t = t0 + i * h
            k1 = f(t, q, v)
            k2 = f(t + h / 2.0, q + h / 2.0 * k1[0], v + h / 2.0 * k1[1])
            k3 = f(t + h / 2.0, q + h / 2.0 * k2[0], v + h / 2.0 * k2[1])
            k4 = f(t + h, q + h * k3[0], v + h * k3[1])
            q += h / 6.0 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0])
            v += h / 6.0 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1])
        self.time = on_grid(t0 + duration, duration)
        self.q, self.v, self.torque = q, v, torque

    def read(self):
        """q, q̇, the instantaneous q̈ under the held torque, τ_ext."""
        return self.q, self.v, self.acceleration(self.time, self.q, self.v, self.torque), self.external(self.time)


def step_reference(t, period, time=0.0, start=0.0, to=1.0):
    """reference_at for a `step` reference (crates/lab/src/experiment/reference.rs)."""
    time = on_grid(time, period)
    at = lambda t: to if t >= time else start
    position = at(t)
    return position, (position - at(t - period)) / period, 0.0


def closed_loop(controller, period=0.01, steps=1000):
    plant = LinearPlant(1.0, 2.0, 10.0, [("step", 0.0, math.inf, -1.0), ("sine", 0.0, 0.2, 0.5)])
    rows = {k: [] for k in ("t", "q", "qd", "qdd", "q_ref", "tau", "d_hat", "tau_ext")}
    for k in range(steps):
        t = k * period
        q, v, a, ext = plant.read()
        q_ref, qd_ref, qdd_ref = step_reference(t, period)
        tau = controller.step(np.array([q]), np.array([v]), np.array([a]),
                              np.array([q_ref]), np.array([qd_ref]), np.array([qdd_ref]),
                              tau_ext=np.array([ext]))
        plant.step(float(tau[0]), period)
        for key, value in (("t", t), ("q", q), ("qd", v), ("q_ref", q_ref), ("tau", tau[0]),
                           ("d_hat", controller.d_hat[0]), ("tau_ext", ext)):
            rows[key].append(value)
        rows["qdd"].append((plant.v - v) / period)
    return {k: np.array(v, dtype=np.float64) for k, v in rows.items()}


@pytest.mark.parametrize("make", ["from_scene", "parameters"])
def test_python_closed_loop_on_the_linear_plant_equals_the_cli(make, cli, tmp_path):
    cli("run", PAPER, "--out", tmp_path, "--no-recording")
    _, csv = read_csv(tmp_path / "trajectory.csv")
    if make == "from_scene":
        controller = tddob.Controller.from_scene(PAPER)
    else:
        controller = tddob.Controller("td-direct", kp=100.0, kd=20.0, nominal_inertia=1.0,
                                      period=0.01, switch_on_time=5.0)
    assert controller.variant == "td-direct" and controller.period == 0.01
    rows = closed_loop(controller)
    for name in ("t", "q", "qd", "qdd", "q_ref", "tau", "d_hat", "tau_ext"):
        column = csv["t"] if name == "t" else csv[f"{name}.y"]
        assert np.array_equal(rows[name], column), name
    assert controller.k == 1000


def experiment_against_controller(scene, set=None, steps=None):
    e = tddob.Experiment(scene, set=set)
    c = tddob.Controller.from_scene(scene, set=set)
    est = tddob.Estimator.from_scene(scene, set=set)
    assert c.joints == e.joints == est.joints
    n = 0
    while not e.finished and (steps is None or n < steps):
        s = e.state
        tau = c.step(s["q"], s["qd"], s["qdd"], tau_ext=s["tau_ext"])
        tau_ext_hat = est.update(s["q"], s["qd"], s["torque"])
        row = e.step()
        assert np.array_equal(tau, row["tau"]), (scene, row["t"])
        assert np.array_equal(c.last["tau_commanded"], row["tau_commanded"])
        assert np.array_equal(c.d_hat, row["d_hat"])
        assert np.array_equal(tau_ext_hat, row["tau_ext_hat"])
        n += 1
    return n


@pytest.mark.parametrize(
    "scene,set",
    [
        (PAPER, None),
        (PANDA, {"duration": 2.5}),
        (PANDA, {"duration": 2.5, "controller.variant": "pd-gravity"}),
        (PANDA, {"duration": 2.5, "controller.initial_estimate": "hold", "controller.q_filter": {"type": "low-pass", "order": 1, "bandwidth": 300.0}}),
        (SCENES / "arms" / "panda-collision.toml", None),
        (PANDA, {"duration": 2.5, "controller.variant": "computed-torque", "estimator.type": "td-dob", "estimator.compensate": True}),
        (SCENES / "arms" / "planar-paper.toml", {"duration": 6.0, "controller.variant": "td-high-gain"}),
        (SCENES / "arms" / "planar-paper.toml", {"duration": 1.0, "controller.variant": "inverse-model",
                                                 "controller.q_filter": {"type": "low-pass", "order": 2, "bandwidth": 200.0}}),
    ],
    ids=["paper", "panda", "panda-pd-gravity", "panda-hold-low-pass", "panda-collision", "panda-computed-torque-compensated", "planar-high-gain", "planar-inverse-model"],
)
def test_controller_and_estimator_fed_the_measured_state_equal_the_rows(scene, set):
    assert experiment_against_controller(scene, set) > 0


def test_scene_reference_and_reset():
    c = tddob.Controller.from_scene(PANDA)
    q0 = c.initial_position
    q_ref, qd_ref, qdd_ref = c.reference(0.0)
    assert np.array_equal(q_ref, q0) and qd_ref[0] != 0.0 and qdd_ref.shape == (7,)
    a = c.step(q0, np.zeros(7))
    c.step(q0, np.zeros(7))
    assert c.k == 2 and c.time == pytest.approx(0.002)
    c.reset()
    assert c.k == 0
    assert np.array_equal(c.step(q0, np.zeros(7)), a)
    # Lists and floats are accepted too.
    single = tddob.Controller("pd", kp=4.0, kd=2.0, nominal_inertia=0.5)
    assert single.step(0.0, 0.0, q_ref=1.0).tolist() == [0.5 * (2.0 * 0.0 + 4.0 * 1.0)]
    assert single.step([0.1], [0.0], None, [1.0]).shape == (1,)
