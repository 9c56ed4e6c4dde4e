"""wmrsim.fit.uncertainty and wmrsim.fit.params: against closed forms (linear least squares),
scipy's t quantiles, and the transformations' round trips."""

from __future__ import annotations

import math

import numpy as np
import pytest

from wmrsim.errors import InputError
from wmrsim.fit.params import FreeParam, dtheta_dphi, from_phi, get_value, parse_name, to_phi
from wmrsim.fit.uncertainty import summarise, t_quantile


def test_linear_regression_matches_the_textbook_formulas():
    """For y = X β + e the summary must be OLS's: s² = RSS/(n−p), Cov = s² (XᵀX)⁻¹."""
    rng = np.random.default_rng(0)
    n, p = 40, 3
    X = np.column_stack([np.ones(n), np.linspace(0, 1, n), rng.normal(size=n)])
    beta = np.array([1.0, -2.0, 0.5])
    y = X @ beta + rng.normal(0, 0.1, n)
    b, *_ = np.linalg.lstsq(X, y, rcond=None)
    r = X @ b - y
    s = summarise(["a", "b", "c"], b, X, r, np.ones(n, bool), [1.0] * 3)
    s2 = r @ r / (n - p)
    cov = s2 * np.linalg.inv(X.T @ X)
    np.testing.assert_allclose(s["residual_variance"], s2, rtol=1e-12)
    np.testing.assert_allclose(s["se"], np.sqrt(np.diag(cov)), rtol=1e-10)
    np.testing.assert_allclose(s["corr"], cov / np.outer(np.sqrt(np.diag(cov)),
                                                         np.sqrt(np.diag(cov))), rtol=1e-9)
    from scipy import stats

    tq = stats.t.ppf(0.975, n - p)
    np.testing.assert_allclose(s["ci"][:, 1] - b, tq * np.sqrt(np.diag(cov)), rtol=1e-6)
    assert s["undetermined"] == [] and s["dof"] == n - p


def test_nuisance_columns_are_projected_out():
    """The θ block of the full inverse equals the reduced (projected) inverse."""
    rng = np.random.default_rng(1)
    J = rng.normal(size=(30, 5))
    r = rng.normal(size=30)
    s = summarise(["a", "b"], np.array([1.0, 2.0]), J, r, np.ones(30, bool), [1.0, 1.0])
    full = np.linalg.inv(J.T @ J)[:2, :2] * (r @ r / 28)
    np.testing.assert_allclose(s["se"], np.sqrt(np.diag(full)), rtol=1e-10)


def test_collinear_columns_are_named_undetermined():
    J = np.column_stack([np.linspace(0, 1, 20), 2 * np.linspace(0, 1, 20), np.ones(20)])
    s = summarise(["a", "b", "c"], np.array([1.0, 1.0, 1.0]), J, np.zeros(20),
                  np.ones(20, bool), [1.0] * 3)
    assert set(s["undetermined"]) == {"a", "b"}
    assert math.isfinite(s["se"][2]) and math.isnan(s["se"][0])
    zero = summarise(["a", "b"], np.array([1.0, 1.0]), np.column_stack(
        [np.ones(10), np.zeros(10)]), np.zeros(10), np.ones(10, bool), [1.0, 1.0])
    assert zero["undetermined"] == ["b"]


@pytest.mark.parametrize("dof", [1, 3, 5, 12, 50, 1000, 10**7])
@pytest.mark.parametrize("q", [0.975, 0.995, 0.9])
def test_t_quantile_against_scipy(q, dof):
    from scipy import stats

    tol = 1e-9 if dof < 10**7 else 1e-6          # beyond 10⁷: the normal quantile
    assert t_quantile(q, dof) == pytest.approx(stats.t.ppf(q, dof), rel=tol)


def test_transformations_round_trip_and_derivative():
    fps = [FreeParam("a", ("a",), None, 2.0), FreeParam("b", ("b",), None, 2.0, 0.0),
           FreeParam("c", ("c",), None, 2.0, -math.inf, 5.0),
           FreeParam("d", ("d",), None, 2.0, 1.0, 3.0)]
    import jax

    with jax.enable_x64(True):
        for th in ([2.0, 2.0, 2.0, 2.0], [-7.0, 0.01, -30.0, 2.9]):
            phi = to_phi(fps, th)
            np.testing.assert_allclose(np.asarray(from_phi(fps, phi)), th, rtol=1e-12)
            jac = np.diag(np.asarray(jax.jacfwd(lambda f: from_phi(fps, f))(phi)))
            np.testing.assert_allclose(dtheta_dphi(fps, th), jac, rtol=1e-10)
        np.testing.assert_allclose(to_phi(fps, [2.0] * 4)[0], 0.0)


def test_parameter_names():
    assert parse_name("friction.sigma2", "w") == (("friction", "sigma2"), None)
    assert parse_name("l[0, 1]", "w") == (("l",), (0, 1))
    for bad in ("", "a..b", "x[", "x[1,1]", "1a", 3):
        with pytest.raises(InputError):
            parse_name(bad, "w")
    from wmrsim.models.trailers import TrailerParams

    p = TrailerParams(np.array([0.6, 0.6]), np.array([0.2, 0.3]), 0.0)
    assert get_value(p, ("L",), (0, 1), "L[0,1]", "w") == 0.6
    with pytest.raises(InputError, match="different start values"):
        get_value(p, ("Lh",), (0, 1), "Lh[0,1]", "w")
    with pytest.raises(InputError, match="name one entry"):
        get_value(p, ("L",), None, "L", "w")
    with pytest.raises(InputError, match="unknown parameter 'Q'"):
        get_value(p, ("Q",), None, "Q", "w")
