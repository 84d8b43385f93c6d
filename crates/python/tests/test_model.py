"""`tddob.Model`: a URDF loaded once, its M(q), g(q), C(q, q̇) (Pinocchio-like), and `inspect`
of a Model without parsing the URDF again."""

from __future__ import annotations

import re

import numpy as np
import pytest

import tddob
from conftest import ROOT

PANDA_URDF = ROOT / "robots" / "example-robot-data" / "robots" / "panda_description" / "urdf" / "panda.urdf"
LOCK = {"panda_finger_joint1": 0.02, "panda_finger_joint2": 0.02}
Q = np.array([0.1, -0.785, 0.2, -2.356, 0.3, 1.571, 0.785])
QD = np.array([0.1, -0.2, 0.3, 0.1, 0.0, 0.2, -0.1])


@pytest.fixture(scope="module")
def model():
    with pytest.warns(tddob.TddobWarning):
        return tddob.Model(PANDA_URDF, lock=LOCK)


def test_the_mass_matrix_is_symmetric_positive_definite(model):
    M = model.mass_matrix(Q)
    assert M.shape == (7, 7) and M.dtype == np.float64
    assert np.allclose(M, M.T, rtol=0, atol=1e-12 * np.abs(M).max())
    assert np.linalg.eigvalsh(M).min() > 0


def test_the_terms_are_the_rnea_of_the_same_model(model):
    zero = np.zeros(7)
    g = model.gravity(Q)
    assert np.array_equal(g, model.rnea(Q, zero, zero))
    # C(q, q̇)q̇ = RNEA(q, q̇, 0) − g(q); M q̈ = RNEA(q, 0, q̈) − g(q).
    C = model.coriolis(Q, QD)
    np.testing.assert_allclose(C @ QD, model.rnea(Q, QD, zero) - g, rtol=1e-9, atol=1e-12)
    qdd = np.linspace(-1.0, 1.0, 7)
    np.testing.assert_allclose(model.mass_matrix(Q) @ qdd, model.rnea(Q, zero, qdd) - g, rtol=1e-9, atol=1e-12)


def test_mdot_minus_twice_c_is_skew_symmetric(model):
    # Ṁ along q̇ by central differences (step 1e-6 s: error ~1e-12 of |Ṁ|).
    h = 1e-6
    Mdot = (model.mass_matrix(Q + h * QD) - model.mass_matrix(Q - h * QD)) / (2 * h)
    N = Mdot - 2 * model.coriolis(Q, QD)
    assert np.abs(N + N.T).max() < 1e-6 * np.abs(Mdot).max() + 1e-9


def test_inspect_of_a_model_equals_inspect_of_its_urdf(model):
    by_path = tddob.inspect(PANDA_URDF, q=Q, qd=QD, lock=LOCK)
    with pytest.warns(tddob.TddobWarning):
        by_model = tddob.inspect(model, q=Q, qd=QD)
    assert by_model.keys() == by_path.keys()
    for key, value in by_path.items():
        if isinstance(value, np.ndarray):
            assert np.array_equal(by_model[key], value), key
        else:
            assert by_model[key] == value, key
    # The simulator's M and g (Rapier) are the model's (RNEA), to rounding.
    np.testing.assert_allclose(by_model["M"], model.mass_matrix(Q), rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(by_model["g"], model.gravity(Q), rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(by_model["c"], model.coriolis(Q, QD) @ QD, rtol=1e-9, atol=1e-12)


def test_a_model_has_its_names_and_refuses_loading_keywords_again(model):
    assert model.dofs == [f"panda_joint{i}" for i in range(1, 8)] and model.nv == 7
    assert model.total_mass > 0 and model.name == "panda"
    with pytest.raises(ValueError, match="^lock: a Model was loaded with its own"):
        tddob.inspect(model, lock=LOCK)
    with pytest.raises(ValueError, match=r"^q: expected 7 values \(one per joint\), got 2"):
        model.gravity([0.0, 0.0])


def test_a_state_past_inspects_limit_is_refused_by_name():
    planar = tddob.Model(ROOT / "robots" / "planar_2link" / "planar_2link.urdf")
    limit = "beyond the limit of 1e4 (where a run counts as diverged)"
    cases = [
        (lambda: planar.rnea([0, 1], [1e200, 1e200], [0, 0]), "qd[0]"),
        (lambda: planar.rnea([0, 1], [0, 0], [0, -2e4]), "qdd[1]"),
        (lambda: planar.mass_matrix([1e300, 0]), "q[0]"),
        (lambda: planar.gravity([0, -1e5]), "q[1]"),
        (lambda: planar.coriolis([0, 0], [0, 10001.0]), "qd[1]"),
    ]
    for call, name in cases:
        with pytest.raises(ValueError, match=rf"^{re.escape(name)}: .* {re.escape(limit)}$"):
            call()
    # At the limit itself the terms are finite (inspect evaluates there too).
    assert np.all(np.isfinite(planar.rnea([1e4, -1e4], [1e4, 1e4], [1e4, 1e4])))
    assert np.all(np.isfinite(planar.coriolis([0, 0], [1e4, -1e4])))
