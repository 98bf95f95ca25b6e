"""Explicit 8-lane multiply-add chains for the network steps (docs/design.md, "Speed").

A dense network's rows are independent sums, so eight rows can share one
vector register: lane ``k`` holds the sum of row ``i0 + k``. Numba does not
find this vectorisation itself. Its SLP vectoriser, which would pack the
eight scalar accumulators of the former code, is off by default since Numba
0.57 because it miscompiled code (numba/numba#8852). The loop vectoriser,
given a loop over the rows, runs a 7-row tail scalar and adds alias checks:
it was slower than the scalar chains (0.31 against 0.26 us a network tick).
So :func:`chain8` spells out the vector code in LLVM IR.

The sparse step (:mod:`swarmevo.network.packed`, "lanes") puts eight live
rows of a network side by side too, but their sources differ from lane to
lane: :func:`gather_sum8` and :func:`gather_clip8` load each lane's source
through its own index, and a lane with fewer terms than the others is padded
with zero weights (``acc + 0 * a`` is ``acc``: a sum that starts at +0 never
becomes -0, and every ``a`` is finite).

The bits do not change. Every lane does what the scalar chain did: one IEEE
multiply, then one IEEE add, in the order of the sources, with no
fused multiply-add (LLVM contracts only operations that carry the
``contract`` flag, and these carry none). tests/test_network.py checks dense
networks of every tail length against the reference ``Network`` bit for bit,
and tests/test_simd.py checks ``chain8`` against a scalar loop.
"""

from __future__ import annotations

from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

__all__ = ["chain8", "gather_clip8", "gather_sum8"]

_LANES = 8


@intrinsic
def chain8(typingctx, w, w_base, stride, src, src_off, j_lo, j_hi, acc, a_in, a_out):
    """``acc[a_out + k] = acc[a_in + k] + w[w_base + j*stride + k] * src[src_off + j]``
    summed over ``j = j_lo .. j_hi - 1`` in that order, for the lanes ``k = 0..7``.

    All arrays are C-contiguous float64 and 1-D (others do not compile); every
    index must lie inside its array for all eight lanes (nothing is checked: the
    caller sizes the arrays).
    The lanes read (``a_in``...) and written (``a_out``...) are the same
    (an update in place) or do not overlap. Callable from njit code only.
    """
    ints = (w_base, stride, src_off, j_lo, j_hi, a_in, a_out)
    if not all(isinstance(t, types.Integer) for t in ints):
        return None
    for arr in (w, src, acc):
        # contiguous: the code steps through memory by 8 bytes and ignores strides, so a
        # strided view must not compile (Numba keeps 'C' for rows and step-1 slices)
        if not (isinstance(arr, types.Array) and arr.ndim == 1 and arr.dtype == types.float64
                and arr.layout == "C"):
            return None
    sig = types.void(w, w_base, stride, src, src_off, j_lo, j_hi, acc, a_in, a_out)

    def codegen(context, builder, signature, args):
        w_v, wb, st, src_v, so, jl, jh, acc_v, ai, ao = args
        at = signature.args
        vec = ir.VectorType(ir.DoubleType(), _LANES)
        splat = ir.Constant(ir.VectorType(ir.IntType(32), _LANES), [0] * _LANES)
        undef = ir.Constant(vec, ir.Undefined)

        def data(k, value):
            return context.make_array(at[k])(context, builder, value).data

        def i64(k, value):
            return context.cast(builder, value, at[k], types.int64)

        w_p, src_p, acc_p = data(0, w_v), data(3, src_v), data(7, acc_v)
        wb, st, so, jl, jh = i64(1, wb), i64(2, st), i64(4, so), i64(5, jl), i64(6, jh)
        ai, ao = i64(8, ai), i64(9, ao)
        start = builder.load(builder.bitcast(builder.gep(acc_p, [ai]), vec.as_pointer()), align=8)
        slot = cgutils.alloca_once_value(builder, start)  # promoted to a register by LLVM
        with cgutils.for_range(builder, builder.sub(jh, jl)) as loop:
            j = builder.add(jl, loop.index)
            x = builder.load(builder.gep(src_p, [builder.add(so, j)]))
            xs = builder.shuffle_vector(
                builder.insert_element(undef, x, ir.Constant(ir.IntType(32), 0)), undef, splat)
            off = builder.add(wb, builder.mul(j, st))
            wv = builder.load(builder.bitcast(builder.gep(w_p, [off]), vec.as_pointer()), align=8)
            builder.store(builder.fadd(builder.load(slot), builder.fmul(wv, xs)), slot)
        out = builder.bitcast(builder.gep(acc_p, [ao]), vec.as_pointer())
        builder.store(builder.load(slot), out, align=8)
        return context.get_dummy_value()

    return sig, codegen


def _data(context, builder, ty, value):
    return context.make_array(ty)(context, builder, value).data


def _vec_ptr(builder, base, off, vec):
    return builder.bitcast(builder.gep(base, [off]), vec.as_pointer())


def _is_c_array(arr, dtype) -> bool:
    return (isinstance(arr, types.Array) and arr.ndim == 1 and arr.dtype == dtype
            and arr.layout == "C")


def _gather_loop(builder, slot, w_p, idx_p, src_b, jl, jh):
    """``slot += w[8j + k] * src_b[idx[8j + k]]`` for j in [jl, jh), lanes k = 0..7."""
    vec = ir.VectorType(ir.DoubleType(), _LANES)
    ivec = ir.VectorType(ir.IntType(32), _LANES)
    undef = ir.Constant(vec, ir.Undefined)
    eight = ir.Constant(ir.IntType(64), _LANES)
    with cgutils.for_range(builder, builder.sub(jh, jl)) as loop:
        off = builder.mul(builder.add(jl, loop.index), eight)
        iv = builder.load(_vec_ptr(builder, idx_p, off, ivec), align=4)
        xs = undef
        for k in range(_LANES):
            lane = ir.Constant(ir.IntType(32), k)
            i = builder.sext(builder.extract_element(iv, lane), ir.IntType(64))
            xs = builder.insert_element(xs, builder.load(builder.gep(src_b, [i])), lane)
        wv = builder.load(_vec_ptr(builder, w_p, off, vec), align=8)
        builder.store(builder.fadd(builder.load(slot), builder.fmul(wv, xs)), slot)


def _gather_typing(w, idx, src, ints, floats):
    if not all(isinstance(t, types.Integer) for t in ints):
        return False
    return _is_c_array(idx, types.int32) and all(_is_c_array(a, types.float64)
                                                  for a in (w, src, *floats))


@intrinsic
def gather_sum8(typingctx, w, idx, j_lo, j_hi, src, base, out, o):
    """``out[o + k] = 0.0 + w[8j + k] * src[base + idx[8j + k]]`` summed over
    ``j = j_lo .. j_hi - 1`` in that order, for the lanes ``k = 0..7``.

    ``w``, ``src``, ``out``: C-contiguous 1-D float64; ``idx``: C-contiguous 1-D
    int32 (others do not compile). Nothing is checked: every index must lie
    inside its array. Callable from njit code only.
    """
    if not _gather_typing(w, idx, src, (j_lo, j_hi, base, o), (out,)):
        return None
    sig = types.void(w, idx, j_lo, j_hi, src, base, out, o)

    def codegen(context, builder, signature, args):
        at = signature.args
        w_p, idx_p, src_p, out_p = (_data(context, builder, at[k], args[k]) for k in (0, 1, 4, 6))
        jl, jh, bs, oo = (context.cast(builder, args[k], at[k], types.int64) for k in (2, 3, 5, 7))
        vec = ir.VectorType(ir.DoubleType(), _LANES)
        slot = cgutils.alloca_once_value(builder, ir.Constant(vec, [0.0] * _LANES))
        _gather_loop(builder, slot, w_p, idx_p, builder.gep(src_p, [bs]), jl, jh)
        builder.store(builder.load(slot), _vec_ptr(builder, out_p, oo, vec), align=8)
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def gather_clip8(typingctx, w, idx, j_lo, j_hi, src, base, pre, p, bias, b, out, o):
    """``out[o + k] = min(max(s_k - bias[b + k], 0.0), 1.0)`` with
    ``s_k = pre[p + k] + w[8j + k] * src[base + idx[8j + k]]`` summed over
    ``j = j_lo .. j_hi - 1`` in that order, for the lanes ``k = 0..7``.

    ``min``/``max`` as Numba's builtins compute them (``max(v, 0.0)`` is
    ``0.0 if 0.0 > v else v``), so a lane is what the scalar code gives, NaN
    included. Arrays as in :func:`gather_sum8`; ``out``'s lanes must not overlap
    ``src``'s that are read. Callable from njit code only.
    """
    if not _gather_typing(w, idx, src, (j_lo, j_hi, base, p, b, o), (pre, bias, out)):
        return None
    sig = types.void(w, idx, j_lo, j_hi, src, base, pre, p, bias, b, out, o)

    def codegen(context, builder, signature, args):
        at = signature.args
        w_p, idx_p, src_p, pre_p, bias_p, out_p = (
            _data(context, builder, at[k], args[k]) for k in (0, 1, 4, 6, 8, 10))
        jl, jh, bs, pp, bb, oo = (
            context.cast(builder, args[k], at[k], types.int64) for k in (2, 3, 5, 7, 9, 11))
        vec = ir.VectorType(ir.DoubleType(), _LANES)
        slot = cgutils.alloca_once_value(
            builder, builder.load(_vec_ptr(builder, pre_p, pp, vec), align=8))
        _gather_loop(builder, slot, w_p, idx_p, builder.gep(src_p, [bs]), jl, jh)
        v = builder.fsub(builder.load(slot), builder.load(_vec_ptr(builder, bias_p, bb, vec),
                                                          align=8))
        zero = ir.Constant(vec, [0.0] * _LANES)
        one = ir.Constant(vec, [1.0] * _LANES)
        v = builder.select(builder.fcmp_ordered(">", zero, v), zero, v)
        v = builder.select(builder.fcmp_ordered("<", one, v), one, v)
        builder.store(v, _vec_ptr(builder, out_p, oo, vec), align=8)
        return context.get_dummy_value()

    return sig, codegen
