#!/usr/bin/env python3
"""The encoder trade-off of the TD-DOB, measured: plant 2 (scenes/sensors/plant2-encoder.toml)
and the Panda (scenes/arms/panda-encoder.toml) swept over encoder resolution x Q bandwidth x T.
Each point runs twice, with the encoder and without it, and the RMS of the torque difference
is the torque noise the encoder causes; beside it, what `tddob analyze` predicts and the RMS
tracking error of the settled window. Prints a Markdown table per scene.

Run from anywhere (standard library only; runs the CLI through cargo, or $TDDOB):
    python3 scenes/sweeps/encoder_tradeoff.py [--quick]
"""
import csv, json, math, os, subprocess, sys, tempfile

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
# The CLI: $TDDOB if set (a built binary), else through cargo.
TDDOB = [os.environ["TDDOB"]] if os.environ.get("TDDOB") else ["cargo", "run", "-q", "-p", "tddob", "--"]
QUICK = "--quick" in sys.argv

def tddob(*args):
    r = subprocess.run(TDDOB + list(args), cwd=ROOT, capture_output=True, text=True)
    if r.returncode != 0:
        raise SystemExit(f"tddob {' '.join(args)}: {r.stderr.strip()}")
    return r.stdout

def sets(overrides):
    return [a for o in overrides for a in ("--set", o)]

def run(scene, overrides, out):
    tddob("run", scene, "--no-recording", "--out", out, *sets(overrides))
    with open(os.path.join(out, "trajectory.csv")) as f:
        rows = list(csv.reader(f))
    with open(os.path.join(out, "metrics.json")) as f:
        metrics = json.load(f)
    return rows[0], [[float(x) for x in r] for r in rows[1:]], metrics

def sweep(scene, joint, window, start, counts_key):
    resolutions = [2**12, 2**16, 2**20] if QUICK else [2**12, 2**14, 2**16, 2**18, 2**20]
    filters = [30.0, 100.0, 300.0, None]
    periods = [0.001] if QUICK else [0.001, 0.002]
    print(f"\n{scene}, joint {joint} (RMS over t >= {start} s):\n")
    print("| T (ms) | counts | Q bandwidth (rad/s) | RMS torque noise, measured | predicted | RMS error (rad or m) |")
    print("|---:|---:|---:|---:|---:|---:|")
    with tempfile.TemporaryDirectory() as tmp:
        for period in periods:
            for w in filters:
                q = ('controller.q_filter={type="identity"}' if w is None
                     else f'controller.q_filter={{type="low-pass", order=1, bandwidth={w}}}')
                base = [f"control_period={period}", q, "sensors.velocity=\"difference\""]
                clean_out = os.path.join(tmp, "clean")
                header, clean, _ = run(scene, base + ["sensors.encoder_resolution=1e15"], clean_out)
                col = header.index(f"tau.{joint}")
                t0 = header.index("t")
                for n in resolutions:
                    o = base + [f"{counts_key}={n}"]
                    _, noisy, metrics = run(scene, o, os.path.join(tmp, f"n{n}"))
                    d = [b[col] - a[col] for a, b in zip(clean, noisy) if a[t0] >= start]
                    measured = math.sqrt(sum(x * x for x in d) / len(d))
                    report = json.loads(tddob("analyze", scene, "--json", "--samples", "1", *sets(o)))
                    predicted = report["noise"][joint]["torque_rms"]
                    error = metrics["joints"][joint]["windows"][window]["rms_error"]
                    label = "Q = 1" if w is None else f"{w:g}"
                    print(f"| {period * 1e3:g} | 2^{int(math.log2(n))} | {label} | {measured:.3e} | {predicted:.3e} | {error:.3e} |")

sweep("scenes/sensors/plant2-encoder.toml", "y", "settled", 5.0, "sensors.encoder_resolution")
sweep("scenes/arms/panda-encoder.toml", "panda_joint1", "carrying", 0.5, "sensors.encoder_resolution")
