"""`[metrics] sensor_noise = true`: the run steps a noise-free twin, and every window's metrics
gain `sensor_noise` (`torque_rms`, `error_rms`), beside the analysis's `prediction.noise`."""

from __future__ import annotations

import json

import pytest

import tddob
from conftest import PAPER, SCENES

ENCODER = SCENES / "sensors" / "plant2-encoder.toml"


def noise(metrics, window="settled", joint="y"):
    return metrics["joints"][joint]["windows"][window]["sensor_noise"]


@pytest.fixture(scope="module")
def run():
    return tddob.run(ENCODER)


def test_the_measured_noise_is_the_predicted_one_and_the_clis(run, cli, tmp_path):
    measured = noise(run.metrics)
    predicted = run.metrics["prediction"]["noise"]["y"]
    assert set(measured) == {"torque_rms", "error_rms"}
    assert measured["torque_rms"] > 0
    assert measured["torque_rms"] == pytest.approx(predicted["torque_rms"], rel=0.10)
    assert measured["error_rms"] == pytest.approx(predicted["error_rms"], rel=0.10)
    cli("run", ENCODER, "--out", tmp_path / "cli", "--no-recording")
    with open(tmp_path / "cli" / "metrics.json") as f:
        written = json.load(f)
    for key in ["torque_rms", "error_rms"]:
        assert measured[key] == pytest.approx(noise(written)[key], rel=1e-12, abs=0), key
    # Every window has them, the whole run's too.
    assert noise(run.metrics, "all")["torque_rms"] > 0


def test_a_stepped_experiment_has_the_runs_metrics_bit_for_bit(run):
    e = tddob.Experiment(ENCODER)
    for _ in range(3):
        e.step()
    # The twin covers what was stepped; a window not reached yet has no noise figure (null).
    early = e.metrics()
    assert noise(early, "all")["torque_rms"] >= 0
    assert noise(early) is None
    half = e.run(e.steps // 2)
    assert len(half["t"]) == e.steps // 2
    assert noise(e.metrics())["torque_rms"] > 0
    e.run()
    assert e.finished
    assert e.metrics() == run.metrics


def test_a_sweep_row_holds_the_noise_of_its_run():
    short = {"duration": 6.0}
    rows = tddob.sweep(ENCODER, grid={"controller.q_filter.bandwidth": [50, 100]}, set=short, jobs=2)
    assert [r["values"] for r in rows] == [
        {"controller.q_filter.bandwidth": "50"},
        {"controller.q_filter.bandwidth": "100"},
    ]
    for row, bandwidth in zip(rows, [50, 100]):
        alone = tddob.run(ENCODER, set={**short, "controller.q_filter.bandwidth": bandwidth}).metrics
        m = row["metrics"]
        for key in ["torque_rms", "error_rms"]:
            assert m[f"joints.y.windows.settled.sensor_noise.{key}"] == noise(alone)[key]
            assert m[f"prediction.noise.y.{key}"] == alone["prediction"]["noise"]["y"][key]
    # A wider Q lets more of the encoder's noise into the torque.
    key = "joints.y.windows.settled.sensor_noise.torque_rms"
    assert rows[1]["metrics"][key] > rows[0]["metrics"][key]


def test_compare_reports_it_too():
    result = tddob.compare(ENCODER, controllers=["td-delayed"], set={"duration": 6.0})
    assert noise(result["td-delayed"])["torque_rms"] > 0


def test_without_the_twin_there_is_no_noise_entry():
    r = tddob.run(PAPER, set={"duration": 1.0})
    for window in r.metrics["joints"]["y"]["windows"].values():
        assert "sensor_noise" not in window
    # ... and `set=` turns the twin off.
    twin = tddob.run(ENCODER, set={"metrics.sensor_noise": False, "duration": 6.0})
    assert "sensor_noise" not in twin.metrics["joints"]["y"]["windows"]["settled"]
