"""swarmevo.network._simd (chain8, gather_sum8, gather_clip8) against scalar loops (docs/design.md, "Speed").

The vector chain must give the bits of eight scalar chains (one IEEE multiply,
then one add, in source order), wherever the lanes start in the arrays.
"""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from numba import njit

from swarmevo.network._simd import chain8, gather_clip8, gather_sum8


@njit(cache=False)
def _vector(w, w_base, stride, src, src_off, j_lo, j_hi, acc, a_in, a_out):
    chain8(w, w_base, stride, src, src_off, j_lo, j_hi, acc, a_in, a_out)


@njit(cache=False)
def _scalar(w, w_base, stride, src, src_off, j_lo, j_hi, acc, a_in, a_out):
    for k in range(8):
        s = acc[a_in + k]
        for j in range(j_lo, j_hi):
            s += w[w_base + j * stride + k] * src[src_off + j]
        acc[a_out + k] = s


@settings(max_examples=150, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), stride=st.integers(1, 30), j_lo=st.integers(0, 5),
       n_terms=st.integers(0, 25), src_off=st.integers(0, 7), a_in=st.integers(0, 9),
       shift=st.sampled_from([0, -9, -8, 8, 9, 12]), w_base=st.integers(0, 11))
def test_chain8_gives_the_bits_of_eight_scalar_chains(seed, stride, j_lo, n_terms, src_off,
                                                      a_in, shift, w_base):
    rng = np.random.default_rng(seed)
    j_hi = j_lo + n_terms
    # magnitudes over many orders, so that rounding differs with the order of the terms
    w = rng.uniform(-1, 1, w_base + j_hi * stride + 8) * 10.0 ** rng.integers(-8, 8, 1)[0]
    w[rng.uniform(size=w.shape) < 0.2] = 0.0
    src = rng.uniform(0, 1, src_off + j_hi + 1) * 10.0 ** rng.integers(-5, 5, src_off + j_hi + 1)
    a_out = a_in + shift if a_in + shift >= 0 else a_in + 8  # the same lanes or disjoint ones
    acc = rng.normal(size=max(a_in, a_out) + 8) * 1e3
    want, got = acc.copy(), acc.copy()
    _scalar(w, w_base, stride, src, src_off, j_lo, j_hi, want, a_in, a_out)
    _vector(w, w_base, stride, src, src_off, j_lo, j_hi, got, a_in, a_out)
    assert np.array_equal(want.view(np.uint64), got.view(np.uint64))


def test_chain8_with_no_terms_copies_and_in_place_updates():
    acc = np.arange(16, dtype=np.float64)
    w = np.ones(16)
    src = np.ones(4)
    _vector(w, 0, 1, src, 0, 2, 2, acc, 0, 8)  # no terms: a copy of lanes 0..7 to 8..15
    assert np.array_equal(acc, np.r_[np.arange(8), np.arange(8)].astype(float))
    _vector(w, 0, 0, src, 0, 0, 3, acc, 0, 0)  # in place, three terms of 1 * 1
    assert np.array_equal(acc[:8], np.arange(8) + 3.0)


def test_chain8_refuses_other_types():
    import pytest
    from numba.core.errors import TypingError

    @njit(cache=False)
    def bad(w, src, acc):
        chain8(w, 0, 1, src, 0, 0, 1, acc, 0, 0)

    with pytest.raises(TypingError):
        bad(np.ones(8, np.float32), np.ones(2), np.ones(8))

    @njit(cache=False)
    def strided(w, src, acc):
        chain8(w, 0, 1, src[::2], 0, 0, 1, acc, 0, 0)

    with pytest.raises(TypingError):  # a strided view would be read as if contiguous
        strided(np.ones(8), np.ones(4), np.ones(8))


# -- gather_sum8 / gather_clip8: each lane's sources through its own index ------------

@njit(cache=False)
def _gather_vector(w, idx, j_lo, j_hi, src, base, pre, bias, out, clip):
    if clip:
        gather_clip8(w, idx, j_lo, j_hi, src, base, pre, 3, bias, 1, out, 2)
    else:
        gather_sum8(w, idx, j_lo, j_hi, src, base, out, 2)


@njit(cache=False)
def _gather_scalar(w, idx, j_lo, j_hi, src, base, pre, bias, out, clip):
    for k in range(8):
        s = pre[3 + k] if clip else 0.0
        for j in range(j_lo, j_hi):
            s += w[8 * j + k] * src[base + idx[8 * j + k]]
        out[2 + k] = min(max(s - bias[1 + k], 0.0), 1.0) if clip else s


@settings(max_examples=150, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), j_lo=st.integers(0, 4), n_terms=st.integers(0, 20),
       base=st.integers(0, 9), clip=st.booleans(), nan=st.booleans())
def test_gather_chains_give_the_bits_of_eight_scalar_chains(seed, j_lo, n_terms, base, clip,
                                                            nan):
    rng = np.random.default_rng(seed)
    j_hi = j_lo + n_terms
    n_src = 30
    w = rng.uniform(-1, 1, 8 * j_hi + 8) * 10.0 ** rng.integers(-8, 8, 8 * j_hi + 8)
    w[rng.uniform(size=w.shape) < 0.2] = 0.0
    idx = rng.integers(0, n_src, 8 * j_hi + 8).astype(np.int32)
    src = rng.uniform(-1, 1, base + n_src) * 10.0 ** rng.integers(-5, 5, base + n_src)
    pre = rng.normal(size=12) * rng.choice([1e-3, 1.0, 1e3])
    bias = rng.normal(size=10)
    if nan:  # a NaN sum stays NaN through the clip, as with Numba's min/max
        pre[3 + rng.integers(8)] = np.nan
    want = np.full(11, 7.0)
    got = want.copy()
    _gather_scalar(w, idx, j_lo, j_hi, src, base, pre, bias, want, clip)
    _gather_vector(w, idx, j_lo, j_hi, src, base, pre, bias, got, clip)
    assert np.array_equal(np.isnan(want), np.isnan(got))
    ok = ~np.isnan(want)
    assert np.array_equal(want[ok].view(np.uint64), got[ok].view(np.uint64))
    if clip:
        assert ((got[2:10] >= 0.0) & (got[2:10] <= 1.0) | np.isnan(got[2:10])).all()
    assert got[0] == got[1] == got[10] == 7.0  # nothing written outside the 8 lanes


def test_gather_chains_refuse_other_types():
    import pytest
    from numba.core.errors import TypingError

    @njit(cache=False)
    def bad_index(w, idx, src, out):
        gather_sum8(w, idx, 0, 1, src, 0, out, 0)

    with pytest.raises(TypingError):  # the indices are int32
        bad_index(np.ones(8), np.zeros(8, np.int64), np.ones(2), np.ones(8))

    @njit(cache=False)
    def strided(w, idx, src, out):
        gather_clip8(w, idx, 0, 1, src, 0, out, 0, out[::2], 0, out, 0)

    with pytest.raises(TypingError):
        strided(np.ones(8), np.zeros(8, np.int32), np.ones(2), np.ones(16))
