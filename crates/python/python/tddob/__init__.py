"""Robot-arm disturbance experiments (time-delayed disturbance observers), from Python.

The Rust lab and runner of the ``tddob`` CLI, with numpy in and out:

- ``run(scene)`` runs a scene as ``tddob run`` does: ``Run.trajectory`` holds the columns of
  ``trajectory.csv`` (bit for bit), ``Run.metrics`` the content of ``metrics.json``.
- ``compare``, ``sweep``, ``analyze`` and ``inspect``: the CLI's studies and reports.
- ``Experiment(scene)``: one control period per ``step()``, the state readable in between.
- ``Controller`` and ``Estimator``: the Rust control law and external-torque estimator, one
  sample per call, for a plant simulated elsewhere (MuJoCo, hardware, ...).
- ``Model(urdf)``: a URDF loaded once, its M(q), g(q), C(q, q̇) and RNEA.
- ``scene(name)``: a scene of the repository, by a path that works from any working folder.

``Controller``, ``Estimator`` and ``Experiment`` copy (``copy.deepcopy``), pickle and
snapshot (``get_state()``/``set_state()``); a copied Experiment steps on bit for bit (it is the
scene built again and stepped as many samples: Rapier's world is not copied).

What a call warns about (an unstable predicted loop, a torque limit that will saturate, a
repaired URDF inertia) is issued as a ``TddobWarning`` (a ``UserWarning``) through Python's
``warnings`` module, and kept in the result's ``.warnings``.

Long calls release the GIL and stop at the next sample on Ctrl-C (``KeyboardInterrupt``).
The interrupt is process-wide: Ctrl-C during a call on the main thread also stops the
``run``, ``compare`` and ``sweep`` calls other threads have in progress then (each raises
``KeyboardInterrupt``). ``Experiment.step()`` holds the GIL for its one period (``run(n)`` too for n <= 16).
Errors carry the CLI's one-line messages, its flags named as the keyword arguments:
``SceneError`` (a ``ValueError``) for bad input, ``DivergedError`` (with the partial
trajectory attached) when the simulation leaves its bounds. A bad argument (``samples=-1``,
``joints=0``) is a ``ValueError`` naming it (``samples: must be >= 0, got -1``).
"""

from __future__ import annotations

import contextlib
import copyreg
import hashlib
import os
import pathlib
import signal as _signal
import threading
import warnings as _warnings
from typing import Any, Dict, Iterator, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from . import _tddob
from ._tddob import (
    Controller,
    DivergedError,
    Estimator,
    Experiment,
    InternalError,
    Model,
    OutputError,
    SceneError,
    TddobWarning,
    csv_header,
    signals,
)

__version__ = _tddob.__version__

__all__ = [
    "Analysis",
    "Comparison",
    "Controller",
    "DivergedError",
    "Estimator",
    "Experiment",
    "InternalError",
    "Model",
    "OutputError",
    "Run",
    "SceneError",
    "Signal",
    "Sweep",
    "TddobWarning",
    "analyze",
    "compare",
    "csv_header",
    "inspect",
    "run",
    "scene",
    "signals",
    "sweep",
]

PathLike = Union[str, "os.PathLike[str]"]
Overrides = Optional[Union[Mapping[str, Any], Sequence[str], str]]


@contextlib.contextmanager
def _terminable() -> Iterator[None]:
    """SIGTERM (what Slurm and Kubernetes send) ends a long call as Ctrl-C does: at the next
    sample, with its outputs written, then ``SystemExit(143)``. Only where Python would have
    died of it: the main thread, and no SIGTERM handler of the caller's own."""
    if (
        threading.current_thread() is not threading.main_thread()
        or _signal.getsignal(_signal.SIGTERM) is not _signal.SIG_DFL
    ):
        yield
        return

    def terminate(signum: int, frame: Any) -> None:
        raise SystemExit(128 + signum)

    _signal.signal(_signal.SIGTERM, terminate)
    try:
        yield
    finally:
        _signal.signal(_signal.SIGTERM, _signal.SIG_DFL)


#: The repository this module was built from (``pip install ./crates/python`` in a checkout).
REPOSITORY = pathlib.Path(_tddob._built_from).parents[1]


def scene(name: PathLike) -> pathlib.Path:
    """The absolute path of the repository's scene ``name``, relative to its ``scenes/``
    folder (``scene("arms/panda-payload.toml")``), so a call works from any working folder (a
    notebook's). Every other relative path (a scene given to :func:`run`, ``out=``) is
    relative to the working folder, as ``open()``'s; a scene's own paths (``plant.urdf``)
    are relative to the scene file. The repository is the checkout the module was built
    from (``REPOSITORY``): a wheel moved to a machine without it has no scenes to find.

    Raises:
        TypeError: ``name`` is no str (or os.PathLike of one).
        ValueError: no such scene there (the message names the folder searched), or ``name``
            leaves it (an absolute path, a ``..`` past the folder).
    """
    folder = REPOSITORY / "scenes"
    text = os.fspath(name) if isinstance(name, (str, os.PathLike)) else None
    if not isinstance(text, str):
        raise TypeError(
            f"scene: expected a str (a path in {folder}), got {type(name).__name__}"
        )
    relative = os.path.normpath(text)
    if os.path.isabs(text) or relative == ".." or relative.startswith(".." + os.sep):
        raise ValueError(
            f"scene: {name!r}: names a file outside {folder}; give a scene's path relative "
            "to it (or pass the file's own path to run() and the others)"
        )
    path = folder / relative
    if not path.is_file():
        if not folder.is_dir():
            raise ValueError(
                f"scene: {name!r}: the repository this module was built from ({REPOSITORY}) has no "
                "scenes/ folder any more; give the scene file's path instead"
            )
        raise ValueError(f"scene: {name!r}: no such scene in {folder}")
    return path.resolve()


def _rebuild(state: Dict[str, Any]) -> Any:
    """What ``pickle`` loads a Controller, an Estimator or an Experiment with: built again
    from ``state["recipe"]``, then ``set_state(state)`` (an Experiment steps again to its
    sample ``k``, bit for bit)."""
    kind, recipe = state["kind"], state["recipe"]
    if "scene" in recipe and recipe.get("hash") is not None:
        # Built again from an edited file, the object would not step on like the original.
        try:
            now: Optional[str] = hashlib.sha256(pathlib.Path(recipe["scene"]).read_bytes()).hexdigest()
        except OSError:
            now = None
        if now != recipe["hash"]:
            raise ValueError(
                f"{recipe['scene']}: changed since the object was made; a copy would not step "
                "on like the original"
            )
    obj: Any
    if kind == "Experiment":
        obj = Experiment(recipe["scene"], set=recipe["set"])
    elif kind == "Estimator":
        obj = Estimator.from_scene(recipe["scene"], set=recipe["set"])
    elif "parameters" in recipe:
        obj = Controller(**recipe["parameters"])
    else:
        obj = Controller.from_scene(recipe["scene"], set=recipe["set"])
    obj.set_state(state)
    return obj


def _reduce(obj: Any) -> Any:
    return (_rebuild, (obj.get_state(),))


for _kind in (Controller, Estimator, Experiment):
    copyreg.pickle(_kind, _reduce)


def _warn(warnings: Sequence[str]) -> None:
    """Each warning as a ``TddobWarning``, attributed to the caller of the public call."""
    for w in warnings:
        # 1: here, 2: the public function, 3: its caller.
        _warnings.warn(w, TddobWarning, stacklevel=3)


def _pandas() -> Any:
    try:
        import pandas as pd
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ImportError("to_pandas() needs pandas: pip install pandas") from e
    return pd


def _flat(value: Mapping[str, Any], prefix: str = "") -> Dict[str, Any]:
    """A nested dict as one level, its keys joined by dots (lists kept as values)."""
    out: Dict[str, Any] = {}
    for k, v in value.items():
        name = f"{prefix}{k}"
        if isinstance(v, Mapping):
            out.update(_flat(v, name + "."))
        else:
            out[name] = v
    return out


def _number(text: str) -> Any:
    """A grid value's text as the number it is, else the text."""
    try:
        return int(text)
    except ValueError:
        pass
    try:
        return float(text)
    except ValueError:
        return text


def _joint_index(key: Any) -> Any:
    """``key`` (one index of an axis) if it picks joints as a list would: an int, a slice, or a
    1-D sequence of ints or bools; else None (a new axis, an ellipsis, a 2-D index)."""
    if isinstance(key, (int, np.integer, slice)) and not isinstance(key, bool):
        return key
    if isinstance(key, (list, np.ndarray)):
        picks = np.asarray(key)
        if picks.ndim == 1 and (picks.dtype == bool or np.issubdtype(picks.dtype, np.integer)):
            return picks
    return None


class Signal(np.ndarray):  # type: ignore[type-arg]
    """One per-joint signal of a run as an (N, n) float64 array, a column per joint.

    ``joints`` names the columns (and ``name`` the signal). An index follows the columns:
    ``s[:, 1:3]``, ``s[:, [3, 1]]``, ``s[:, ::-1]`` keep the names of the columns picked,
    ``s[:, 2]`` (one joint's series) the one name, ``s[10:20]`` and ``s[5]`` (a sample, an
    entry per joint) all of them; ``joints`` is None where the names no longer correspond to
    the columns (``s.T``, ``s.mean(axis=1)``, a reshape, any other shape)."""

    joints: Optional[List[str]]
    name: str

    def __new__(cls, values: Any, joints: Optional[Sequence[str]], name: str) -> "Signal":
        array = np.asarray(values, dtype=np.float64).view(cls)
        array.joints = None if joints is None else list(joints)
        array.name = name
        # The axis `joints` names (None: the array is the series of the one joint named).
        array._axis = array.ndim - 1 if array.ndim else None
        return array

    def __array_finalize__(self, obj: Any) -> None:
        # A view or a result of the same shape (s + 1, s.copy()) keeps the names; any other
        # shape (a reduction, a reshape) does not, unless __getitem__ says which columns.
        same = isinstance(obj, Signal) and obj.shape == self.shape
        joints = getattr(obj, "joints", None) if same else None
        self.joints = None if joints is None else list(joints)
        self._axis = getattr(obj, "_axis", None) if same else None
        self.name = getattr(obj, "name", "")

    def __array_wrap__(self, array: Any, context: Any = None, return_scalar: bool = False) -> Any:
        out = super().__array_wrap__(array, context, return_scalar)
        if isinstance(out, Signal) and out.shape != self.shape:
            out.joints, out._axis = None, None
        return out

    def __getitem__(self, key: Any) -> Any:
        out = super().__getitem__(key)
        if not isinstance(out, Signal):
            return out
        out.joints, out._axis = self._picked(key, out)
        return out

    def _picked(self, key: Any, out: "Signal") -> Tuple[Optional[List[str]], Optional[int]]:
        """The names of ``out = self[key]``'s columns and the axis they name, or (None, None)."""
        if self.joints is None:
            return None, None
        keys = key if isinstance(key, tuple) else (key,)
        picks = [_joint_index(k) for k in keys]
        if any(p is None for p in picks) or len(keys) > self.ndim:
            return None, None
        picks += [slice(None)] * (self.ndim - len(picks))
        if sum(isinstance(p, np.ndarray) for p in picks) > 1:
            return None, None  # several index arrays broadcast together
        if self._axis is None:
            # One joint's series: any index of its samples keeps the name.
            return (list(self.joints), None) if out.ndim == 1 else (None, None)
        pick = picks[self._axis]
        names = np.array(self.joints, dtype=object)[pick]
        if isinstance(pick, (int, np.integer)):
            return ([str(names)], None) if out.ndim == 1 else (None, None)
        axis = self._axis - sum(isinstance(p, (int, np.integer)) for p in picks[: self._axis])
        names = [str(n) for n in names]
        if out.ndim <= axis or out.shape[axis] != len(names):
            return None, None
        return names, axis

    def transpose(self, *axes: Any) -> Any:
        out = super().transpose(*axes)
        if isinstance(out, Signal) and out.ndim > 1:
            out.joints, out._axis = None, None
        return out

    @property
    def T(self) -> Any:  # noqa: N802 - numpy's name
        return self.transpose()

    def swapaxes(self, axis1: Any, axis2: Any) -> Any:
        out = super().swapaxes(axis1, axis2)
        if isinstance(out, Signal) and out.ndim > 1:
            out.joints, out._axis = None, None
        return out

    def __reduce__(self) -> Any:
        # A pickled Signal is the plain array with its names.
        return (_unpickled_signal, (np.asarray(self), self.joints, self.name, self._axis))


def _unpickled_signal(values: Any, joints: Optional[List[str]], name: str, axis: Optional[int]) -> Signal:
    """What ``pickle`` loads a :class:`Signal` with."""
    out = Signal(values, joints, name)
    out._axis = axis
    return out


class Run:
    """One finished run of a scene.

    Attributes:
        trajectory: ``{column: numpy float64 array}``, the columns of ``trajectory.csv`` in
            its order (``t``, ``q.<joint>``, ``qd.<joint>``, ...), one value per control sample.
        metrics: the content of ``metrics.json`` as plain Python objects. With
            ``[metrics] sensor_noise = true`` in the scene every window
            (``metrics["joints"][joint]["windows"][window]``) holds ``sensor_noise``:
            ``{"torque_rms", "error_rms"}``, what the sensor noise caused, measured against a
            noise-free twin of the run; ``metrics["prediction"]["noise"][joint]`` is what the
            analysis predicts for them.
        warnings: what the build, the analysis and the outputs warned about (each also
            issued as a ``TddobWarning`` by :func:`run`).
        out: the output folder written, or None.
    """

    __slots__ = ("trajectory", "metrics", "warnings", "out")

    def __init__(
        self,
        trajectory: Dict[str, Any],
        metrics: Dict[str, Any],
        warnings: List[str],
        out: Optional[str] = None,
    ) -> None:
        self.trajectory = trajectory
        self.metrics = metrics
        self.warnings = warnings
        self.out = out

    @property
    def joints(self) -> List[str]:
        """Joint names, in column order."""
        return [c[2:] for c in self.trajectory if c.startswith("q.")]

    def signal(self, name: str) -> Signal:
        """The per-joint signal ``name`` (``q``, ``e``, ``tau``, ... as in :func:`signals`)
        as an (N, n) :class:`Signal`, a column per joint, named by ``.joints``."""
        if not isinstance(name, str):
            raise TypeError(f"signal: expected a str, got {type(name).__name__}")
        joints = self.joints
        first = f".{joints[0]}" if joints else ""
        known = [c[: -len(first)] for c in self.trajectory if first and c.endswith(first)]
        if name not in known:
            raise ValueError(f"signal: unknown {name!r}; expected one of {', '.join(known)}")
        columns = [f"{name}.{j}" for j in joints]
        return Signal(np.column_stack([self.trajectory[c] for c in columns]), joints, name)

    def to_pandas(self) -> Any:
        """The trajectory as a ``pandas.DataFrame`` indexed by ``t`` (needs pandas)."""
        frame = _pandas().DataFrame(self.trajectory)
        return frame.set_index("t", drop=False)

    def __len__(self) -> int:
        t = self.trajectory.get("t")
        return 0 if t is None else len(t)

    def __repr__(self) -> str:
        scene = self.metrics.get("scene") if self.metrics else None
        return f"Run(scene={scene!r}, rows={len(self)}, out={self.out!r})"


class Comparison(Dict[str, Optional[Dict[str, Any]]]):
    """What :func:`compare` returns: ``{variant: metrics, or None if it diverged}`` (a dict),
    with ``warnings`` (each variant's, prefixed by its name) and :meth:`to_pandas`."""

    warnings: List[str]

    def __init__(self, results: Mapping[str, Optional[Dict[str, Any]]]) -> None:
        super().__init__(results)
        self.warnings = [
            f"{variant}: {w}"
            for variant, metrics in results.items()
            if metrics
            for w in metrics.get("warnings", [])
        ]

    def to_pandas(self) -> Any:
        """One row per variant (the index, ``controller``), the metrics as flat columns
        (``joints.<joint>.windows.<window>.rms_error``, ...); a diverged variant's row has
        ``diverged`` True and nothing else (needs pandas)."""
        rows = []
        for variant, metrics in self.items():
            row = {"controller": variant}
            row.update(_flat(metrics) if metrics else {"diverged": True})
            rows.append(row)
        return _pandas().DataFrame(rows).set_index("controller")


class Sweep(List[Dict[str, Any]]):
    """What :func:`sweep` returns: one dict per run (a list, as ``summary.json``'s runs),
    with ``warnings`` (``run 3: ...``, ``runs 0, 1: ...``) and :meth:`to_pandas`."""

    warnings: List[str]

    def __init__(self, rows: Sequence[Dict[str, Any]], warnings: Sequence[str] = ()) -> None:
        super().__init__(rows)
        self.warnings = list(warnings)

    def to_pandas(self) -> Any:
        """One row per run (index ``run``): a column per grid key with its value (a number
        where the text is one), then ``diverged``, ``max_abs_error``, ``rms_error`` and the
        flattened metrics (needs pandas)."""
        rows = []
        for r in self:
            row: Dict[str, Any] = {"run": r["run"]}
            row.update({k: _number(v) for k, v in r["values"].items()})
            row.update({k: v for k, v in r.items() if k not in ("run", "values", "metrics")})
            row.update(r["metrics"])
            rows.append(row)
        return _pandas().DataFrame(rows).set_index("run")


def _arrays(value: Any) -> Any:
    """Every list of numbers (of equal-length lists of numbers) as a float64 array."""
    if isinstance(value, dict):
        return {k: _arrays(v) for k, v in value.items()}
    if isinstance(value, list) and value:
        if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
            return np.array(value, dtype=np.float64)
        if all(
            isinstance(v, list)
            and v
            and len(v) == len(value[0])
            and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v)
            for v in value
        ):
            return np.array(value, dtype=np.float64)
        return [_arrays(v) for v in value]
    return value


class Analysis(Dict[str, Any]):
    """What :func:`analyze` returns: the report of ``tddob analyze --json`` (a dict) with
    numpy values: ``eigenvalues`` a complex128 array, and every other list of numbers a
    float64 array (``frequency_response`` curves, ``nominal_scale_ranges`` (k, 2), ...).
    ``json`` is the report as the CLI prints it; ``warnings`` what a run of the scene
    would warn of."""

    json: Dict[str, Any]
    warnings: List[str]

    def __init__(self, report: Dict[str, Any], warnings: Sequence[str] = ()) -> None:
        converted = _arrays({k: v for k, v in report.items() if k != "eigenvalues"})
        pairs = report.get("eigenvalues", [])
        converted["eigenvalues"] = np.array(
            [complex(re, im) for re, im in pairs], dtype=np.complex128
        )
        super().__init__(converted)
        self.json = report
        self.warnings = list(warnings)


def run(
    scene: PathLike,
    set: Overrides = None,
    out: Optional[PathLike] = None,
    recording: bool = False,
) -> Run:
    """Runs a scene as ``tddob run`` does and returns its :class:`Run`.

    Args:
        scene: the scene file (TOML).
        set: overrides as ``--set``: ``{"controller.kp": 50}``, ``{"controller": {"kp":
            50}}`` (a nested dict merges into the table) or ``["controller.kp=50"]``.
        out: an output folder: the CLI's outputs are written there (``trajectory.csv``,
            ``metrics.json``, and ``recording.rrd`` with ``recording=True``). Without it
            nothing is written.
        recording: also write the Rerun recording (needs ``out``).

    Warns:
        TddobWarning: each of ``Run.warnings``.

    Raises:
        SceneError: the scene, an override or a file it names is wrong (the CLI's message;
            an override is named ``set "K=V"``).
        DivergedError: the simulation left its bounds; ``e.trajectory`` and ``e.metrics`` hold
            the run up to then (and with ``out`` the folder is written as by the CLI).
        KeyboardInterrupt: Ctrl-C, at the next control sample.
        SystemExit: SIGTERM (exit status 143), at the next control sample, the outputs
            written.
    """
    with _terminable():
        try:
            r = _tddob._run(scene, set=set, out=out, recording=recording)
        except DivergedError as e:
            # What the analysis predicted of the loop that diverged: the first thing to read.
            _warn(getattr(e, "warnings", []))
            raise
    _warn(r["warnings"])
    return Run(r["trajectory"], r["metrics"], r["warnings"], r["out"])


def compare(
    scene: PathLike,
    controllers: Union[Sequence[str], str],
    set: Overrides = None,
    out: Optional[PathLike] = None,
    recording: bool = False,
) -> Comparison:
    """The scene under each controller variant, as ``tddob compare``: a :class:`Comparison`,
    ``{variant: metrics, or None if it diverged}``. Without ``out`` the runs go to a
    temporary folder, removed afterwards. Warns each of ``.warnings`` (``TddobWarning``)."""
    with _terminable():
        result = Comparison(
            _tddob.compare(scene, controllers, set=set, out=out, recording=recording)
        )
    _warn(result.warnings)
    return result


def sweep(
    scene: PathLike,
    grid: Mapping[str, Union[Sequence[Any], str]],
    set: Overrides = None,
    jobs: Optional[int] = None,
    out: Optional[PathLike] = None,
    shard: Optional[Tuple[int, int]] = None,
) -> Sweep:
    """The scene over a grid of overrides on ``jobs`` (>= 1, default: the cores) threads, as
    ``tddob sweep``: a :class:`Sweep`, ``summary.json``'s runs, their ``metrics`` flattened
    (with the twin, e.g. ``joints.y.windows.settled.sensor_noise.torque_rms``).
    ``grid={key: [values]}`` (or ``{key: "v1,v2"}``); ``shard=(i, n)``, ``0 <= i < n``: only
    the runs ``i, i + n, ...``. A bad ``jobs`` or ``shard`` is ``SceneError`` naming it.
    Warns each of ``.warnings`` (``TddobWarning``)."""
    with _terminable():
        r = _tddob._sweep(scene, grid, set=set, jobs=jobs, out=out, shard=shard)
    result = Sweep(r["rows"], r["warnings"])
    _warn(result.warnings)
    return result


def analyze(scene: PathLike, set: Overrides = None, samples: int = 20) -> Analysis:
    """The analysis of a scene as ``tddob analyze --json`` prints it, as an :class:`Analysis`
    (numpy arrays, complex eigenvalues; ``.json`` the CLI's report); ``samples``: 0 to 1000
    configurations (``SceneError`` naming it otherwise). Warns what a run would
    (``TddobWarning``, also in ``.warnings``)."""
    with _terminable():
        r = _tddob._analyze(scene, set=set, samples=samples)
    result = Analysis(r["report"], r["warnings"])
    _warn(result.warnings)
    return result


def inspect(
    urdf: PathLike,
    q: Optional[Any] = None,
    qd: Optional[Any] = None,
    package_paths: Optional[Sequence[PathLike]] = None,
    lock: Optional[Union[Mapping[str, float], Sequence[str]]] = None,
    inertia_repair: str = "degenerate",
    inertia_floor: float = 1e-6,
) -> Dict[str, Any]:
    """The URDF model as the simulator sees it, ``tddob inspect --json``, with ``M`` (n×n),
    ``g``, ``c`` = C(q,q̇)q̇ and ``free_acceleration`` as numpy arrays. Warns each of its
    ``warnings`` (``TddobWarning``)."""
    report: Dict[str, Any] = _tddob.inspect(
        urdf,
        q=q,
        qd=qd,
        package_paths=package_paths,
        lock=lock,
        inertia_repair=inertia_repair,
        inertia_floor=inertia_floor,
    )
    _warn(report.get("warnings", []))
    return report
