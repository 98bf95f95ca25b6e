"""Compiled mutation and recombination (docs/spec.md §1), bit for bit the NumPy operators.

:func:`swarmevo.genome.mutate` and :func:`swarmevo.genome.recombine` run these
kernels; the NumPy versions they replaced stay in :mod:`swarmevo.genome`
(``mutate_reference``, ``recombine_reference``) as the slow references the
tests hold them to: same genes, same order, and the generator left in the same
state afterwards (tests/genome/test_operators_compiled.py).

Why compiled: in the experiments the island cycle was about a tenth of a
worker's time (incremental, evolved networks), most of it NumPy's per-call
overhead on arrays of a few dozen genes. The draws are exactly those of the
references and in the same order: Numba's ``Generator.random``/``uniform`` call
NumPy's own bit generator (its ``next_double``), so the same stream comes out
and the caller's generator advances as it would have.

Both kernels return fresh arrays in the references' order before sorting,
plus what :meth:`Genome._make` needs to finish the genome (whether to sort,
whether the parent's link keys still hold).
"""

from __future__ import annotations

import numpy as np

from swarmevo._jit import njit
from swarmevo.genome.keys import SHIFT


@njit(cache=True, inline="always")
def _in_sorted(v, arr):
    """Whether ``v`` is an element of the sorted array ``arr`` (binary search)."""
    lo = 0
    hi = arr.shape[0]
    while lo < hi:
        mid = (lo + hi) >> 1
        if arr[mid] < v:
            lo = mid + 1
        else:
            hi = mid
    return lo < arr.shape[0] and arr[lo] == v


@njit(cache=True, inline="always")
def _in_first(v, arr, n):
    for k in range(n):
        if arr[k] == v:
            return True
    return False


@njit(cache=True)
def _finish(ids, bias, src, dst, w):
    """Genes in canonical order (node genes by id, link genes by key; stable, as
    :meth:`Genome._make` sorts) and the link keys."""
    keys = (src << SHIFT) | dst
    o = np.argsort(ids, kind="mergesort")
    lo = np.argsort(keys, kind="mergesort")
    return ids[o], bias[o], src[lo], dst[lo], w[lo], keys[lo]


@njit(cache=True)
def mutate_kernel(rng, ids, bias, src, dst, weight, keys, point_rate, point_range,
                  structural, structural_rate, delete_fraction, init_bias_range,
                  init_weight_range, perceptron, inputs_only, parallel, attempts, id_space,
                  n_ids, n_inputs, offspring_scope):
    """Steps 1-5 of :func:`swarmevo.genome.mutate_reference` with its draws.

    Returns ``(ids, bias, src, dst, weight, keys)``: the genes in canonical
    order and their link keys (sorted only where a pair or id was added or
    changed; deletions keep the parent's order).
    """
    n_nodes = ids.shape[0]
    n_links = src.shape[0]
    n = n_nodes + n_links
    # 1: point mutations, biases then weights
    values = np.empty(n)
    values[:n_nodes] = bias
    values[n_nodes:] = weight
    u = rng.random(n)
    k = 0
    for i in range(n):
        if u[i] < point_rate:
            k += 1
    if k:
        d = rng.uniform(-point_range, point_range, k)
        j = 0
        for i in range(n):
            if u[i] < point_rate:
                values[i] += d[j]
                j += 1
    if not structural:
        return (ids.copy(), values[:n_nodes].copy(), src.copy(), dst.copy(),
                values[n_nodes:].copy(), keys.copy())
    # 2: which genes mutate structurally, and which of those delete
    if offspring_scope:  # at most one gene of the offspring (structural_scope = "offspring")
        us = np.ones(n)
        if rng.random() < structural_rate and n:
            us[min(np.int64(rng.random() * n), n - 1)] = -1.0
    else:
        us = rng.random(n)
    m = 0
    for i in range(n):
        if us[i] < structural_rate:
            m += 1
    if m == 0:
        return (ids.copy(), values[:n_nodes].copy(), src.copy(), dst.copy(),
                values[n_nodes:].copy(), keys.copy())
    ud = rng.random(m)
    struct = np.zeros(n, np.bool_)
    delete = np.zeros(n, np.bool_)
    j = 0
    for i in range(n):
        if us[i] < structural_rate:
            struct[i] = True
            delete[i] = ud[j] < delete_fraction
            j += 1
    # 3: new node genes: each adding node gene's first free id among its draws
    n_add_nodes = 0
    if not perceptron:
        for i in range(n_nodes):
            if struct[i] and not delete[i]:
                n_add_nodes += 1
    new_ids = np.empty(n_add_nodes, np.int64)
    n_new = 0
    if n_add_nodes:
        c = rng.random((n_add_nodes, attempts))
        for r in range(n_add_nodes):
            for a in range(attempts):
                v = np.int64(c[r, a] * id_space)
                if not _in_sorted(v, ids) and not _in_first(v, new_ids, n_new):
                    new_ids[n_new] = v
                    n_new += 1
                    break
    new_bias = rng.uniform(-init_bias_range, init_bias_range, n_new)
    # 4: link events: reconnections of dangling links, and additions
    src_w = src.copy()  # link ends after reconnection
    dst_w = dst.copy()
    link_delete = delete[n_nodes:].copy()
    events = np.empty(n_links, np.int64)
    ev_src_ok = np.empty(n_links, np.bool_)
    ev_dst_ok = np.empty(n_links, np.bool_)
    ev_re = np.empty(n_links, np.bool_)
    n_ev = 0
    for li in range(n_links):
        if not struct[n_nodes + li]:
            continue
        s_ok = src[li] >= id_space or _in_sorted(src[li], ids)
        d_ok = dst[li] >= id_space or _in_sorted(dst[li], ids)
        re = not (s_ok and d_ok)
        if re:
            link_delete[li] = False  # a dangling link that mutates is reconnected instead
        if re or not link_delete[li]:
            events[n_ev] = li
            ev_src_ok[n_ev] = s_ok
            ev_dst_ok[n_ev] = d_ok
            ev_re[n_ev] = re
            n_ev += 1
    add_src = np.empty(n_ev, np.int64)
    add_dst = np.empty(n_ev, np.int64)
    n_add = 0
    relinked = False
    if n_ev:
        # pools: inputs, outputs (one id range), then the genome's hidden ids
        n_io = n_ids - id_space
        n_pool = n_io if perceptron else n_io + n_nodes
        pool = np.empty(n_pool, np.int64)
        for q in range(n_io):
            pool[q] = id_space + q
        if not perceptron:
            pool[n_io:] = ids
        n_src = n_inputs if inputs_only else n_pool
        n_dst = n_pool - n_inputs
        ud2 = rng.random((n_ev, attempts, 2))
        taken = np.empty(n_ev, np.int64)
        n_taken = 0
        for r in range(n_ev):
            li = events[r]
            for a in range(attempts):
                cs = pool[np.int64(ud2[r, a, 0] * n_src)]
                cd = pool[n_inputs + np.int64(ud2[r, a, 1] * n_dst)]
                if ev_re[r]:
                    if ev_src_ok[r]:
                        cs = src_w[li]
                    if ev_dst_ok[r]:
                        cd = dst_w[li]
                key = (cs << SHIFT) | cd
                if not parallel:
                    if _in_sorted(key, keys) or _in_first(key, taken, n_taken):
                        continue
                    taken[n_taken] = key
                    n_taken += 1
                relinked = True
                if ev_re[r]:
                    src_w[li] = cs
                    dst_w[li] = cd
                else:
                    add_src[n_add] = cs
                    add_dst[n_add] = cd
                    n_add += 1
                break
    new_weight = rng.uniform(-init_weight_range, init_weight_range, n_add)
    # 5: deletions (a deleted node's links dangle), then assembly
    sort = n_new > 0 or relinked
    keep = ~delete[:n_nodes]
    out_ids = np.concatenate((ids[keep], new_ids[:n_new]))
    out_bias = np.concatenate((values[:n_nodes][keep], new_bias))
    keep = ~link_delete
    out_src = np.concatenate((src_w[keep], add_src[:n_add]))
    out_dst = np.concatenate((dst_w[keep], add_dst[:n_add]))
    out_w = np.concatenate((values[n_nodes:][keep], new_weight))
    if sort:
        out_ids, out_bias, out_src, out_dst, out_w, out_keys = _finish(out_ids, out_bias,
                                                                       out_src, out_dst, out_w)
        return out_ids, out_bias, out_src, out_dst, out_w, out_keys
    # deletions only: what remains keeps its order
    return out_ids, out_bias, out_src, out_dst, out_w, (out_src << SHIFT) | out_dst


@njit(cache=True, inline="always")
def _picks(xa, xb, ua, ub):
    """Balanced recombination of one gene type, by a merge of the sorted unique
    gene keys ``xa``, ``xb``: ``(ia, vb, ib)``, the kept genes of a (similar ones
    always, extra ones where ``ua``) as indices into a, for each the index into b
    whose value it takes (a similar gene whose draw ``ua`` is False) or -1, and
    b's kept extra genes (where ``ub``) as indices into b."""
    ia = np.empty(xa.shape[0], np.int64)
    vb = np.empty(xa.shape[0], np.int64)
    ib = np.empty(xb.shape[0], np.int64)
    i = 0
    j = 0
    p = 0
    q = 0
    while i < xa.shape[0] or j < xb.shape[0]:
        if j == xb.shape[0] or (i < xa.shape[0] and xa[i] < xb[j]):
            if ua[i]:
                ia[p] = i
                vb[p] = -1
                p += 1
            i += 1
        elif i == xa.shape[0] or xb[j] < xa[i]:
            if ub[j]:
                ib[q] = j
                q += 1
            j += 1
        else:
            ia[p] = i
            vb[p] = -1 if ua[i] else j
            p += 1
            i += 1
            j += 1
    return ia[:p], vb[:p], ib[:q]


@njit(cache=True, inline="always")
def _values(va, vb_values, ia, vb, ib):
    """The kept genes' values: a's (or b's where ``vb`` names one), then b's extras."""
    out = np.empty(ia.shape[0] + ib.shape[0])
    for k in range(ia.shape[0]):
        out[k] = va[ia[k]] if vb[k] < 0 else vb_values[vb[k]]
    for k in range(ib.shape[0]):
        out[ia.shape[0] + k] = vb_values[ib[k]]
    return out


@njit(cache=True)
def recombine_kernel(u, a_ids, a_bias, a_src, a_dst, a_w, a_keys, b_ids, b_bias, b_src, b_dst,
                     b_w, b_keys):
    """:func:`swarmevo.genome.recombine_reference` for genomes of unique link pairs,
    from its draws ``u = rng.random(len(a) + len(b)) < 0.5``: the kept genes of a
    (their values from b where a similar pair's draw is False), then b's kept
    extra genes, nodes and links apart, then sorted; returns ``(ids, bias, src, dst,
    weight, keys, ok)``, ``ok`` False (and nothing else computed) when a genome
    repeats a link pair, which the caller leaves to the reference."""
    for k in range(1, a_keys.shape[0]):
        if a_keys[k] == a_keys[k - 1]:
            return _empty_genes() + (False,)
    for k in range(1, b_keys.shape[0]):
        if b_keys[k] == b_keys[k - 1]:
            return _empty_genes() + (False,)
    na_n = a_ids.shape[0]
    na = na_n + a_src.shape[0]
    nb_n = b_ids.shape[0]
    ia, vb, ib = _picks(a_ids, b_ids, u[:na_n], u[na:na + nb_n])
    ids = np.concatenate((a_ids[ia], b_ids[ib]))
    bias = _values(a_bias, b_bias, ia, vb, ib)
    ia, vb, ib = _picks(a_keys, b_keys, u[na_n:na], u[na + nb_n:])
    src = np.concatenate((a_src[ia], b_src[ib]))
    dst = np.concatenate((a_dst[ia], b_dst[ib]))
    w = _values(a_w, b_w, ia, vb, ib)
    return _finish(ids, bias, src, dst, w) + (True,)


@njit(cache=True, inline="always")
def _empty_genes():
    e = np.empty(0, np.int64)
    return e, np.empty(0), e.copy(), e.copy(), np.empty(0), e.copy()
