"""A lineax linear solver for the Newton systems of a stacked batch (``batch.py``).

An implicit Runge–Kutta method on a stacked block ``y`` of shape ``(n_x, B)`` (robots along the
last axis) solves, at every stage, ``(I − γ h J) δ = r`` with ``J = ∂f/∂y`` of size
``(n_x B)²``. The robots do not interact, so ``J`` is block-diagonal: one ``n_x × n_x`` block per
robot. diffrax's default linear solver would materialise the dense ``(n_x B)²`` matrix (a 9-state
skid-steer block of 1024 robots: 85 M entries, 680 MB, and an LU of O((n_x B)³)).
:class:`BlockDiagonalLU` instead

* reads every block at once from ``n_x`` Jacobian-vector products (column colouring: the
  tangent with ones in state row ``k`` for every robot returns column ``k`` of every block,
  because robot ``b``'s derivatives do not depend on robot ``c``'s state), and
* factorises and solves all ``B`` blocks with Gaussian elimination (no pivoting, see
  :func:`block_lu`), written with the block index innermost: every operation is one ``(B,)``
  vector operation. On this project's 2-core host, for 1024 blocks of 9 × 9: the factorisation
  (once per step) 0.4–0.7 ms, a solve (once per Newton iteration) 0.03 ms; LAPACK through
  ``jax.scipy.linalg.lu_factor`` over a ``(B, n, n)`` stack, called once per matrix on a CPU,
  took 1.1 ms to factorise and ``jax.numpy.linalg.solve`` 1.8 ms to solve.

It is exact for block-diagonal operators and wrong for any other, which is why only the
stacked batch uses it. A robot whose block holds NaN (a frozen robot, see ``batch.py``) gets a
NaN solution; the other robots are untouched.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
import lineax as lx

__all__ = ["BlockDiagonalLU", "block_lu", "block_solve"]


def block_lu(a):
    """LU factors of ``B`` matrices at once, without pivoting: ``a`` (n, n, B) → (n, n, B).

    ``a[i, j, b]`` is entry (i, j) of matrix ``b``; the result packs the unit lower triangle
    below the diagonal and the upper triangle on and above it (``a = L U``). Every entry is one
    (B,) vector operation.

    Without pivoting because every matrix here is a Newton matrix ``I − γ h J``, which tends
    to ``I`` as the step ``h`` shrinks, and because the solve only sets how fast the Newton
    iteration converges, not what it converges to (the iteration tests the true residual).
    A tiny pivot at a large step makes that robot's iteration diverge, the step is rejected and
    retried smaller; an exact zero makes that robot non-finite, which freezes it and has it
    re-run alone (``batch.py``). Partial pivoting written this way (row swaps by selects) took
    0.8–1.1 ms for 1024 blocks of 9 × 9, against 0.4–0.7 ms.
    """
    n = a.shape[0]
    r = [[a[i, j] for j in range(n)] for i in range(n)]
    for k in range(n):
        inv = 1.0 / r[k][k]
        for i in range(k + 1, n):
            lik = r[i][k] * inv
            r[i][k] = lik
            for j in range(k + 1, n):
                r[i][j] = r[i][j] - lik * r[k][j]
    return jnp.stack([jnp.stack(row) for row in r])


def block_solve(lu, b):
    """Solve ``a x = b`` for ``B`` systems at once from :func:`block_lu`: b (n, B) → x (n, B)."""
    n = lu.shape[0]
    y = []
    for i in range(n):                                    # L y = b (unit diagonal)
        s = b[i]
        for j in range(i):
            s = s - lu[i, j] * y[j]
        y.append(s)
    x = [None] * n
    for i in reversed(range(n)):                          # U x = y
        s = y[i]
        for j in range(i + 1, n):
            s = s - lu[i, j] * x[j]
        x[i] = s / lu[i, i]
    return jnp.stack(x)


class BlockDiagonalLU(lx.AbstractLinearSolver):
    """Solve ``A x = b`` for an operator on ``(n_x, B)`` arrays that is block-diagonal over the
    last axis (module docstring), or on one robot's ``(n_x,)`` state (one block: used under
    ``vmap`` so that a batch of single-robot solves vectorises and never calls LAPACK, see
    :func:`wmrsim.solvers.make_solver`). State: the packed LU factors."""

    def init(self, operator, options: dict[str, Any]):
        """Read the blocks with ``n_x`` coloured JVPs and factorise them."""
        del options
        struct = operator.in_structure()
        if not (isinstance(struct, jax.ShapeDtypeStruct) and len(struct.shape) in (1, 2)
                and operator.out_structure() == struct):
            raise ValueError("BlockDiagonalLU needs a square operator on one (n_x,) or "
                             "(n_x, B) array")
        n, rest = struct.shape[0], struct.shape[1:]
        eye = jnp.eye(n, dtype=struct.dtype).reshape((n, n) + (1,) * len(rest))
        cols = jax.vmap(operator.mv)(jnp.broadcast_to(eye, (n, n) + rest))
        return block_lu(jnp.swapaxes(cols, 0, 1))         # cols[k, i, b] = A_b[i, k]

    def compute(self, state, vector, options: dict[str, Any]):
        """``x = A⁻¹ vector`` for every block; always reported successful (a singular block
        gives inf/NaN for that robot only)."""
        del options
        return block_solve(state, vector), lx.RESULTS.successful, {}

    def transpose(self, state, options: dict[str, Any]):
        raise NotImplementedError("BlockDiagonalLU does not support transposed solves")

    def conj(self, state, options: dict[str, Any]):
        raise NotImplementedError("BlockDiagonalLU does not support complex operators")

    def assume_full_rank(self):
        return True
