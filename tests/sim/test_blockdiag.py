"""The block-diagonal linear solver of the stacked implicit batch (wmrsim.sim._blockdiag)."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
import pytest

from wmrsim.sim._blockdiag import BlockDiagonalLU, block_lu, block_solve


def _newton_like(n, B, seed=0, scale=0.4):
    """B matrices I − h J with a random J: (B, n, n)."""
    rng = np.random.default_rng(seed)
    return np.eye(n)[None] + scale * rng.normal(size=(B, n, n))


@pytest.mark.parametrize("n", [1, 2, 9])
def test_block_lu_solves_every_block_like_lapack(n):
    A = _newton_like(n, 64)
    b = np.random.default_rng(1).normal(size=(64, n))
    lu = block_lu(jnp.asarray(A.transpose(1, 2, 0)))
    x = np.asarray(block_solve(lu, jnp.asarray(b.T))).T
    ref = np.linalg.solve(A, b[..., None])[..., 0]
    np.testing.assert_allclose(x, ref, rtol=1e-10, atol=1e-12)
    # the packed factors reproduce the matrices: L U = A
    lu = np.asarray(lu).transpose(2, 0, 1)
    L = np.tril(lu, -1) + np.eye(n)
    np.testing.assert_allclose(L @ np.triu(lu), A, atol=1e-12)


def test_a_singular_block_spoils_only_its_own_robot():
    A = _newton_like(3, 4)
    A[2] = 0.0                                   # robot 2: a zero pivot
    x = np.asarray(block_solve(block_lu(jnp.asarray(A.transpose(1, 2, 0))),
                               jnp.ones((3, 4))))
    assert not np.isfinite(x[:, 2]).all()
    ok = [0, 1, 3]
    np.testing.assert_allclose(x[:, ok].T, np.linalg.solve(A[ok], np.ones((3, 3, 1)))[..., 0],
                               rtol=1e-12)


def test_lineax_solve_of_a_block_diagonal_jacobian():
    """Through lineax, as diffrax's Newton iteration calls it: the blocks are read from the
    operator by coloured JVPs (robots independent), then solved."""
    import jax
    import lineax as lx

    n, B = 4, 6
    W = jnp.asarray(np.random.default_rng(2).normal(size=(n, n, B)))

    def f(y):                                    # y (n, B); robot b couples its own states
        return y + 0.3 * jnp.einsum("ikb,kb->ib", W, jnp.tanh(y))

    y0 = jnp.asarray(np.random.default_rng(3).normal(size=(n, B)))
    op = lx.linearise(lx.JacobianLinearOperator(lambda y, a: f(y), y0))
    rhs = jnp.asarray(np.random.default_rng(4).normal(size=(n, B)))
    x = lx.linear_solve(op, rhs, BlockDiagonalLU()).value
    dense = jax.jacfwd(f)(y0).reshape(n * B, n * B)
    ref = np.linalg.solve(np.asarray(dense), np.asarray(rhs).ravel()).reshape(n, B)
    np.testing.assert_allclose(x, ref, rtol=1e-10, atol=1e-12)
    # one robot's (n_x,) state is one block (the vmapped per-robot solves use this)
    x1 = lx.linear_solve(lx.linearise(lx.JacobianLinearOperator(
        lambda y, a: y + 0.3 * W[:, :, 1] @ jnp.tanh(y), y0[:, 1])), rhs[:, 1],
        BlockDiagonalLU()).value
    np.testing.assert_allclose(x1, np.asarray(x)[:, 1], rtol=1e-12, atol=1e-14)
    with pytest.raises(ValueError, match="\\(n_x,\\) or \\(n_x, B\\) array"):
        BlockDiagonalLU().init(lx.linearise(lx.JacobianLinearOperator(
            lambda y, a: y, jnp.ones((3, 2, 2)))), {})
