"""A URDF that loads only with joints held names the locks in Python's words (`lock={...}`),
as the CLI names its flags: the error is data, each front end words it."""

from __future__ import annotations

import pytest

import tddob
from conftest import ROOT

TIP = ROOT / "crates" / "model" / "tests" / "urdfs" / "massless_tip.urdf"


def test_a_massless_tip_is_refused_naming_the_lock_argument_that_holds_it():
    with pytest.raises(ValueError) as e:
        tddob.inspect(TIP)
    message = str(e.value)
    assert 'hold them with lock={"wrist": 0.0, "roll": 0.8}' in message, message
    assert "--lock" not in message, message
    # ... and that lock loads it.
    report = tddob.inspect(TIP, lock={"wrist": 0.0, "roll": 0.8})
    assert report["dofs"] == ["shoulder", "elbow"], report["dofs"]
