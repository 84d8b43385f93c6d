"""`tddob.run`: the trajectory and metrics the CLI writes, bit for bit."""

from __future__ import annotations

import json

import numpy as np
import pytest

import tddob
from conftest import PANDA, PAPER, SCENES, assert_same_trajectory, read_csv

SCENE_CASES = [
    PAPER,
    PANDA,
    SCENES / "paper-rapier" / "plant2-damped.toml",
    SCENES / "arms" / "planar-paper.toml",
    SCENES / "arms" / "panda-collision.toml",
    SCENES / "arms" / "panda-press-friction.toml",
    SCENES / "arms" / "ur5-payload.toml",
]


@pytest.mark.parametrize("scene", SCENE_CASES, ids=lambda p: p.stem)
def test_trajectory_equals_the_cli_csv_bit_for_bit(scene, cli, tmp_path):
    cli("run", scene, "--out", tmp_path / "cli", "--no-recording")
    header, columns = read_csv(tmp_path / "cli" / "trajectory.csv")
    run = tddob.run(scene)
    assert run.out is None
    assert len(run) == len(columns["t"]) > 0
    assert_same_trajectory(run.trajectory, header, columns)
    # ... and the metrics are metrics.json's.
    with open(tmp_path / "cli" / "metrics.json") as f:
        assert run.metrics == json.load(f)
    assert run.warnings == run.metrics["warnings"]


def test_overrides_as_dict_or_list_are_the_clis_set(cli, tmp_path):
    cli("run", PANDA, "--out", tmp_path / "cli", "--no-recording",
        "--set", "controller.variant=pd-gravity", "--set", "controller.kp=100", "--set", "duration=2.5")
    header, columns = read_csv(tmp_path / "cli" / "trajectory.csv")
    as_dict = tddob.run(PANDA, set={"controller.variant": "pd-gravity", "controller.kp": 100, "duration": 2.5})
    as_list = tddob.run(PANDA, set=["controller.variant=pd-gravity", "controller.kp=100", "duration=2.5"])
    assert_same_trajectory(as_dict.trajectory, header, columns)
    assert_same_trajectory(as_list.trajectory, header, columns)
    assert as_dict.metrics["variant"] == "pd-gravity"


def test_with_out_it_writes_the_clis_folder(cli, tmp_path):
    cli("run", PAPER, "--out", tmp_path / "cli", "--no-recording")
    run = tddob.run(PAPER, out=tmp_path / "py")
    assert str(run.out) == str(tmp_path / "py")
    written = sorted(p.name for p in (tmp_path / "py").iterdir() if not p.name.startswith("."))
    assert written == ["metrics.json", "trajectory.csv"]
    assert (tmp_path / "py" / "trajectory.csv").read_bytes() == (tmp_path / "cli" / "trajectory.csv").read_bytes()
    with open(tmp_path / "py" / "metrics.json") as f:
        assert json.load(f) == run.metrics
    header, columns = read_csv(tmp_path / "cli" / "trajectory.csv")
    assert_same_trajectory(run.trajectory, header, columns)


def test_recording_writes_the_rerun_file(tmp_path):
    run = tddob.run(PAPER, out=tmp_path / "rec", recording=True)
    assert (tmp_path / "rec" / "recording.rrd").stat().st_size > 0
    assert len(run) == 1000
    with pytest.raises(ValueError, match="needs out"):
        tddob.run(PAPER, recording=True)


def test_without_out_nothing_is_written(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    tddob.run(PAPER)
    assert list(tmp_path.iterdir()) == []


def test_header_follows_the_signal_table():
    run = tddob.run(PAPER)
    csv_signals = [name for name, s in tddob.signals().items() if s["csv"]]
    assert list(run.trajectory) == ["t"] + [f"{s}.y" for s in csv_signals]
    assert tddob.csv_header(["y"]) == list(run.trajectory)


def test_to_pandas():
    pd = pytest.importorskip("pandas")
    run = tddob.run(PAPER)
    frame = run.to_pandas()
    assert isinstance(frame, pd.DataFrame)
    assert list(frame.columns) == list(run.trajectory)
    assert np.array_equal(frame["q.y"].to_numpy(), run.trajectory["q.y"])
    assert frame.index.name == "t"


def test_experiment_steps_are_the_run(cli, tmp_path):
    """Stepping by hand gives the run's rows; the state is readable in between."""
    run = tddob.run(PANDA, set={"duration": 2.5})
    e = tddob.Experiment(PANDA, set={"duration": 2.5})
    assert e.joints == run.joints and e.steps == 2500 and e.time == 0.0
    first = e.step()
    assert first["t"] == 0.0 and e.k == 1 and e.time == e.period
    for i, j in enumerate(e.joints):
        assert first["q"][i] == run.trajectory[f"q.{j}"][0]
        assert first["tau"][i] == run.trajectory[f"tau.{j}"][0]
    state = e.state
    assert np.array_equal(state["q"], [run.trajectory[f"q.{j}"][1] for j in e.joints])
    assert np.array_equal(state["torque"], first["tau"])
    rest = e.run(1999)
    assert len(rest["t"]) == 1999 and e.k == 2000
    rest2 = e.run()
    assert e.finished and len(rest2["t"]) == 500
    whole = e.trajectory
    assert list(whole) == list(run.trajectory)
    for name, column in run.trajectory.items():
        assert np.array_equal(whole[name], column), name
    assert e.metrics() == run.metrics
    with pytest.raises(RuntimeError, match="finished"):
        e.step()
