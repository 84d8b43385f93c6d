#!/usr/bin/env python3
"""The default run against its peer: `tddob run` of a Panda scene against a Python loop over
`mujoco.mj_step` with the same TD-DOB law in numpy, the same payload and duration.

    python crates/python/benches/mujoco_peer.py [--duration 50] [--repeats 5]
        [--tddob target/debug/tddob] [--scene scenes/arms/panda-payload.toml]

The peer: MuJoCo simulates the scene's URDF (dynamics only, fingers locked, the payload's mass
given to a welded body at its attach time, as `examples/mujoco_panda.py` builds it); every
control period a numpy TD-DOB law (td-delayed: `τ = m̂·ū + d̂`, `d̂ = τ(t−T) − m̂·q̈(t−T)` with
`q̈` the mean acceleration of the last period, the PD outer loop `ū = q̈_ref + kd·ė + kp·e`,
the scene's sine reference, torques clamped at the URDF effort limits) reads q, q̇ and writes
`qfrc_applied`. Ours: the whole `tddob run SCENE --no-recording --set duration=D` process
(loading, checking, the analysis, the run, trajectory.csv and metrics.json).

Both are timed wall-clock, interleaved `--repeats` times; the ratio of the medians is printed
with its range (each repeat's ratio). Also printed, per 1 ms period: the user's own loop over
`mj_step` with `tddob.Controller.step`, and `tddob.Experiment.run`.
"""

from __future__ import annotations

import argparse
import math
import subprocess
import sys
import tempfile
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

try:
    import tomllib
except ImportError:  # Python < 3.11
    import tomli as tomllib  # type: ignore[no-redef]

import mujoco

ROOT = Path(__file__).resolve().parents[3]
sys.path.insert(0, str(ROOT / "crates" / "python" / "examples"))
from mujoco_panda import mujoco_model  # noqa: E402

import tddob  # noqa: E402


class NumpyTdDob:
    """The td-delayed law of the scene, in numpy, one call per control period."""

    def __init__(self, scene: dict, m_hat: np.ndarray, limits: np.ndarray, joints, q0):
        c = scene["controller"]
        self.kp, self.kd = float(c["kp"]), float(c["kd"])
        self.period = float(scene["control_period"])
        self.m_hat, self.limits = m_hat, limits
        self.n = len(joints)
        # The scene's references: a sine on the joints that have one, the initial pose held.
        self.hold = np.array(q0, float)
        self.sines = []
        for name, spec in scene.get("reference", {}).items():
            if spec.get("type") != "sine":
                raise SystemExit(f"{name}: only sine references are in the peer law")
            self.sines.append((joints.index(name), float(spec.get("offset", self.hold[joints.index(name)])),
                               float(spec["amplitude"]), float(spec["frequency"]), float(spec.get("phase", 0.0))))
        self.tau_prev = np.zeros(self.n)
        self.qd_prev = None

    def reference(self, t: float):
        q, qd, qdd = self.hold.copy(), np.zeros(self.n), np.zeros(self.n)
        for i, offset, a, f, phase in self.sines:
            w = 2.0 * math.pi * f
            s, c = math.sin(w * t + phase), math.cos(w * t + phase)
            q[i], qd[i], qdd[i] = offset + a * s, a * w * c, -a * w * w * s
        return q, qd, qdd

    def step(self, t: float, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        q_ref, qd_ref, qdd_ref = self.reference(t)
        u = qdd_ref + self.kd * (qd_ref - qd) + self.kp * (q_ref - q)
        if self.qd_prev is None:
            d_hat = np.zeros(self.n)
        else:
            qdd = (qd - self.qd_prev) / self.period
            d_hat = self.tau_prev - self.m_hat * qdd
        tau = np.clip(self.m_hat * u + d_hat, -self.limits, self.limits)
        self.tau_prev, self.qd_prev = tau, qd
        return tau


def effort_limits(scene_path: Path, scene: dict, joints) -> np.ndarray:
    robot = ET.parse(scene_path.parent / scene["plant"]["urdf"]).getroot()
    by_name = {j.get("name"): j for j in robot.findall("joint")}
    return np.array([float(by_name[j].find("limit").get("effort")) for j in joints])


def peer(model, scene, law: NumpyTdDob, joints, q0, duration: float) -> float:
    """Seconds of the MuJoCo + numpy loop over `duration` s."""
    data = mujoco.MjData(model)
    qadr = np.array([model.jnt_qposadr[model.joint(j).id] for j in joints])
    dadr = np.array([model.jnt_dofadr[model.joint(j).id] for j in joints])
    data.qpos[qadr] = q0
    mujoco.mj_forward(model, data)
    substeps = max(1, round(law.period / model.opt.timestep))
    payloads = [(model.body(f"payload{i}").id, float(p["mass"]), float(p.get("attach", 0.0)),
                 float(p.get("detach", math.inf))) for i, p in enumerate(scene.get("payload", []))]
    start = time.perf_counter()
    for k in range(round(duration / law.period)):
        t = k * law.period
        for body, mass, attach, detach in payloads:
            model.body_mass[body] = mass if attach <= t < detach else 1e-9
        data.qfrc_applied[dadr] = law.step(t, data.qpos[qadr], data.qvel[dadr].copy())
        for _ in range(substeps):
            mujoco.mj_step(model, data)
    return time.perf_counter() - start


def ours(binary: Path, scene_path: Path, duration: float, out: Path) -> float:
    start = time.perf_counter()
    subprocess.run([str(binary), "run", str(scene_path), "--no-recording", "--set", f"duration={duration}",
                    "--out", str(out)], check=True, capture_output=True)
    return time.perf_counter() - start


def controller_loop(model, scene_path: Path, joints, duration: float) -> float:
    """µs per period of a user's own loop: mj_step with `tddob.Controller.step`."""
    controller = tddob.Controller.from_scene(scene_path)
    data = mujoco.MjData(model)
    qadr = np.array([model.jnt_qposadr[model.joint(j).id] for j in joints])
    dadr = np.array([model.jnt_dofadr[model.joint(j).id] for j in joints])
    data.qpos[qadr] = controller.initial_position
    mujoco.mj_forward(model, data)
    steps = round(duration / controller.period)
    start = time.perf_counter()
    for _ in range(steps):
        data.qfrc_applied[dadr] = controller.step(data.qpos[qadr], data.qvel[dadr])
        mujoco.mj_step(model, data)
    return (time.perf_counter() - start) / steps * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scene", type=Path, default=ROOT / "scenes" / "arms" / "panda-payload.toml")
    parser.add_argument("--duration", type=float, default=50.0)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--tddob", type=Path, default=ROOT / "target" / "debug" / "tddob")
    parser.add_argument("--limit", type=float, default=None,
                        help="exit 1 when the median ratio is above this (a CI guard)")
    args = parser.parse_args()
    scene_path = args.scene.resolve()
    with open(scene_path, "rb") as f:
        scene = tomllib.load(f)
    model = mujoco_model(scene_path, scene)
    controller = tddob.Controller.from_scene(scene_path)
    joints, q0 = controller.joints, controller.initial_position
    limits = effort_limits(scene_path, scene, joints)
    periods = round(args.duration / float(scene["control_period"]))
    ratios, mine, theirs = [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(args.repeats):
            law = NumpyTdDob(scene, controller.nominal_inertia, limits, joints, q0)
            theirs.append(peer(model, scene, law, joints, q0, args.duration))
            mine.append(ours(args.tddob, scene_path, args.duration, Path(tmp) / f"run{r}"))
            ratios.append(mine[-1] / theirs[-1])
    med = lambda v: float(np.median(v))  # noqa: E731
    print(f"{scene.get('name')}, {args.duration:g} s ({periods} periods), MuJoCo {mujoco.__version__}, "
          f"{args.repeats} interleaved repeats:")
    print(f"  tddob run --no-recording, whole process: {med(mine):.3f} s ({med(mine) / periods * 1e6:.1f} µs/period)")
    print(f"  MuJoCo + numpy TD-DOB loop:              {med(theirs):.3f} s ({med(theirs) / periods * 1e6:.1f} µs/period)")
    print(f"  ratio (ours / peer): median {med(ratios):.2f}, range {min(ratios):.2f}–{max(ratios):.2f}")
    short = min(args.duration, 5.0)
    print(f"  mj_step + tddob.Controller.step, from Python: {controller_loop(model, scene_path, joints, short):.1f} µs/period")
    experiment = tddob.Experiment(scene_path, set={"duration": short})
    start = time.perf_counter()
    experiment.run()
    print(f"  tddob.Experiment.run():                     "
          f"{(time.perf_counter() - start) / round(short / controller.period) * 1e6:.1f} µs/period")
    if args.limit is not None and med(ratios) > args.limit:
        print(f"error: the median ratio {med(ratios):.2f} is above {args.limit}", file=sys.stderr)
        sys.exit(1)


if __name__ == "__main__":
    main()
