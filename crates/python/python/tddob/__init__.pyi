"""Type stubs of ``tddob`` (the Python package) and its native module ``tddob._tddob``."""

import os
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

__version__: str

PathLike = Union[str, os.PathLike[str]]
#: ``--set`` overrides: ``{"controller.kp": 50}`` or ``["controller.kp=50"]``.
Overrides = Optional[Union[Mapping[str, Any], Sequence[str], str]]
#: One value per joint: an array, a sequence, or one number for every joint.
Vector = Union[npt.ArrayLike, float]
FloatArray = npt.NDArray[np.float64]
Trajectory = Dict[str, FloatArray]

class SceneError(ValueError):
    """A scene, an override or a file it names is wrong, or an argument of ``run``,
    ``compare``, ``sweep``, ``analyze`` or ``inspect`` (``samples=-1``); the CLI's one-line
    message, its flags named as the keyword arguments (``set "K=V"``, not ``--set K=V``)."""

class DivergedError(RuntimeError):
    """The simulation left its bounds."""

    #: The rows up to the divergence, as ``Run.trajectory``.
    trajectory: Trajectory
    #: The metrics of those rows (``tddob.run``), or None (``Experiment.run``).
    metrics: Optional[Dict[str, Any]]
    #: When, s.
    time: float
    warnings: List[str]

class OutputError(OSError):
    """An output folder or file could not be written."""

class InternalError(RuntimeError):
    """A caught Rust panic: a bug, please report it with the scene."""

class Run:
    """One finished run: the CLI's ``trajectory.csv`` and ``metrics.json``, in memory."""

    #: ``t``, ``q.<joint>``, ``qd.<joint>``, ... in the CSV's column order, float64.
    trajectory: Trajectory
    #: The content of ``metrics.json``: ``metrics["joints"][joint]["windows"][window]`` holds
    #: ``start``, ``end``, ``samples``, ``rms_error``, ``max_abs_error`` and, when the scene
    #: sets ``[metrics] sensor_noise = true`` (a noise-free twin stepped beside the run),
    #: ``sensor_noise``: ``{"torque_rms", "error_rms"}`` (None where the twin does not cover
    #: the window); ``metrics["prediction"]["noise"][joint]`` the same two as the analysis
    #: predicts them (noisy sensors only).
    metrics: Dict[str, Any]
    warnings: List[str]
    #: The output folder written, or None.
    out: Optional[os.PathLike[str]]
    def __init__(
        self,
        trajectory: Trajectory,
        metrics: Dict[str, Any],
        warnings: List[str],
        out: Optional[os.PathLike[str]] = ...,
    ) -> None: ...
    @property
    def joints(self) -> List[str]: ...
    def to_pandas(self) -> Any:
        """A ``pandas.DataFrame`` of the trajectory indexed by ``t`` (needs pandas)."""
    def __len__(self) -> int: ...

def run(
    scene: PathLike,
    set: Overrides = None,
    out: Optional[PathLike] = None,
    recording: bool = False,
) -> Run:
    """Runs a scene as ``tddob run``; with ``out`` writes the CLI's folder too.

    Raises ``SceneError``, ``DivergedError`` (partial trajectory attached) or
    ``KeyboardInterrupt`` (Ctrl-C, at the next sample). Releases the GIL.
    """

def compare(
    scene: PathLike,
    controllers: Union[Sequence[str], str],
    set: Overrides = None,
    out: Optional[PathLike] = None,
    recording: bool = False,
) -> Dict[str, Optional[Dict[str, Any]]]:
    """The scene under each controller variant: ``{variant: metrics, or None if diverged}``."""

def sweep(
    scene: PathLike,
    grid: Mapping[str, Union[Sequence[Any], str]],
    set: Overrides = None,
    jobs: Optional[int] = None,
    out: Optional[PathLike] = None,
    shard: Optional[Tuple[int, int]] = None,
) -> List[Dict[str, Any]]:
    """The scene over a grid of overrides on ``jobs`` (>= 1, default: the cores) threads;
    ``summary.json``'s runs, their ``metrics`` flattened (with the twin, e.g.
    ``joints.y.windows.settled.sensor_noise.torque_rms`` and ``prediction.noise.y.torque_rms``).
    ``shard=(i, n)``, ``0 <= i < n``: only the runs ``i, i + n, ...``. A bad ``jobs`` or
    ``shard`` is ``SceneError`` naming it."""

def analyze(scene: PathLike, set: Overrides = None, samples: int = 20) -> Dict[str, Any]:
    """The analysis of a scene as ``tddob analyze --json`` prints it; ``samples``: 0 to 1000
    configurations (``SceneError`` naming it otherwise)."""

def inspect(
    urdf: PathLike,
    q: Optional[Vector] = None,
    qd: Optional[Vector] = None,
    package_paths: Sequence[PathLike] = ...,
    lock: Optional[Union[Mapping[str, float], Sequence[str]]] = None,
    inertia_repair: str = "degenerate",
    inertia_floor: float = 1e-6,
) -> Dict[str, Any]:
    """``tddob inspect --json``, with ``M`` (n×n), ``g``, ``c`` = C(q,q̇)q̇ as numpy arrays."""

def csv_header(joints: Sequence[str]) -> List[str]:
    """The column names of ``trajectory.csv`` for these joints."""

def signals() -> Dict[str, Dict[str, Any]]:
    """Every per-joint signal: ``{name: {"unit", "meaning", "csv"}}`` in column order."""

class Experiment:
    """A scene stepped by hand, one control period per ``step()`` (``mj_step(m, d)``)."""

    def __init__(self, scene: PathLike, set: Overrides = None) -> None: ...
    def step(self) -> Dict[str, Any]:
        """One period; the row: ``t``, per-signal arrays over the joints (``q``, ``qd``,
        ``qdd``, ``q_ref``, ``e``, ``tau``, ``d_hat``, ``d_lumped``, ``tau_ext``,
        ``tau_ext_hat``, ``tau_commanded``, ``saturated``), ``events``, ``divergence``.
        Holds the GIL for that one period (use ``run(n)`` to step long with it released)."""
    def run(self, n: Optional[int] = None) -> Trajectory:
        """``n`` (>= 0) periods, or all that are left, with the GIL released; their rows."""
    def metrics(self) -> Dict[str, Any]:
        """The metrics of the rows stepped so far (as ``Run.metrics``; stepped to the end,
        ``tddob.run``'s, bit for bit, ``sensor_noise`` included)."""
    @property
    def trajectory(self) -> Trajectory: ...
    @property
    def state(self) -> Dict[str, Any]:
        """``k``, ``time``, measured ``q``/``qd``/``qdd``/``tau_ext``, ``truth``, ``torque``
        (last commanded), ``tau_ext_hat``, ``divergence``."""
    @property
    def time(self) -> float: ...
    @property
    def k(self) -> int: ...
    @property
    def finished(self) -> bool: ...
    @property
    def joints(self) -> List[str]: ...
    @property
    def name(self) -> str: ...
    @property
    def period(self) -> float: ...
    @property
    def steps(self) -> int: ...
    @property
    def variant(self) -> str: ...
    @property
    def warnings(self) -> List[str]: ...
    @property
    def nominal_inertia(self) -> FloatArray: ...
    def __len__(self) -> int: ...

class Controller:
    """The Rust control law (``tddob_control::Controller::step``), one sample per call."""

    def __init__(
        self,
        variant: str,
        kp: Vector,
        kd: Vector,
        nominal_inertia: Vector,
        q_filter: Optional[Union[str, Mapping[str, Any]]] = None,
        period: float = 0.001,
        torque_limit: Optional[Vector] = None,
        switch_on_time: float = 0.0,
        switch_on_ramp: float = 0.0,
        joints: Optional[Union[int, Sequence[str]]] = None,
        wraps_position: Optional[Union[bool, Sequence[bool]]] = None,
    ) -> None:
        """``joints``: 1 to 256, or their names. A Tustin ``q_filter`` must keep its
        ``bandwidth`` within the Nyquist rate π/``period``, as a scene's must. Bad values are
        ``ValueError`` naming the keyword."""
    @staticmethod
    def from_scene(scene: PathLike, set: Overrides = None) -> "Controller":
        """The scene's controller, its model torque (pd-gravity, computed-torque), estimator
        compensation and reference."""
    def step(
        self,
        q: Vector,
        qd: Vector,
        qdd: Optional[Vector] = None,
        q_ref: Optional[Vector] = None,
        qd_ref: Optional[Vector] = None,
        qdd_ref: Optional[Vector] = None,
        *,
        t: Optional[float] = None,
        feedforward: Optional[Vector] = None,
        tau_ext: Optional[Vector] = None,
    ) -> FloatArray:
        """The torque to hold until the next sample, one per joint (``qdd``: td-direct only;
        ``tau_ext``: td-ideal only; no ``q_ref``: the scene's reference)."""
    def reference(self, t: Optional[float] = None) -> Tuple[FloatArray, FloatArray, FloatArray]:
        """The scene's ``(q_ref, qd_ref, qdd_ref)`` at t (default: the next sample's)."""
    def reset(self) -> None: ...
    @property
    def last(self) -> Dict[str, npt.NDArray[Any]]: ...
    @property
    def d_hat(self) -> FloatArray: ...
    @property
    def joints(self) -> List[str]: ...
    @property
    def period(self) -> float: ...
    @property
    def variant(self) -> str: ...
    @property
    def nominal_inertia(self) -> FloatArray: ...
    @property
    def k(self) -> int: ...
    @property
    def time(self) -> float: ...
    @property
    def initial_position(self) -> Optional[FloatArray]: ...

class Estimator:
    """A scene's ``[estimator]`` (momentum observer or TD-DOB measurement), one sample per call."""

    @staticmethod
    def from_scene(scene: PathLike, set: Overrides = None) -> "Estimator": ...
    def update(self, q: Vector, qd: Vector, tau: Vector) -> FloatArray:
        """τ̂_ext at t from the measurement at t and the torque held over the last period."""
    def reset(self) -> None: ...
    @property
    def detected(self) -> bool: ...
    @property
    def estimate(self) -> FloatArray: ...
    @property
    def kind(self) -> str: ...
    @property
    def joints(self) -> List[str]: ...
