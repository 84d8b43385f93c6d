"""Robot-arm disturbance experiments (time-delayed disturbance observers), from Python.

The Rust lab and runner of the ``tddob`` CLI, with numpy in and out:

- ``run(scene)`` runs a scene as ``tddob run`` does: ``Run.trajectory`` holds the columns of
  ``trajectory.csv`` (bit for bit), ``Run.metrics`` the content of ``metrics.json``.
- ``compare``, ``sweep``, ``analyze`` and ``inspect``: the CLI's studies and reports.
- ``Experiment(scene)``: one control period per ``step()``, the state readable in between.
- ``Controller`` and ``Estimator``: the Rust control law and external-torque estimator, one
  sample per call, for a plant simulated elsewhere (MuJoCo, hardware, ...).

Long calls release the GIL and stop at the next sample on Ctrl-C (``KeyboardInterrupt``).
The interrupt is process-wide: Ctrl-C during a call on the main thread also stops the
``run``, ``compare`` and ``sweep`` calls other threads have in progress then (each raises
``KeyboardInterrupt``). ``Experiment.step()`` holds the GIL for its one period.
Errors carry the CLI's one-line messages, its flags named as the keyword arguments:
``SceneError`` (a ``ValueError``) for bad input, ``DivergedError`` (with the partial
trajectory attached) when the simulation leaves its bounds. A bad argument (``samples=-1``,
``joints=0``) is a ``ValueError`` naming it (``samples: must be >= 0, got -1``).
"""

from __future__ import annotations

import os
from typing import Any, Dict, List, Mapping, Optional, Sequence, Union

import contextlib
import functools
import signal as _signal
import threading

from . import _tddob
from ._tddob import (
    Controller,
    DivergedError,
    Estimator,
    Experiment,
    InternalError,
    OutputError,
    SceneError,
    csv_header,
    inspect,
    signals,
)


@contextlib.contextmanager
def _terminable():
    """SIGTERM (what Slurm and Kubernetes send) ends a long call as Ctrl-C does: at the next
    sample, with its outputs written, then ``SystemExit(143)``. Only where Python would have
    died of it: the main thread, and no SIGTERM handler of the caller's own."""
    if (
        threading.current_thread() is not threading.main_thread()
        or _signal.getsignal(_signal.SIGTERM) is not _signal.SIG_DFL
    ):
        yield
        return

    def terminate(signum, frame):
        raise SystemExit(128 + signum)

    _signal.signal(_signal.SIGTERM, terminate)
    try:
        yield
    finally:
        _signal.signal(_signal.SIGTERM, _signal.SIG_DFL)


def _long(function):
    """A long call of the Rust module under :func:`_terminable`."""

    @functools.wraps(function)
    def call(*args, **kwargs):
        with _terminable():
            return function(*args, **kwargs)

    return call


analyze = _long(_tddob.analyze)
compare = _long(_tddob.compare)
sweep = _long(_tddob.sweep)

__version__ = _tddob.__version__

__all__ = [
    "Controller",
    "DivergedError",
    "Estimator",
    "Experiment",
    "InternalError",
    "OutputError",
    "Run",
    "SceneError",
    "analyze",
    "compare",
    "csv_header",
    "inspect",
    "run",
    "signals",
    "sweep",
]

PathLike = Union[str, "os.PathLike[str]"]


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
        warnings: what the build, the analysis and the outputs warned about.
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
        return list(self.metrics["joints"].keys()) if self.metrics else []

    def to_pandas(self):
        """The trajectory as a ``pandas.DataFrame`` indexed by ``t`` (needs pandas)."""
        try:
            import pandas as pd
        except ImportError as e:  # pragma: no cover - depends on the environment
            raise ImportError("Run.to_pandas() needs pandas: pip install pandas") from e
        frame = pd.DataFrame(self.trajectory)
        return frame.set_index("t", drop=False)

    def __len__(self) -> int:
        t = self.trajectory.get("t")
        return 0 if t is None else len(t)

    def __repr__(self) -> str:
        scene = self.metrics.get("scene") if self.metrics else None
        return f"Run(scene={scene!r}, rows={len(self)}, out={self.out!r})"


def run(
    scene: PathLike,
    set: Optional[Union[Mapping[str, Any], Sequence[str]]] = None,
    out: Optional[PathLike] = None,
    recording: bool = False,
) -> Run:
    """Runs a scene as ``tddob run`` does and returns its :class:`Run`.

    Args:
        scene: the scene file (TOML).
        set: overrides as ``--set``: ``{"controller.kp": 50}`` or ``["controller.kp=50"]``.
        out: an output folder: the CLI's outputs are written there (``trajectory.csv``,
            ``metrics.json``, and ``recording.rrd`` with ``recording=True``). Without it
            nothing is written.
        recording: also write the Rerun recording (needs ``out``).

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
        r = _tddob._run(scene, set=set, out=out, recording=recording)
    return Run(r["trajectory"], r["metrics"], r["warnings"], r["out"])
