#!/usr/bin/env python3
"""Per-call cost of `tddob.Controller.step` from Python (the Rust law behind a PyO3 call).

    python crates/python/benches/controller_step.py [--calls N] [--repeats R]

Prints µs per call, best of R repeats of N calls, for: the paper plant (1 joint, td-direct),
the Panda of scenes/arms/panda-payload.toml (7 joints, td-delayed, the scene's reference
computed inside), the Panda with the reference passed in, and pd-gravity (g(q) of the URDF model
by recursive Newton–Euler in each call). Inputs are float64 numpy arrays; a list input is shown
for comparison.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

import tddob

ROOT = Path(__file__).resolve().parents[3]
PAPER = ROOT / "scenes" / "paper" / "plant2-damped.toml"
PANDA = ROOT / "scenes" / "arms" / "panda-payload.toml"


def best_of(repeats, calls, body):
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        body(calls)
        best = min(best, (time.perf_counter() - start) / calls)
    return best * 1e6


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--calls", type=int, default=100_000)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()

    cases = []

    paper = tddob.Controller.from_scene(PAPER)
    q1, z1 = np.array([0.1]), np.zeros(1)
    r1 = np.array([1.0])

    def paper_loop(n):
        step = paper.step
        for _ in range(n):
            step(q1, z1, z1, r1, z1, z1)

    cases.append(("paper plant, 1 joint, td-direct, arrays", paper_loop))

    panda = tddob.Controller.from_scene(PANDA)
    q7 = panda.initial_position
    z7 = np.zeros(7)

    def panda_scene_reference(n):
        step = panda.step
        for _ in range(n):
            step(q7, z7)

    cases.append(("Panda, 7 joints, td-delayed, scene reference", panda_scene_reference))

    q_ref, qd_ref, qdd_ref = panda.reference(0.0)

    def panda_given_reference(n):
        step = panda.step
        for _ in range(n):
            step(q7, z7, None, q_ref, qd_ref, qdd_ref)

    cases.append(("Panda, 7 joints, td-delayed, reference given", panda_given_reference))

    ql, zl = q7.tolist(), z7.tolist()
    rl = q_ref.tolist()

    def panda_lists(n):
        step = panda.step
        for _ in range(n):
            step(ql, zl, None, rl, zl, zl)

    cases.append(("Panda, 7 joints, td-delayed, lists", panda_lists))

    gravity = tddob.Controller.from_scene(PANDA, set={"controller.variant": "pd-gravity"})

    def panda_gravity(n):
        step = gravity.step
        for _ in range(n):
            step(q7, z7)

    cases.append(("Panda, 7 joints, pd-gravity (RNEA g(q) per call)", panda_gravity))

    def empty_call(n):
        f = np.zeros
        for _ in range(n):
            f(7)

    cases.append(("(reference point: np.zeros(7))", empty_call))

    print(f"Controller.step, best of {args.repeats} x {args.calls} calls:")
    for label, body in cases:
        print(f"  {label:<52} {best_of(args.repeats, args.calls, body):6.2f} µs/call")


if __name__ == "__main__":
    main()
