#!/usr/bin/env python3
"""The Markdown table of an encoder trade-off sweep (scenes/sweeps/encoder-tradeoff.sh): per
run, the RMS torque noise measured against the noise-free twin and predicted by the analysis,
and the RMS tracking error; then, per resolution and T, the Q bandwidth with the least error.

    python3 scenes/sweeps/trade_off_table.py SUMMARY.json JOINT WINDOW
(standard library only)
"""
import json, math, sys

summary_path, joint, window = sys.argv[1:4]
with open(summary_path) as f:
    summary = json.load(f)
window_key = f"joints.{joint}.windows.{window}"
print(f"\n{summary['sweep']['scene']}, joint `{joint}`, window `{window}`:\n")
print("| T (ms) | counts | Q bandwidth (rad/s) | RMS torque noise, measured | predicted | measured/predicted | RMS tracking error |")
print("|---:|---:|---:|---:|---:|---:|---:|")
best = {}
for run in summary["runs"]:
    v, m = run["values"], run["metrics"]
    period = float(v["control_period"])
    counts = int(float(v["sensors.encoder_resolution"]))
    bandwidth = float(v["controller.q_filter.bandwidth"])
    if run["diverged"]:
        print(f"| {period * 1e3:g} | 2^{round(math.log2(counts))} | {bandwidth:g} | diverged | | | |")
        continue
    measured = m[f"{window_key}.sensor_noise.torque_rms"]
    predicted = m.get(f"prediction.noise.{joint}.torque_rms", float("nan"))
    error = m[f"{window_key}.rms_error"]
    print(f"| {period * 1e3:g} | 2^{round(math.log2(counts))} | {bandwidth:g} | {measured:.3e} | "
          f"{predicted:.3e} | {measured / predicted:.3f} | {error:.3e} |")
    key = (period, counts)
    if key not in best or error < best[key][1]:
        best[key] = (bandwidth, error)
print("\nLeast RMS tracking error over the Q bandwidths swept:\n")
print("| T (ms) | counts | Q bandwidth (rad/s) | RMS tracking error |")
print("|---:|---:|---:|---:|")
for (period, counts), (bandwidth, error) in sorted(best.items()):
    print(f"| {period * 1e3:g} | 2^{round(math.log2(counts))} | {bandwidth:g} | {error:.3e} |")
