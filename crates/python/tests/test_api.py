"""What `help()` shows: every public call has a signature, and no default is shown as
`Ellipsis` (PyO3's rendering of a Rust expression)."""

from __future__ import annotations

import inspect as python_inspect
import pydoc

import pytest

import tddob

CALLS = [getattr(tddob, name) for name in tddob.__all__ if callable(getattr(tddob, name))]
METHODS = [
    getattr(cls, name)
    for cls in (tddob.Controller, tddob.Estimator, tddob.Experiment, tddob.Model)
    for name in dir(cls)
    if not name.startswith("_") and callable(getattr(cls, name))
]


@pytest.mark.parametrize("call", CALLS + METHODS, ids=lambda c: getattr(c, "__qualname__", repr(c)))
def test_every_call_has_a_signature_without_ellipsis(call):
    if isinstance(call, type) and (issubclass(call, BaseException) or call is tddob.Estimator):
        return  # exceptions take a message; an Estimator is built by from_scene only
    signature = python_inspect.signature(call)
    assert "Ellipsis" not in str(signature) and "..." not in str(signature), signature


@pytest.mark.parametrize("call", [tddob.inspect, tddob._tddob.inspect, tddob.Model])
def test_help_of_inspect_and_model_shows_their_defaults(call):
    parameters = python_inspect.signature(call).parameters
    assert parameters["package_paths"].default is None
    assert parameters["inertia_repair"].default == "degenerate"
    assert parameters["inertia_floor"].default == 1e-06
    assert "Ellipsis" not in pydoc.render_doc(call)
