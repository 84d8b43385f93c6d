#!/usr/bin/env python3
"""Optional cross-check of a tddob run with the official Rerun Python SDK.

Reads OUT_DIR/recording.rrd with rerun-sdk==0.36.3 (`rerun.experimental.RrdReader`) and checks
that every time series in it equals the matching trajectory.csv column bit for bit, and that the
recording carries a blueprint. Not part of the Rust test suite:

    python3 -m venv .venv && .venv/bin/pip install rerun-sdk==0.36.3
    cargo run -p tddob -- run scenes/arms/planar-paper.toml --out out/planar
    .venv/bin/python tests/readback/check_recording.py out/planar

Exit code 0 when everything matches, 1 otherwise.
"""

import csv
import sys
from pathlib import Path

from rerun.experimental import RrdReader

# Entity → CSV column prefix (see the README, "Outputs").
SIGNALS = {
    "/tracking/q": "q",
    "/tracking/q_ref": "q_ref",
    "/torque/tau": "tau",
    "/disturbance/d_hat": "d_hat",
    "/disturbance/d_lumped": "d_lumped",
    "/disturbance/tau_ext": "tau_ext",
    "/disturbance/tau_ext_hat": "tau_ext_hat",
}


def read_series(path: Path) -> dict:
    """Entity path -> list of (sim_time in ns, [values per joint])."""
    reader = RrdReader(str(path))
    if not reader.blueprints():
        raise SystemExit(f"{path}: no blueprint store")
    series = {}
    for chunk in reader.stream().collect().stream():
        entity = str(chunk.entity_path)
        if entity not in SIGNALS or chunk.is_static:
            continue
        batch = chunk.to_record_batch()
        names = batch.schema.names
        scalars = next(n for n in names if n.endswith("Scalars:scalars"))
        times = batch.column("sim_time").cast("int64").to_pylist()
        values = batch.column(scalars).to_pylist()
        series.setdefault(entity, []).extend(zip(times, values))
    return series


def main() -> int:
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path("out")
    with open(out / "trajectory.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    joints = [c.split(".", 1)[1] for c in rows[0] if c.startswith("q.")]
    series = read_series(out / "recording.rrd")
    failures = 0
    for entity, prefix in SIGNALS.items():
        got = sorted(series.get(entity, []), key=lambda tv: tv[0])
        if len(got) != len(rows):
            print(f"{entity}: {len(got)} rows in the recording, {len(rows)} in the CSV")
            failures += 1
            continue
        worst = 0.0
        for (_, values), row in zip(got, rows):
            for j, name in enumerate(joints):
                worst = max(worst, abs(values[j] - float(row[f"{prefix}.{name}"])))
        status = "ok" if worst == 0.0 else "MISMATCH"
        failures += worst != 0.0
        print(f"{entity}: {len(got)} rows x {len(joints)} joints, max |rrd - csv| = {worst:.3e} {status}")
    print("OK: the recording reads back exactly" if failures == 0 else f"{failures} signal(s) differ")
    return 0 if failures == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
