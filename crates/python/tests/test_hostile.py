"""Hostile arguments from Python: clear exceptions, never a crash, a NaN or a silent zero."""

from __future__ import annotations

import numpy as np
import pytest

import tddob
from conftest import PAPER, ROOT

PANDA = ROOT / "scenes" / "arms" / "panda-payload.toml"


def law(**kw):
    args = dict(variant="td-delayed", kp=100.0, kd=20.0, nominal_inertia=1.0, period=0.01)
    args.update(kw)
    return tddob.Controller(**args)


def test_a_huge_joint_count_is_refused_before_any_allocation():
    with pytest.raises(ValueError, match="joints"):
        law(joints=10**9)
    with pytest.raises(ValueError, match="share a name"):
        law(joints=["a", "a"])


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_a_non_finite_measurement_is_an_error_and_the_law_is_left_as_it_was(bad):
    c = law()
    with pytest.raises(ValueError, match=r"q\[0\]: must be finite"):
        c.step(bad, 0.0, q_ref=1.0)
    with pytest.raises(ValueError, match=r"qd\[0\]"):
        c.step(0.0, bad, q_ref=1.0)
    tau = c.step(0.0, 0.0, q_ref=1.0)
    assert np.isfinite(tau).all() and tau[0] == pytest.approx(100.0)


def test_an_estimator_refuses_a_non_finite_sample():
    e = tddob.Estimator.from_scene(str(PANDA))
    with pytest.raises(ValueError, match="must be finite"):
        e.update(np.full(7, np.nan), np.zeros(7), np.zeros(7))
    assert np.isfinite(e.update(np.zeros(7), np.zeros(7), np.zeros(7))).all()


def test_a_variant_that_reads_a_sensor_needs_that_reading():
    with pytest.raises(ValueError, match="qdd"):
        law(variant="td-direct").step(0.0, 0.0, q_ref=1.0)
    with pytest.raises(ValueError, match="tau_ext"):
        law(variant="td-ideal").step(0.0, 0.0, q_ref=1.0)
    for model_based in ["pd-gravity", "computed-torque"]:
        with pytest.raises(ValueError, match="from_scene"):
            law(variant=model_based)


def test_numpy_values_are_scene_values():
    a = tddob.run(str(PAPER), set={"duration": np.float64(0.5), "controller.kp": np.int64(80)})
    b = tddob.run(str(PAPER), set={"duration": 0.5, "controller.kp": 80})
    assert np.array_equal(a.trajectory["q.y"], b.trajectory["q.y"])
    rows = tddob.sweep(
        str(PAPER),
        grid={"controller.nominal_scale": np.linspace(0.5, 1.5, 3)},
        set={"duration": 0.5},
    )
    assert len(rows) == 3


def experiment_run(n):
    return tddob.Experiment(PAPER, set={"duration": 0.1}).run(n)


def sweep_with(**kw):
    return tddob.sweep(PAPER, grid={"controller.kp": [50]}, set={"duration": 0.1}, **kw)


# Every int argument of the module: (its name, a call with it, its least value).
INT_ARGUMENTS = [
    ("samples", lambda v: tddob.analyze(PAPER, samples=v), 0),
    ("jobs", lambda v: sweep_with(jobs=v), 1),
    ("n", experiment_run, 0),
    ("joints", lambda v: law(joints=v), 1),
]


@pytest.mark.parametrize("name,call,least", INT_ARGUMENTS, ids=[a[0] for a in INT_ARGUMENTS])
@pytest.mark.parametrize("bad", [-1, np.int64(-1), -(2**70)], ids=["int", "numpy", "huge"])
def test_a_negative_count_is_a_value_error_naming_its_argument(name, call, least, bad):
    with pytest.raises(ValueError) as info:
        call(bad)
    assert not isinstance(info.value, OverflowError)
    assert str(info.value) == f"{name}: must be >= {least}, got {int(bad)}"
    if least > 0:
        with pytest.raises(ValueError, match=rf"^{name}: must be >= {least}, got 0$"):
            call(0)


@pytest.mark.parametrize("name,call,least", INT_ARGUMENTS, ids=[a[0] for a in INT_ARGUMENTS])
def test_a_huge_or_non_int_count_names_its_argument(name, call, least):
    if name in ("samples", "joints"):
        with pytest.raises(ValueError, match=rf"^{name}: must be <= \d+, got {2**70}$"):
            call(2**70)
    for bad in [2.0, "3", True]:
        with pytest.raises(TypeError, match=rf"^{name}: expected (an int|a count or a list of names), got "):
            call(bad)


def test_numpy_ints_are_counts():
    assert len(experiment_run(np.int32(4))["t"]) == 4
    assert law(joints=np.int64(3)).joints == ["j0", "j1", "j2"]
    assert len(sweep_with(jobs=np.int64(1))) == 1
    assert tddob.analyze(PAPER, samples=np.int16(2)).json == tddob.analyze(PAPER, samples=2).json


@pytest.mark.parametrize("shard", [(-1, 2), (0, -2), (2, 2), (0, 0), (0, 10**6), (0, 2**70), "0/2", (0,)])
def test_a_bad_shard_is_a_value_error_naming_it(shard):
    with pytest.raises(ValueError) as info:
        sweep_with(shard=shard)
    assert isinstance(info.value, tddob.SceneError)
    assert str(info.value) == f"shard={shard!r}: expected (i, n) with 0 <= i < n <= 100000, e.g. (0, 4)"
    assert len(sweep_with(shard=(0, 1))) == 1


def _nested(depth):
    x = []
    for _ in range(depth):
        x = [x]
    return x


@pytest.mark.parametrize("depth", [65, 20000])
def test_a_deeply_nested_value_is_an_error_not_a_crash(depth):
    # 20000 nested lists once overflowed the stack converting them (the interpreter died).
    deep = _nested(depth)
    calls = [
        lambda: tddob.run(PAPER, set={"description": deep}),
        lambda: tddob.analyze(PAPER, set={"description": deep}),
        lambda: tddob.Experiment(PAPER, set={"description": deep}),
        lambda: tddob.sweep(PAPER, grid={"controller.kp": [deep]}),
        lambda: tddob.Controller("td-delayed", kp=1.0, kd=1.0, nominal_inertia=1.0,
                                 period=0.001, q_filter={"type": deep}),
    ]
    for call, name in zip(calls, ['set "description"'] * 3 + [r'grid "controller\.kp"\[0\]', "q_filter"]):
        with pytest.raises(ValueError, match=f"^{name}: a value nested deeper than 64"):
            call()
    # 64 deep is a value (here a wrong one for `description`, refused as such).
    with pytest.raises(tddob.SceneError, match="description"):
        tddob.run(PAPER, set={"description": _nested(60)})


def test_an_array_of_complex_or_objects_is_refused_by_name():
    c = tddob.Controller("td-delayed", kp=100.0, kd=20.0, nominal_inertia=1.0, period=0.001)
    for bad, dtype in [(np.array([0.1 + 1j]), "complex"), (np.array([None], dtype=object), "object")]:
        with pytest.raises(TypeError, match=f"^q: expected an array of real numbers, got dtype {dtype}"):
            c.step(q=bad, qd=[0.0], qdd=[0.0], q_ref=[0.0])
