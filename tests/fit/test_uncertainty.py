"""wmrsim.fit.uncertainty and wmrsim.scenario.fit_params: against closed forms (linear least
squares), scipy's t quantiles, and the transformations' round trips."""

from __future__ import annotations

import math

import numpy as np
import pytest

from wmrsim.errors import InputError
from wmrsim.fit.uncertainty import summarise, t_quantile
from wmrsim.models.param_names import parse_name
from wmrsim.scenario.fit_params import FreeParam, dtheta_dphi, from_phi, get_value, to_phi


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


def test_dof_counts_the_free_initial_states():
    """Nuisance columns that no continuity row pins (free initial states) are fitted
    quantities: s² = RSS/(N − p − q) as in OLS over every column."""
    rng = np.random.default_rng(2)
    X = rng.normal(size=(25, 5))                       # 2 parameters, 3 nuisance columns
    y = rng.normal(size=25)
    b, *_ = np.linalg.lstsq(X, y, rcond=None)
    r = X @ b - y
    s = summarise(["a", "b"], b[:2], X, r, np.ones(25, bool), [1.0, 1.0], n_nuisance_free=3)
    assert s["dof"] == 20
    cov = (r @ r / 20) * np.linalg.inv(X.T @ X)[:2, :2]
    np.testing.assert_allclose(s["residual_variance"], r @ r / 20, rtol=1e-12)
    np.testing.assert_allclose(s["se"], np.sqrt(np.diag(cov)), rtol=1e-10)


def test_nuisance_projection_is_scale_free_and_rank_revealing():
    """A nuisance column 10⁻¹⁴ the size of the others still removes its direction (the
    covariance's θ block does not depend on a nuisance column's scale); a duplicated one adds
    nothing."""
    rng = np.random.default_rng(3)
    J = rng.normal(size=(40, 4))
    r = rng.normal(size=40)
    ref = summarise(["a", "b"], np.array([1.0, 2.0]), J, r, np.ones(40, bool), [1.0, 1.0])
    small = J.copy()
    small[:, 3] *= 1e-14
    dup = np.column_stack([J, J[:, 2]])
    for Jv in (small, dup):
        s = summarise(["a", "b"], np.array([1.0, 2.0]), Jv, r, np.ones(40, bool), [1.0, 1.0])
        np.testing.assert_allclose(s["se"], ref["se"], rtol=1e-9)
    full = np.linalg.inv(J.T @ J)[:2, :2] * (r @ r / 38)
    np.testing.assert_allclose(ref["se"], np.sqrt(np.diag(full)), rtol=1e-10)


def test_null_directions_and_high_correlations():
    t = np.linspace(0, 1, 20)
    J = np.column_stack([t, 2 * t, np.ones(20)])
    s = summarise(["a", "b", "c"], np.array([1.0, 1.0, 1.0]), J, np.zeros(20),
                  np.ones(20, bool), [1.0] * 3)
    v = s["null_directions"]
    assert v.shape == (3, 1)
    np.testing.assert_allclose(v[:, 0], np.array([2.0, -1.0, 0.0]) / math.sqrt(5), atol=1e-12)
    rng = np.random.default_rng(4)
    x = rng.normal(size=50)
    J2 = np.column_stack([x, x + 0.05 * rng.normal(size=50), rng.normal(size=50)])
    s2 = summarise(["a", "b", "c"], np.ones(3), J2, rng.normal(size=50), np.ones(50, bool),
                   [1.0] * 3)
    assert [(a, b) for a, b, _ in s2["high_correlations"]] == [("a", "b")]
    assert s2["high_correlations"][0][2] == pytest.approx(s2["corr"][0, 1])
    assert s2["null_directions"].shape == (3, 0)


def test_choose_held_one_per_direction_and_the_rest_determined():
    """Four parameters, two unseen directions (a·b and c·d seen only as products): the two
    held leave a refit with no unseen direction; a preferred name is held first; ties go to
    the parameter named last."""
    from wmrsim.fit.uncertainty import choose_held

    t = np.linspace(0, 1, 30)
    th = np.array([2.0, 0.5, 3.0, 1.5])
    # y1 = a b t, y2 = c d t²: relative columns ∂y/∂ln θ
    J = np.zeros((60, 4))
    J[:30, 0] = J[:30, 1] = th[0] * th[1] * t
    J[30:, 2] = J[30:, 3] = th[2] * th[3] * t**2
    names = ["a", "b", "c", "d"]
    s = summarise(names, th, J / th, np.zeros(60), np.ones(60, bool), [1.0] * 4)
    V = s["null_directions"]
    assert V.shape == (4, 2)
    held = choose_held(names, V)
    assert sorted(held) == ["b", "d"]                  # ties: the last named
    assert sorted(choose_held(names, V, preferred=["a"])) == ["a", "d"]
    keep = [i for i, n in enumerate(names) if n not in held]
    s2 = summarise([names[i] for i in keep], th[keep], (J / th)[:, keep], np.zeros(60),
                   np.ones(60, bool), [1.0] * 2)
    assert s2["null_directions"].shape == (2, 0) and not s2["undetermined"]
    with pytest.raises(InputError, match="'q' is not a free parameter"):
        choose_held(names, V, preferred=["q"])


def test_combination_of_a_product_only_pair_matches_a_monte_carlo_spread():
    """y = exp(−(r/l) t) + noise sees only r/l: l is held, r fitted (Gauss–Newton), and the
    combination r / l's SE (delta method) matches its spread over 1000 noise seeds to 8 %;
    its value does not depend on where l is held; a power shows as a fraction."""
    from wmrsim.fit.uncertainty import choose_held, combinations

    r0, l0, sig = 0.08, 0.26, 0.01
    t = np.linspace(0, 5, 80)
    c0 = r0 / l0

    def jac(r, l):
        y = np.exp(-(r / l) * t)
        return np.column_stack([-t / l * y, t * r / l**2 * y]) / sig, y

    J, _ = jac(r0, l0)
    s = summarise(["r", "l"], np.array([r0, l0]), J, np.zeros(t.size), np.ones(t.size, bool),
                  [1.0, 1.0])
    V = s["null_directions"]
    assert set(s["undetermined"]) == {"r", "l"}
    held = choose_held(["r", "l"], V)
    assert held == ["l"]
    rng = np.random.default_rng(5)
    Y = np.exp(-c0 * t) + sig * rng.normal(size=(1000, t.size))

    def fit_r(Y, lh):
        r = np.full(Y.shape[0], r0 * 1.2 * lh / l0)
        for _ in range(20):                            # Gauss–Newton on r, l held at lh
            y = np.exp(-(r[:, None] / lh) * t)
            g = -t / lh * y
            r -= np.sum(g * (y - Y), axis=1) / np.sum(g * g, axis=1)
        return r

    r_hat = fit_r(Y, l0)
    vals, ses = [], []
    for i in range(40):
        Ji, yi = jac(r_hat[i], l0)
        si = summarise(["r"], r_hat[i:i + 1], Ji[:, :1], (yi - Y[i]) / sig,
                       np.ones(t.size, bool), [1.0])
        comb = combinations(["r", "l"], [r_hat[i], l0], [si["se"][0], math.nan], held, V)
        assert len(comb) == 1 and comb[0]["expression"] == "r / l"
        assert comb[0]["parameters"] == {"r": 1.0, "l": -1.0} and comb[0]["held"] == "l"
        vals.append(comb[0]["value"])
        ses.append(comb[0]["se"])
    np.testing.assert_allclose(vals, r_hat[:40] / l0, rtol=1e-12)
    spread = np.std(r_hat / l0, ddof=1)
    assert np.mean(ses) == pytest.approx(spread, rel=0.08)
    np.testing.assert_allclose(fit_r(Y[:5], 1.3 * l0) / (1.3 * l0), r_hat[:5] / l0, rtol=1e-9)
    # a·b² seen only together: hold a (the larger weight), b·a^(1/2) determined
    x = np.linspace(0, 1, 20)
    a, b = 2.0, 3.0
    J = np.column_stack([b * b * x, 2 * a * b * x, x**2])
    s = summarise(["a", "b", "c"], np.array([a, b, 1.0]), J, np.zeros(20), np.ones(20, bool),
                  [1.0] * 3)
    h = choose_held(["a", "b", "c"], s["null_directions"])
    assert h == ["a"]
    comb = combinations(["a", "b", "c"], [a, b, 1.0], [0.1, 0.1, 0.1], h, s["null_directions"])
    assert [c["expression"] for c in comb] == ["b * a^(1/2)"]
    assert comb[0]["value"] == pytest.approx(b * math.sqrt(a), rel=1e-9)
    assert comb[0]["se"] == pytest.approx(0.1 * math.sqrt(a), rel=1e-9)
