"""Errors: the CLI's one-line messages, as SceneError / DivergedError."""

from __future__ import annotations

import json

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


def as_keywords(message):
    """The CLI's message as Python words it: its `--set K=V` field is `set "K=V"`."""
    file, sep, rest = message.partition(": --set ")
    if not sep:
        return message
    assignment, _, why = rest.partition(": ")
    return f"{file}: set {json.dumps(assignment)}: {why}"


@pytest.mark.parametrize("index", range(10))
def test_every_input_error_is_a_scene_error_with_the_clis_message(index, cli, tmp_path):
    label, scene, overrides = cases(tmp_path)[index]
    args = ["run", scene, "--out", tmp_path / "out", "--no-recording"]
    for o in overrides:
        args += ["--set", o]
    p = cli(*args, check=False)
    assert p.returncode == 2, (label, p.stderr)
    message = as_keywords(cli_error(p))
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
        assert "--" not in str(info.value), label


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
    with pytest.raises(tddob.SceneError, match=r"^samples: must be <= 1000, got 5000$"):
        tddob.analyze(PAPER, samples=5000)


TUSTIN = {"type": "low-pass", "order": 1, "discretisation": "tustin"}


def test_a_tustin_q_past_nyquist_is_refused_as_the_scene_refuses_it():
    # T = 0.001 s: π/T = 3141.6 rad/s.
    law = dict(variant="td-delayed", kp=100.0, kd=20.0, nominal_inertia=1.0, period=0.001)
    with pytest.raises(ValueError) as info:
        tddob.Controller(**law, q_filter={**TUSTIN, "bandwidth": 4000.0})
    python = str(info.value)
    assert python.startswith("q_filter: bandwidth 4e3 rad/s is past the Nyquist frequency")
    assert "control period (0.001 s)" in python and "--" not in python
    with pytest.raises(tddob.SceneError) as info:
        tddob.Controller.from_scene(
            PAPER, set={"controller.q_filter": {**TUSTIN, "bandwidth": 4000.0}, "control_period": 0.001}
        )
    scene = str(info.value)
    assert scene.endswith("controller.q_filter.bandwidth: 4e3 rad/s is past the Nyquist frequency "
                          "π/T = 3.1416e3 rad/s of the control period (0.001 s): a Tustin low-pass there "
                          "is no low-pass (its estimate vanishes); lower it, or use discretisation = \"exact\"")
    # The same bound, in the same words.
    assert "past the Nyquist frequency π/T = 3.1416e3 rad/s of the control period" in python
    assert python.split("): ")[-1] == scene.split("): ")[-1].replace("discretisation = \"exact\"", '"discretisation": "exact"')
    # At the bound, an exact Q, or the same Q at a shorter period: accepted, as in a scene.
    for q_filter, period in [
        ({**TUSTIN, "bandwidth": np.pi / 0.001}, 0.001),
        ({**TUSTIN, "bandwidth": 4000.0, "discretisation": "exact"}, 0.001),
        ({**TUSTIN, "bandwidth": 4000.0}, 0.0005),
    ]:
        tddob.Controller(**{**law, "period": period}, q_filter=q_filter)
        tddob.Controller.from_scene(PAPER, set={"controller.q_filter": q_filter, "control_period": period})
    # ... whatever the variant, as in a scene.
    for variant in ["td-direct", "pd"]:
        with pytest.raises(ValueError, match="^q_filter: bandwidth 4e3 rad/s is past the Nyquist"):
            tddob.Controller(**{**law, "variant": variant}, q_filter={**TUSTIN, "bandwidth": 4000.0})
        with pytest.raises(tddob.SceneError, match="past the Nyquist"):
            tddob.Controller.from_scene(PAPER, set={
                "controller.variant": variant,
                "controller.q_filter": {**TUSTIN, "bandwidth": 4000.0},
                "control_period": 0.001,
            })


def test_a_law_parameter_is_named_by_its_keyword():
    with pytest.raises(ValueError, match=r"^period \(joint `j0`\): must be"):
        tddob.Controller("td-delayed", kp=1.0, kd=1.0, nominal_inertia=1.0, period=-0.001)


def test_messages_name_keyword_arguments_not_cli_flags(cli, tmp_path):
    """What the lab and the runner word for the CLI (`--set`, `--grid`, ...) names the keyword."""
    urdf = ROOT / "robots" / "planar_2link" / "planar_2link.urdf"
    grid = {"controller.kp": [50]}
    cases = [
        (lambda: tddob.run(PAPER, set=["controller"]), f'{PAPER}: set "controller": expected key=value'),
        (lambda: tddob.run(PAPER, set={"controller.kp.x": 1}),
         f'{PAPER}: set "controller.kp.x=1": `controller.kp.x` does not name a table entry'),
        (lambda: tddob.sweep(PAPER, grid={"controller.kp.x": [1]}),
         f'{PAPER}: grid "controller.kp.x=1": `controller.kp.x` does not name a table entry '
         "(in the grid point controller.kp.x=1)"),
        (lambda: tddob.sweep(PAPER, grid={}), 'grid: give at least one axis {key: [values]}, e.g. {"controller.kp": [50, 100]}'),
        (lambda: tddob.sweep(PAPER, grid={"controller.kp": []}), 'grid "controller.kp": needs a key and at least one value'),
        (lambda: tddob.sweep(PAPER, grid={"controller.kp": list(range(100001))}),
         "grid: the grid has 100001 runs, more than the limit of 100000"),
        (lambda: tddob.sweep(PAPER, grid=grid, jobs=0), "jobs: must be >= 1, got 0"),
        (lambda: tddob.sweep(PAPER, grid=grid, shard=(2, 2)), "shard=(2, 2): expected (i, n) with 0 <= i < n <= 100000, e.g. (0, 4)"),
        (lambda: tddob.compare(PAPER, controllers=[]), "controllers: name at least one variant"),
        (lambda: tddob.compare(PAPER, controllers=["pd", "pd"]), "controllers: `pd` is given twice; each controller runs once"),
        (lambda: tddob.analyze(PAPER, samples=-1), "samples: must be >= 0, got -1"),
        (lambda: tddob.inspect(urdf, lock=["shoulder"]), "lock shoulder: expected JOINT=VALUE"),
        (lambda: tddob.inspect(urdf, q=[1.0, 2.0, 3.0]), "q: expected 2 values (shoulder, elbow), got 3"),
        (lambda: tddob.inspect(urdf, qd=[1e300, 0.0]),
         "qd: the value for shoulder is 1e300, beyond the limit of 1e4 (where a run counts as diverged)"),
        (lambda: tddob.inspect(urdf, inertia_floor=2.0), "inertia_floor: must be > 0 and < 1, got 2"),
        (lambda: tddob.inspect(urdf, inertia_repair="some"), "inertia_repair: `some`: expected off, degenerate or all"),
    ]
    for call, message in cases:
        with pytest.raises(tddob.SceneError) as info:
            call()
        assert str(info.value) == message
    # An output folder tddob may not replace: `out=`.
    (tmp_path / "theirs").mkdir()
    (tmp_path / "theirs" / "notes.txt").write_text("mine")
    with pytest.raises(tddob.OutputError, match=r"choose another out=$"):
        tddob.run(PAPER, out=tmp_path / "theirs")
    # The CLI keeps its flags.
    p = cli("run", PAPER, "--out", tmp_path / "cli", "--no-recording", "--set", "controller", check=False)
    assert cli_error(p) == f"{PAPER}: --set controller: expected key=value"
    p = cli("analyze", PAPER, "--samples", "5000", check=False)
    assert cli_error(p) == "--samples: must be <= 1000, got 5000"
