#!/usr/bin/env python3
"""Optional cross-check of a tddob run with the official Rerun Python SDK.

Reads OUT_DIR/recording.rrd with rerun-sdk==0.36.3 (`rerun.experimental.RrdReader`) and checks
that every per-joint time series in it (`/<group>/<joint>/<signal>`) equals the matching
trajectory.csv column bit for bit, and that the recording carries a blueprint. Given the folder
of a `tddob compare`, it checks OUT_DIR/comparison.rrd the same way against every controller's
trajectory.csv (`/compare/<controller>/<group>/<joint>/<signal>`). Not part of the Rust suite:

    python3 -m venv .venv && .venv/bin/pip install rerun-sdk==0.36.3
    cargo run -p tddob -- run scenes/arms/planar-paper.toml --out out/planar
    .venv/bin/python tests/readback/check_recording.py out/planar
    cargo run -p tddob -- compare scenes/arms/planar-paper.toml --controllers pd,td-delayed --out out/cmp
    .venv/bin/python tests/readback/check_recording.py out/cmp

Exit code 0 when everything matches, 1 otherwise.
"""

import csv
import sys
from pathlib import Path

from rerun.experimental import RrdReader

# (group, signal) of the recording → CSV column prefix (see the README, "Outputs").
SIGNALS = {
    ("tracking", "q"): "q",
    ("tracking", "q_ref"): "q_ref",
    ("torque", "tau"): "tau",
    ("disturbance", "d_hat"): "d_hat",
    ("disturbance", "d_lumped"): "d_lumped",
    ("disturbance", "tau_ext"): "tau_ext",
    ("disturbance", "tau_ext_hat"): "tau_ext_hat",
}


def read_series(path: Path) -> dict:
    """Entity path -> list of (sim_time in ns, value)."""
    reader = RrdReader(str(path))
    if not reader.blueprints():
        raise SystemExit(f"{path}: no blueprint store")
    series = {}
    for chunk in reader.stream().collect().stream():
        if chunk.is_static:
            continue
        batch = chunk.to_record_batch()
        names = batch.schema.names
        scalars = [n for n in names if n.endswith("Scalars:scalars")]
        if not scalars or "sim_time" not in names:
            continue
        times = batch.column("sim_time").cast("int64").to_pylist()
        values = [v[0] for v in batch.column(scalars[0]).to_pylist()]
        series.setdefault(str(chunk.entity_path), []).extend(zip(times, values))
    return series


def check(series: dict, prefix: str, trajectory: Path) -> int:
    """Compares the series under `prefix` with one trajectory.csv; returns the failures."""
    with open(trajectory, newline="") as f:
        rows = list(csv.DictReader(f))
    joints = [c.split(".", 1)[1] for c in rows[0] if c.startswith("q.")]
    failures = 0
    for (group, signal), column in SIGNALS.items():
        for joint in joints:
            entity = f"{prefix}/{group}/{joint}/{signal}"
            got = sorted(series.get(entity, []), key=lambda tv: tv[0])
            if len(got) != len(rows):
                print(f"{entity}: {len(got)} rows in the recording, {len(rows)} in the CSV")
                failures += 1
                continue
            worst = max(abs(v - float(row[f"{column}.{joint}"])) for (_, v), row in zip(got, rows))
            failures += worst != 0.0
            status = "ok" if worst == 0.0 else "MISMATCH"
            print(f"{entity}: {len(got)} rows, max |rrd - csv| = {worst:.3e} {status}")
    return failures


def main() -> int:
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path("out")
    if (out / "comparison.rrd").exists():
        series = read_series(out / "comparison.rrd")
        controllers = sorted({e.split("/")[2] for e in series if e.startswith("/compare/")})
        failures = sum(
            check(series, f"/compare/{c}", out / c / "trajectory.csv") for c in controllers
        )
        if not controllers:
            print("comparison.rrd: no /compare/<controller> series")
            failures = 1
    else:
        failures = check(read_series(out / "recording.rrd"), "", out / "trajectory.csv")
    print("OK: the recording reads back exactly" if failures == 0 else f"{failures} series differ")
    return 0 if failures == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
