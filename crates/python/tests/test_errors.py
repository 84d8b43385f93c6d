"""Errors: the CLI's one-line messages, as SceneError / DivergedError."""

from __future__ import annotations

import numpy as np
import pytest

import tddob
from conftest import PAPER, ROOT, assert_same_trajectory, cli_error, read_csv


def scene_with(tmp_path, old, new):
    text = PAPER.read_text()
    assert old in text
    path = tmp_path / "scene.toml"
    path.write_text(text.replace(old, new))
    return path


def cases(tmp_path):
    """(label, scene, overrides): one of every kind of input error."""
    return [
        ("bad field value", PAPER, ["duration=-1"]),
        ("bad value type", PAPER, ["controller.kp=fast"]),
        ("unknown override field", PAPER, ["controller.kpp=1"]),
        ("unknown field in the file", scene_with(tmp_path, "kd = 20.0", "kdd = 20.0"), []),
        ("unknown variant", PAPER, ["controller.variant=td-magic"]),
        ("unknown joint", scene_with(tmp_path, "[reference.y]", "[reference.z]"), []),
        ("syntax error", scene_with(tmp_path, "duration = 10.0", "duration = = 10.0"), []),
        ("bad override syntax", PAPER, ["controller"]),
        ("missing file", ROOT / "scenes" / "no-such-scene.toml", []),
        ("missing URDF", ROOT / "scenes" / "arms" / "panda-payload.toml", ["plant.urdf=nowhere.urdf"]),
    ]


@pytest.mark.parametrize("index", range(10))
def test_every_input_error_is_a_scene_error_with_the_clis_message(index, cli, tmp_path):
    label, scene, overrides = cases(tmp_path)[index]
    args = ["run", scene, "--out", tmp_path / "out", "--no-recording"]
    for o in overrides:
        args += ["--set", o]
    p = cli(*args, check=False)
    assert p.returncode == 2, (label, p.stderr)
    message = cli_error(p)
    for call in (
        lambda: tddob.run(scene, set=overrides),
        lambda: tddob.Experiment(scene, set=overrides),
        lambda: tddob.Controller.from_scene(scene, set=overrides),
        lambda: tddob.analyze(scene, set=overrides),
    ):
        with pytest.raises(tddob.SceneError) as info:
            call()
        assert str(info.value) == message, label
        assert isinstance(info.value, ValueError)


DIVERGING = ["controller.nominal_scale=3", "controller.switch_on_time=0"]


def test_divergence_raises_diverged_error_with_the_partial_trajectory(cli, tmp_path):
    args = ["run", PAPER, "--out", tmp_path / "cli", "--no-recording"]
    for o in DIVERGING:
        args += ["--set", o]
    p = cli(*args, check=False)
    assert p.returncode == 3
    header, columns = read_csv(tmp_path / "cli" / "trajectory.csv")
    with pytest.raises(tddob.DivergedError) as info:
        tddob.run(PAPER, set=DIVERGING)
    e = info.value
    assert str(e) == cli_error(p)
    assert isinstance(e, RuntimeError)
    assert 0 < len(e.trajectory["t"]) < 1000
    assert_same_trajectory(e.trajectory, header, columns)
    assert e.metrics["diverged"] is True
    assert e.time == pytest.approx(0.08)
    # With out, the folder is written as by the CLI.
    with pytest.raises(tddob.DivergedError) as info:
        tddob.run(PAPER, set=DIVERGING, out=tmp_path / "py")
    assert (tmp_path / "py" / "trajectory.csv").read_bytes() == (tmp_path / "cli" / "trajectory.csv").read_bytes()


def test_experiment_run_raises_diverged_error_once(tmp_path):
    e = tddob.Experiment(PAPER, set=DIVERGING)
    first = e.run(3)
    assert len(first["t"]) == 3
    with pytest.raises(tddob.DivergedError) as info:
        e.run()
    assert len(info.value.trajectory["t"]) == e.k - 3
    assert e.finished and e.state["divergence"].startswith("joint `y`")
    assert e.run()["t"].size == 0
    with pytest.raises(RuntimeError, match="diverged"):
        e.step()


def test_parameter_errors_are_value_errors():
    with pytest.raises(ValueError, match="nominal_inertia"):
        tddob.Controller("td-delayed", kp=1.0, kd=1.0, nominal_inertia=-1.0)
    with pytest.raises(ValueError, match="unknown `magic`"):
        tddob.Controller("magic", kp=1.0, kd=1.0, nominal_inertia=1.0)
    with pytest.raises(ValueError, match="q_filter"):
        tddob.Controller("td-delayed", kp=1.0, kd=1.0, nominal_inertia=1.0, q_filter={"type": "band-pass"})
    c = tddob.Controller("td-delayed", kp=[1.0, 2.0], kd=1.0, nominal_inertia=1.0)
    with pytest.raises(ValueError, match="expected 2 values"):
        c.step(np.zeros(3), np.zeros(2), q_ref=np.zeros(2))
    with pytest.raises(ValueError, match="q_ref"):
        c.step(np.zeros(2), np.zeros(2))
    with pytest.raises(tddob.SceneError, match="at most 1000"):
        tddob.analyze(PAPER, samples=5000)
