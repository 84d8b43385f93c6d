"""Type stubs of ``tddob`` (the Python package) and its native module ``tddob._tddob``."""

import os
import pathlib
from typing import Any, Dict, Iterator, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt
from typing_extensions import final

__version__: str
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

PathLike = Union[str, os.PathLike[str]]
#: ``--set`` overrides: ``{"controller.kp": 50}``, ``{"controller": {"kp": 50}}`` (merged into
#: the table) or ``["controller.kp=50"]``.
Overrides = Optional[Union[Mapping[str, Any], Sequence[str], str]]
#: One value per joint: an array, a sequence, or one number for every joint.
_Vector = Union[npt.ArrayLike, float]
_FloatArray = npt.NDArray[np.float64]
_Trajectory = Dict[str, _FloatArray]
_State = Dict[str, Any]

class TddobWarning(UserWarning):
    """What tddob warns about (the CLI's ``warning:`` lines), issued through ``warnings`` by
    every call that returns ``.warnings``."""

class SceneError(ValueError):
    """A scene, an override or a file it names is wrong, or an argument of ``run``,
    ``compare``, ``sweep``, ``analyze`` or ``inspect`` (``samples=-1``); the CLI's one-line
    message, its flags named as the keyword arguments (``set "K=V"``, not ``--set K=V``)."""

class DivergedError(RuntimeError):
    """The simulation left its bounds."""

    #: The rows up to the divergence, as ``Run.trajectory``.
    trajectory: _Trajectory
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
    trajectory: _Trajectory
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
        trajectory: _Trajectory,
        metrics: Dict[str, Any],
        warnings: List[str],
        out: Optional[os.PathLike[str]] = ...,
    ) -> None: ...
    @property
    def joints(self) -> List[str]: ...
    def signal(self, name: str) -> "Signal":
        """The per-joint signal ``name`` as an (N, n) array, a column per joint."""
    def to_pandas(self) -> Any:
        """A ``pandas.DataFrame`` of the trajectory indexed by ``t`` (needs pandas)."""
    def __len__(self) -> int: ...

class Signal(npt.NDArray[np.float64]):
    """An (N, n) float64 array of one signal, ``joints`` naming its columns (following an
    index of them; None where they no longer correspond: ``s.T``, ``s.mean(axis=1)``)."""

    joints: Optional[List[str]]
    name: str
    def __new__(cls, values: Any, joints: Optional[Sequence[str]], name: str) -> "Signal": ...
    def __array_finalize__(self, obj: Any) -> None: ...
    def __array_wrap__(self, array: Any, context: Any = None, return_scalar: bool = False) -> Any: ...
    def __getitem__(self, key: Any) -> Any: ...
    def transpose(self, *axes: Any) -> Any: ...
    @property
    def T(self) -> Any: ...
    def swapaxes(self, axis1: Any, axis2: Any) -> Any: ...

class Comparison(Dict[str, Optional[Dict[str, Any]]]):
    """``{variant: metrics, or None if it diverged}`` with ``warnings`` and ``to_pandas()``."""

    warnings: List[str]
    def __init__(self, results: Mapping[str, Optional[Dict[str, Any]]]) -> None: ...
    def to_pandas(self) -> Any:
        """One row per variant (index ``controller``), flat metric columns (needs pandas)."""

class Sweep(List[Dict[str, Any]]):
    """``summary.json``'s runs with ``warnings`` and ``to_pandas()``."""

    warnings: List[str]
    def __init__(self, rows: Sequence[Dict[str, Any]], warnings: Sequence[str] = ()) -> None: ...
    def to_pandas(self) -> Any:
        """One row per run (index ``run``): the grid values, then the metrics (needs pandas)."""

class Analysis(Dict[str, Any]):
    """The report of ``tddob analyze --json`` with numpy values (complex ``eigenvalues``);
    ``json`` the CLI's report, ``warnings`` what a run would warn of."""

    json: Dict[str, Any]
    warnings: List[str]
    def __init__(self, report: Dict[str, Any], warnings: Sequence[str] = ()) -> None: ...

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
) -> Comparison:
    """The scene under each controller variant: ``{variant: metrics, or None if diverged}``."""

def sweep(
    scene: PathLike,
    grid: Mapping[str, Union[Sequence[Any], str]],
    set: Overrides = None,
    jobs: Optional[int] = None,
    out: Optional[PathLike] = None,
    shard: Optional[Tuple[int, int]] = None,
) -> Sweep:
    """The scene over a grid of overrides on ``jobs`` (>= 1, default: the cores) threads;
    ``summary.json``'s runs, their ``metrics`` flattened (with the twin, e.g.
    ``joints.y.windows.settled.sensor_noise.torque_rms`` and ``prediction.noise.y.torque_rms``).
    ``shard=(i, n)``, ``0 <= i < n``: only the runs ``i, i + n, ...``. A bad ``jobs`` or
    ``shard`` is ``SceneError`` naming it."""

def analyze(scene: PathLike, set: Overrides = None, samples: int = 20) -> Analysis:
    """The analysis of a scene as ``tddob analyze --json`` prints it; ``samples``: 0 to 1000
    configurations (``SceneError`` naming it otherwise)."""

def inspect(
    urdf: Union[PathLike, "Model"],
    q: Optional[Any] = None,
    qd: Optional[Any] = None,
    package_paths: Optional[Sequence[PathLike]] = None,
    lock: Optional[Union[Mapping[str, float], Sequence[str]]] = None,
    inertia_repair: str = "degenerate",
    inertia_floor: float = 1e-6,
) -> Dict[str, Any]:
    """``tddob inspect --json``, with ``M`` (n×n), ``g``, ``c`` = C(q,q̇)q̇ as numpy arrays;
    ``urdf`` a path or a :class:`Model` (not parsed again)."""

#: The repository this module was built from.
REPOSITORY: pathlib.Path

def scene(name: PathLike) -> pathlib.Path:
    """The absolute path of the repository's scene ``name`` (relative to ``scenes/``)."""

def csv_header(joints: Sequence[str]) -> List[str]:
    """The column names of ``trajectory.csv`` for these joints."""

def signals() -> Dict[str, Dict[str, Any]]:
    """Every per-joint signal: ``{name: {"unit", "meaning", "csv"}}`` in column order."""

@final
class Experiment:
    """A scene stepped by hand, one control period per ``step()`` (``mj_step(m, d)``)."""

    def __new__(cls, scene: PathLike, set: Overrides = None) -> "Experiment": ...
    def __copy__(self) -> "Experiment":
        """The scene built again and stepped as many samples: it steps on bit for bit."""
    def __deepcopy__(self, memo: Any) -> "Experiment": ...
    def get_state(self) -> _State:
        """``{"kind", "recipe": {"scene", "set", "hash"}, "k"}``: what ``pickle`` stores."""
    def set_state(self, state: _State) -> None:
        """Back or on to the sample ``k`` of a state of this scene and overrides."""
    def step(self) -> Dict[str, Any]:
        """One period; the row: ``t``, per-signal arrays over the joints (``q``, ``qd``,
        ``qdd``, ``q_ref``, ``e``, ``tau``, ``d_hat``, ``d_lumped``, ``tau_ext``,
        ``tau_ext_hat``, ``tau_commanded``, ``saturated``), ``events``, ``divergence``.
        Holds the GIL for that one period (use ``run(n)`` to step long with it released)."""
    def run(self, n: Optional[int] = None) -> _Trajectory:
        """``n`` (>= 0) periods, or all that are left, with the GIL released; their rows."""
    def metrics(self) -> Dict[str, Any]:
        """The metrics of the rows stepped so far (as ``Run.metrics``; stepped to the end,
        ``tddob.run``'s, bit for bit, ``sensor_noise`` included)."""
    @property
    def trajectory(self) -> _Trajectory: ...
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
    def nominal_inertia(self) -> _FloatArray: ...
    def __len__(self) -> int: ...

@final
class Controller:
    """The Rust control law (``tddob_control::Controller::step``), one sample per call."""

    def __new__(
        cls,
        variant: str,
        kp: _Vector,
        kd: _Vector,
        nominal_inertia: _Vector,
        q_filter: Optional[Union[str, Mapping[str, Any]]] = None,
        period: float = 0.001,
        torque_limit: Optional[_Vector] = None,
        switch_on_time: float = 0.0,
        switch_on_ramp: float = 0.0,
        joints: Optional[Union[int, Sequence[str]]] = None,
        wraps_position: Optional[Union[bool, Sequence[bool]]] = None,
    ) -> "Controller":
        """``joints``: 1 to 256, or their names. A Tustin ``q_filter`` must keep its
        ``bandwidth`` within the Nyquist rate π/``period``, as a scene's must. Bad values are
        ``ValueError`` naming the keyword."""
    @staticmethod
    def from_scene(scene: PathLike, set: Overrides = None) -> "Controller":
        """The scene's controller, its model torque (pd-gravity, computed-torque), estimator
        compensation and reference."""
    def step(
        self,
        q: _Vector,
        qd: _Vector,
        qdd: Optional[_Vector] = None,
        q_ref: Optional[_Vector] = None,
        qd_ref: Optional[_Vector] = None,
        qdd_ref: Optional[_Vector] = None,
        *,
        t: Optional[float] = None,
        feedforward: Optional[_Vector] = None,
        tau_ext: Optional[_Vector] = None,
    ) -> _FloatArray:
        """The torque to hold until the next sample, one per joint (``qdd``: td-direct only;
        ``tau_ext``: td-ideal only; no ``q_ref``: the scene's reference)."""
    def reference(self, t: Optional[float] = None) -> Tuple[_FloatArray, _FloatArray, _FloatArray]:
        """The scene's ``(q_ref, qd_ref, qdd_ref)`` at t (default: the next sample's)."""
    def reset(self) -> None: ...
    def __copy__(self) -> "Controller": ...
    def __deepcopy__(self, memo: Any) -> "Controller": ...
    def get_state(self) -> _State:
        """``recipe`` (how it was built) and the changing part: ``k``, ``torque``, ``last``,
        ``law``, ``estimator``; plain Python values (what ``pickle`` stores)."""
    def set_state(self, state: _State) -> None:
        """Takes back the changing part of ``get_state()``."""
    @property
    def last(self) -> Dict[str, npt.NDArray[Any]]: ...
    @property
    def d_hat(self) -> _FloatArray: ...
    @property
    def joints(self) -> List[str]: ...
    @property
    def period(self) -> float: ...
    @property
    def variant(self) -> str: ...
    @property
    def nominal_inertia(self) -> _FloatArray: ...
    @property
    def k(self) -> int: ...
    @property
    def time(self) -> float: ...
    @property
    def initial_position(self) -> Optional[_FloatArray]: ...

@final
class Estimator:
    """A scene's ``[estimator]`` (momentum observer or TD-DOB measurement), one sample per call."""

    def __copy__(self) -> "Estimator": ...
    def __deepcopy__(self, memo: Any) -> "Estimator": ...
    def get_state(self) -> _State:
        """``recipe``, ``state`` (floats) and ``detected``: what ``pickle`` stores."""
    def set_state(self, state: _State) -> None: ...

    @staticmethod
    def from_scene(scene: PathLike, set: Overrides = None) -> "Estimator": ...
    def update(self, q: _Vector, qd: _Vector, tau: _Vector) -> _FloatArray:
        """τ̂_ext at t from the measurement at t and the torque held over the last period."""
    def reset(self) -> None: ...
    @property
    def detected(self) -> bool: ...
    @property
    def estimate(self) -> _FloatArray: ...
    @property
    def kind(self) -> str: ...
    @property
    def joints(self) -> List[str]: ...

@final
class Model:
    """A URDF loaded once (the keywords of :func:`inspect`): its dynamic terms in DOF order,
    gravity (0, 0, −9.81) m/s² in the root frame."""

    def __new__(
        cls,
        urdf: PathLike,
        package_paths: Optional[Sequence[PathLike]] = None,
        lock: Optional[Union[Mapping[str, float], Sequence[str]]] = None,
        inertia_repair: str = "degenerate",
        inertia_floor: float = 1e-6,
    ) -> "Model": ...
    def mass_matrix(self, q: _Vector) -> _FloatArray:
        """M(q), n×n."""
    def gravity(self, q: _Vector) -> _FloatArray:
        """g(q) = RNEA(q, 0, 0)."""
    def coriolis(self, q: _Vector, qd: _Vector) -> _FloatArray:
        """C(q, q̇), n×n: C q̇ = RNEA(q, q̇, 0) − g(q), Ṁ − 2C skew-symmetric."""
    def rnea(self, q: _Vector, qd: _Vector, qdd: _Vector) -> _FloatArray:
        """τ = M(q)q̈ + C(q, q̇)q̇ + g(q)."""
    @property
    def dofs(self) -> List[str]: ...
    @property
    def nv(self) -> int: ...
    @property
    def name(self) -> str: ...
    @property
    def urdf(self) -> os.PathLike[str]: ...
    @property
    def total_mass(self) -> float: ...
    @property
    def warnings(self) -> List[str]: ...
