"""The C ABI's examples against `tddob.Controller.step` and `tddob.Estimator.update`: the
torques (and estimates) that the C and C++ loops got through crates/capi are what the Python
module computes on the same inputs, bit for bit.

The traces are written by `.ci/capi-examples` (into `$CARGO_TARGET_DIR/capi-examples`), which
`.ci/run` runs before this suite; outside CI the test skips when they are missing.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

import tddob
from conftest import ROOT

TRACES = Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target")) / "capi-examples"


def read_trace(name: str):
    """The header (key → words) and the samples (name → float array) of a trace."""
    path = TRACES / name
    if not path.exists():
        if os.environ.get("CI"):
            pytest.fail(f"{path} is missing: .ci/capi-examples writes it")
        pytest.skip(f"{path} is missing: run .ci/capi-examples")
    header, samples = {}, []
    for line in path.read_text().splitlines():
        if line.startswith("#"):
            continue
        key, *words = line.split()
        if key == "sample":
            samples.append({})
        elif samples:
            samples[-1][key] = np.array([float.fromhex(w) for w in words])
        else:
            header[key] = words
    return header, samples


def numbers(header, key):
    return [float.fromhex(w) for w in header[key]]


def same_bits(a, b) -> bool:
    return np.array_equal(np.asarray(a, dtype=np.float64).view(np.uint64),
                          np.asarray(b, dtype=np.float64).view(np.uint64))


def test_the_c_loop_torques_are_tddob_controller_step_bit_for_bit():
    header, samples = read_trace("two_mass_loop.trace")
    order, bandwidth, discretisation = header["q_filter"]
    controller = tddob.Controller(
        header["variant"][0],
        kp=numbers(header, "kp"),
        kd=numbers(header, "kd"),
        nominal_inertia=numbers(header, "nominal_inertia"),
        torque_limit=numbers(header, "torque_limit"),
        q_filter={"type": "low-pass", "order": int(order), "bandwidth": float.fromhex(bandwidth),
                  "discretisation": discretisation},
        period=numbers(header, "period")[0],
    )
    assert len(samples) == 3000
    for k, s in enumerate(samples):
        tau = controller.step(s["q"], s["qd"], s["qdd"], s["q_ref"], s["qd_ref"], s["qdd_ref"])
        assert same_bits(tau, s["tau"]), f"sample {k}: {tau} vs {s['tau']}"
    # The loop did its job: the force steps (5 N, -3 N) are in the estimate d^ at the end,
    # with the spring between the masses (the controller does not know it) held too.
    assert np.all(np.abs(controller.d_hat - samples[-1]["tau"]) < 1e-6)


def test_the_cpp_controller_torques_and_estimates_are_the_python_modules_bit_for_bit():
    header, samples = read_trace("effort_controller.trace")
    scene, overrides = header["scene"][0], header["set"]
    controller = tddob.Controller.from_scene(scene, set=overrides)
    estimator = tddob.Estimator.from_scene(scene, set=overrides)
    assert controller.period == 0.001 and len(samples) == 10000
    previous = np.zeros(1)
    for k, s in enumerate(samples):
        estimate = estimator.update(s["q"], s["qd"], previous)
        assert same_bits(estimate, s["tau_ext"]), f"sample {k}"
        # No q_ref: the scene's reference at t = k*T, as the C ABI's NULL q_ref.
        tau = controller.step(s["q"], s["qd"], s["qdd"])
        assert same_bits(tau, s["tau"]), f"sample {k}: {tau} vs {s['tau']}"
        previous = tau
