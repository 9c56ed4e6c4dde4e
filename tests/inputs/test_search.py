"""Table look-ups (wmrsim.inputs._search) against JAX's own: jnp.searchsorted and jnp.interp,
bit for bit, on both sides of the comparison/binary-search threshold, at and next to every row,
outside the table, under jit and vmap."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from wmrsim.inputs import _search
from wmrsim.inputs.signals import Table


def queries(ts: np.ndarray, rng) -> np.ndarray:
    """Every row, one ulp either side of it, points between rows and far outside."""
    near = np.concatenate([ts, np.nextafter(ts, -np.inf), np.nextafter(ts, np.inf)])
    inside = rng.uniform(ts[0], ts[-1], 50)
    return np.concatenate([near, inside, [ts[0] - 10.0, ts[-1] + 10.0, -1e300, 1e300,
                                          -0.0, 0.0]])


@pytest.mark.parametrize("k", [2, 3, 8, _search.COMPARE_ALL_ROWS, _search.COMPARE_ALL_ROWS + 1,
                               100])
def test_bit_for_bit_jax_searchsorted_and_interp(k):
    rng = np.random.default_rng(k)
    with jax.enable_x64(True):
        ts = np.cumsum(rng.uniform(0.01, 2.0, k))
        ts -= ts[k // 2]                                    # a row at exactly zero
        vs = rng.normal(size=k) * 10.0
        q = queries(ts, rng)
        ts_j, vs_j, q_j = jnp.asarray(ts), jnp.asarray(vs), jnp.asarray(q)
        want_i = np.asarray(jnp.searchsorted(ts_j, q_j, side="right"))
        want_v = np.asarray(jnp.interp(q_j, ts_j, vs_j))
        got_i = jax.jit(jax.vmap(lambda t: _search.rows_at_or_before(ts_j, t)))(q_j)
        got_v = jax.jit(jax.vmap(lambda t: _search.interp(t, ts_j, vs_j)))(q_j)
        np.testing.assert_array_equal(np.asarray(got_i), want_i)
        assert np.asarray(got_v).tobytes() == want_v.tobytes()
        # arrays of times as well as scalars (both compiled: XLA may fuse the arithmetic
        # differently from eager evaluation); NaN propagates as in jnp.interp
        got_arr = np.asarray(jax.jit(_search.interp)(q_j, ts_j, vs_j))
        assert got_arr.tobytes() == want_v.tobytes()
        # several columns with one search: each column is jnp.interp's
        cols = (vs_j, 3.0 * vs_j - 1.0, jnp.cumsum(vs_j))
        many = jax.jit(lambda t: _search.interp_many(t, ts_j, cols))(q_j)
        for col, got in zip(cols, many):
            assert np.asarray(got).tobytes() == np.asarray(jnp.interp(q_j, ts_j, col)).tobytes()
        assert np.isnan(float(_search.interp(jnp.nan, ts_j, vs_j)))
        assert int(_search.rows_at_or_before(ts_j, jnp.nan)) == k


def test_short_tables_compile_without_a_search_loop():
    """The point of the comparison search: no ``while`` in a short table's program."""
    with jax.enable_x64(True):
        short = Table(np.arange(8.0), np.arange(8.0) ** 2, "linear")
        long = Table(np.arange(100.0), np.arange(100.0), "previous")
        assert "while" not in jax.jit(lambda t: short(t)).lower(1.5).as_text()
        assert "while" in jax.jit(lambda t: long(t)).lower(1.5).as_text()
        assert float(short(2.5)) == 6.5 and float(long(41.9)) == 41.0
