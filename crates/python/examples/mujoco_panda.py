#!/usr/bin/env python3
"""The project's TD-DOB driving MuJoCo's Panda, beside the Rapier run and PD + gravity.

The controller is the Rust law of ``scenes/arms/panda-payload.toml``
(``tddob.Controller.from_scene``): its gains, its m̂ (the scaled diagonal of the URDF's
M(q0)), the URDF effort limits and the scene's reference (joint 1 sweeps ±0.4 rad at 0.2 Hz,
the others hold the ready pose). MuJoCo simulates the same URDF, loaded with its URDF compiler
(meshes and contacts dropped: the scene has no obstacles), with the finger joints locked as
the scene locks them, under the same 2 kg payload picked up by the hand at 2 s. Nothing about
the payload reaches the controller: the TD-DOB must take it as disturbance.

Printed: the RMS tracking error of the worst joint over the whole run and after the pickup,
for the TD-DOB and for PD + gravity (``pd-gravity``: PD plus g(q) of the nominal URDF model),
each on MuJoCo and on Rapier (``tddob.run`` of the same scene).

    python crates/python/examples/mujoco_panda.py [--scene SCENE] [--duration S]
"""

from __future__ import annotations

import argparse
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Dict, List, Optional

import numpy as np

try:
    import tomllib
except ImportError:  # Python < 3.11
    import tomli as tomllib  # type: ignore[no-redef]

import mujoco

import tddob

ROOT = Path(__file__).resolve().parents[3]
SCENE = ROOT / "scenes" / "arms" / "panda-payload.toml"
TD_DOB = "td-delayed"
PD_GRAVITY = "pd-gravity"


def _floats(text: Optional[str], default=(0.0, 0.0, 0.0)) -> List[float]:
    return [float(v) for v in text.split()] if text else list(default)


def _text(values) -> str:
    return " ".join(repr(float(v)) for v in values)


def mujoco_model(scene_path: Path, scene: dict) -> mujoco.MjModel:
    """The scene's URDF as a MuJoCo model: dynamics only, locked joints welded at their
    positions, one massless body per payload (given its mass when it is attached)."""
    plant = scene["plant"]
    robot = ET.parse(scene_path.parent / plant["urdf"]).getroot()
    for link in robot.findall("link"):
        for tag in ("visual", "collision"):
            for element in link.findall(tag):
                link.remove(element)
    locked = plant.get("locked_joints", {})
    for joint in robot.findall("joint"):
        name = joint.get("name")
        if name not in locked:
            continue
        if joint.get("type") != "prismatic":
            raise SystemExit(f"{name}: only prismatic joints are locked by this example")
        axis = _floats(joint.find("axis").get("xyz"), (1.0, 0.0, 0.0))
        origin = joint.find("origin")
        xyz = _floats(origin.get("xyz"))
        origin.set("xyz", _text(x + locked[name] * a for x, a in zip(xyz, axis)))
        joint.set("type", "fixed")
        for tag in ("axis", "limit", "dynamics", "mimic", "safety_controller"):
            for element in joint.findall(tag):
                joint.remove(element)
    for i, payload in enumerate(scene.get("payload", [])):
        link = ET.SubElement(robot, "link", name=f"payload{i}")
        inertial = ET.SubElement(link, "inertial")
        ET.SubElement(inertial, "origin", xyz=_text(payload.get("com", [0, 0, 0])), rpy="0 0 0")
        ET.SubElement(inertial, "mass", value="1e-9")
        ET.SubElement(inertial, "inertia", ixx="1e-12", iyy="1e-12", izz="1e-12", ixy="0", ixz="0", iyz="0")
        joint = ET.SubElement(robot, "joint", name=f"payload{i}_weld", type="fixed")
        ET.SubElement(joint, "parent", link=payload["link"])
        ET.SubElement(joint, "child", link=f"payload{i}")
        ET.SubElement(joint, "origin", xyz="0 0 0", rpy="0 0 0")
    extension = ET.SubElement(robot, "mujoco")
    ET.SubElement(extension, "compiler", discardvisual="true", fusestatic="false", balanceinertia="true")
    model = mujoco.MjModel.from_xml_string(ET.tostring(robot, encoding="unicode"))
    model.opt.timestep = float(plant.get("physics_dt", 0.001))
    model.opt.gravity[:] = plant.get("gravity", [0.0, 0.0, -9.81])
    if plant.get("ideal_joints", False):
        model.dof_damping[:] = 0.0
        model.dof_frictionloss[:] = 0.0
    return model


def simulate(model: mujoco.MjModel, scene: dict, controller: tddob.Controller, duration: float) -> Dict[str, np.ndarray]:
    """Closes the loop: every control period the controller reads MuJoCo's q, q̇ and its
    torque is applied (held) over the period's physics steps."""
    data = mujoco.MjData(model)
    joints = controller.joints
    qadr = np.array([model.jnt_qposadr[model.joint(j).id] for j in joints])
    dadr = np.array([model.jnt_dofadr[model.joint(j).id] for j in joints])
    data.qpos[qadr] = controller.initial_position
    mujoco.mj_forward(model, data)
    period = controller.period
    substeps = max(1, round(period / model.opt.timestep))
    steps = round(duration / period)
    payloads = []
    for i, p in enumerate(scene.get("payload", [])):
        body = model.body(f"payload{i}").id
        payloads.append((body, float(p["mass"]), np.array(p.get("inertia", [0.0, 0.0, 0.0]), float),
                         float(p.get("attach", 0.0)), float(p.get("detach", np.inf))))
    t_all = np.empty(steps)
    e_all = np.empty((steps, len(joints)))
    for k in range(steps):
        t = k * period
        for body, mass, inertia, attach, detach in payloads:
            on = attach <= t < detach
            model.body_mass[body] = mass if on else 1e-9
            model.body_inertia[body] = inertia if on else 1e-12
        q, qd = data.qpos[qadr].copy(), data.qvel[dadr].copy()
        q_ref, _, _ = controller.reference(t)
        tau = controller.step(q, qd)
        t_all[k], e_all[k] = t, q_ref - q
        data.qfrc_applied[dadr] = tau
        for _ in range(substeps):
            mujoco.mj_step(model, data)
        if not np.all(np.isfinite(data.qvel)):
            raise RuntimeError(f"MuJoCo diverged at t = {t:.3f} s")
    return {"t": t_all, "e": e_all}


def worst_rms(t: np.ndarray, e: np.ndarray, start: float = 0.0) -> float:
    """RMS of e over t ≥ start, of the worst joint (the compare table's figure)."""
    window = t >= start
    return float(np.sqrt(np.mean(e[window] ** 2, axis=0)).max())


def rapier(scene_path: Path, variant: str, duration: float, joints: List[str]) -> Dict[str, np.ndarray]:
    run = tddob.run(scene_path, set={"controller.variant": variant, "duration": duration})
    return {"t": run.trajectory["t"], "e": np.column_stack([run.trajectory[f"e.{j}"] for j in joints])}


def main(argv: Optional[List[str]] = None) -> Dict[str, Dict[str, Dict[str, float]]]:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scene", type=Path, default=SCENE)
    parser.add_argument("--duration", type=float, default=None, help="s [default: the scene's]")
    args = parser.parse_args(argv)
    scene_path = args.scene.resolve()
    with open(scene_path, "rb") as f:
        scene = tomllib.load(f)
    duration = args.duration or float(scene["duration"])
    pickup = min((float(p.get("attach", 0.0)) for p in scene.get("payload", [])), default=0.0)
    model = mujoco_model(scene_path, scene)
    results: Dict[str, Dict[str, Dict[str, float]]] = {}
    timings = {}
    for variant in (TD_DOB, PD_GRAVITY):
        controller = tddob.Controller.from_scene(scene_path, set={"controller.variant": variant})
        start = time.perf_counter()
        mj = simulate(model, scene, controller, duration)
        timings[variant] = time.perf_counter() - start
        rp = rapier(scene_path, variant, duration, controller.joints)
        results[variant] = {
            sim: {"all": worst_rms(r["t"], r["e"]), "after_pickup": worst_rms(r["t"], r["e"], pickup)}
            for sim, r in (("mujoco", mj), ("rapier", rp))
        }
    name = scene.get("name", scene_path.stem)
    print(f"{name}: RMS tracking error of the worst joint, rad (MuJoCo {mujoco.__version__}, "
          f"{duration:g} s, payload picked up at {pickup:g} s)")
    print()
    print("| controller | MuJoCo, all | MuJoCo, after pickup | Rapier, all | Rapier, after pickup |")
    print("|---|---:|---:|---:|---:|")
    for variant, label in ((TD_DOB, f"TD-DOB ({TD_DOB})"), (PD_GRAVITY, "PD + gravity")):
        r = results[variant]
        print(f"| {label} | {r['mujoco']['all']:.3e} | {r['mujoco']['after_pickup']:.3e} | "
              f"{r['rapier']['all']:.3e} | {r['rapier']['after_pickup']:.3e} |")
    print()
    ratio = results[PD_GRAVITY]["mujoco"]["all"] / results[TD_DOB]["mujoco"]["all"]
    print(f"On MuJoCo the TD-DOB's error is {ratio:.1f}x smaller than PD + gravity's; "
          f"the MuJoCo loop ran {timings[TD_DOB] * 1e6 / round(duration / 0.001):.1f} µs per 1 ms period "
          f"(Controller.step + mj_step, from Python).")
    return results


if __name__ == "__main__":
    main()
    sys.exit(0)
