"""Numba kernels of the Izhikevich spiking network (paper section IV.B, V.B.1).

Plain functions over arrays; :mod:`ttsnet.snn` holds the state and validates inputs, these
kernels trust their arguments.

One 1 ms step ``t`` runs, in the order of Izhikevich's reference code (spnet):

1. ``I`` is cleared and every stimulated neuron gets ``I = i_stim``.
2. Every neuron whose ``v`` reached ``v_peak`` in the previous step's integration is
   *registered* as spiking at step ``t`` and reset: ``v <- c``, ``u <- u + d``.
   (Plastic runs: potentiation of its incoming synapses, then the traces are updated.)
3. Delivery: a spike registered at step ``tf`` through a synapse of delay ``d`` ms adds the
   synapse's weight, read now, to its target's ``I`` at step ``tf + d - 1``. A 1 ms synapse
   therefore acts in the very step its spike is registered (the crossing happened one step
   earlier), exactly as in the reference code; in Brian2 terms, integration in the ``end`` slot
   and an ``on_pre`` delay of ``d - 1`` ms. (Plastic runs: depression at each arrival.)
4. Integration: ``v += 0.5 * (0.04 v^2 + 5 v + 140 - u + I)`` twice with ``u`` and ``I``
   fixed, then ``u += a (b v - u)`` with the new ``v``.

State is float32 and every constant is a float32, in a fixed order of operations, so that the
spike trains are bit-identical to a float32 Brian2 model of the same scheme.

Synapses are addressed by the flat index ``p = pre * S + k`` of the ``(N, S)`` arrays
(``post``, ``delays``, ``w`` below are their flat views). A registered spike pushes the index of
each of its synapses into an arrival queue, one per step of a ring of ``R = max_delay + 1``
steps; a step's queue is delivered (weight read at arrival) in that step. Loops thus run over
a spike's synapses and over a step's arrivals, never over delays.

STDP (excitatory presynaptic neurons only). With ``dt = t_post - t_arrival`` in steps
(``t_arrival = tf + d - 1``): ``dt >= 1`` potentiates by ``A+ exp(-dt / tau+)``, ``dt <= 0``
depresses by ``A- exp(dt / tau-)``; an arrival in the step its target is registered is
therefore depression, as in the reference code. ``rule`` 0 (pair): additive all-to-all traces,
each change applied to ``w`` at once and clipped to ``[0, w_max]``. ``rule`` 1 (reference):
nearest-spike traces (set, not added), changes summed in a derivative ``sd``; every
``ref_period`` steps ``w += ref_drift + sd``, ``sd *= ref_sd_decay``, ``w`` clipped.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

RULE_PAIR = 0
RULE_REFERENCE = 1

_F0_04 = np.float32(0.04)
_F5 = np.float32(5.0)
_F140 = np.float32(140.0)
_FHALF = np.float32(0.5)
_FZERO = np.float32(0.0)
# Traces below this are flushed to zero: float32 denormal arithmetic is ~100x slower, and a
# change this small is below float32 resolution of any weight except exactly 0.
_TRACE_FLOOR = np.float32(1e-30)

# Layout of the float32 ``stdp`` parameter vector.
P_A_PLUS, P_A_MINUS, P_DECAY_PLUS, P_DECAY_MINUS, P_W_MAX, P_REF_DRIFT, P_REF_SD_DECAY = range(7)


@njit(cache=True, inline="always")
def _half_step(v, u, i):
    """One 0.5 ms Euler step of equation (4), in the reference code's order of float32 operations
    (Brian2's run_regularly code performs the same sequence, so spikes match exactly)."""
    k = _F0_04 * (v * v)
    k = k + _F5 * v
    k = k + _F140
    k = k - u
    k = k + i
    return v + _FHALF * k


@njit(cache=True)
def incoming_tables(post, delays, n_exc):
    """Each neuron's incoming excitatory synapses as CSR ``in_ptr (N + 1)`` over ``in_syn``
    (flat synapse index), ``in_pre`` (presynaptic neuron) and ``in_delay`` (ms), from
    ``post``/``delays`` of shape ``(N, S)``."""
    n, s = post.shape
    in_ptr = np.zeros(n + 1, np.int32)
    for j in range(n_exc):
        for k in range(s):
            in_ptr[post[j, k] + 1] += 1
    for i in range(n):
        in_ptr[i + 1] += in_ptr[i]
    fill = in_ptr[:-1].copy()
    n_in = in_ptr[n]
    in_syn = np.empty(n_in, np.int32)
    in_pre = np.empty(n_in, np.int32)
    in_delay = np.empty(n_in, np.int32)
    for j in range(n_exc):
        for k in range(s):
            q = fill[post[j, k]]
            in_syn[q] = j * s + k
            in_pre[q] = j
            in_delay[q] = delays[j, k]
            fill[post[j, k]] += 1
    return in_ptr, in_syn, in_pre, in_delay


@njit(cache=True)
def run_steps(v, u, cur, a, b, c, d, post, delays, w, in_ptr, in_syn, in_pre, in_delay,
              fired_ring, fired_cnt, queue, queue_cnt, pre_hist, post_trace, sd, ev_t, ev_n,
              ev_lo, ev_hi,
              t0, n_steps, i_stim, v_peak, n_exc, max_delay, plastic, rule, ref_period, stdp,
              rec_t, rec_n, rec_lo):
    """Advance the network ``n_steps`` 1 ms steps from global step ``t0``, in place.

    ``ev_t``/``ev_n`` ``[ev_lo, ev_hi)`` are this segment's stimulus events sorted by time,
    times relative to the segment start. ``fired_ring (R, N)``/``fired_cnt (R)`` with
    ``R = max_delay + 1`` hold the neurons registered at each recent step (by global step
    ``% R``), ``queue (R, N * S)``/``queue_cnt (R)`` the synapses arriving at each coming
    step, ``pre_hist (R, n_exc)`` the presynaptic traces at recent steps, ``sd`` the
    reference rule's derivative. Spikes are written to ``rec_t``/``rec_n``
    from ``rec_lo`` (time relative to the segment start) when ``rec_t`` is non-empty.
    Returns the number of spikes of the segment.
    """
    n = v.shape[0]
    r = fired_ring.shape[0]
    n_syn = post.shape[0] // n
    n_exc_syn = n_exc * n_syn
    record = rec_t.shape[0] > 0
    a_plus = stdp[P_A_PLUS]
    a_minus = stdp[P_A_MINUS]
    decay_plus = stdp[P_DECAY_PLUS]
    decay_minus = stdp[P_DECAY_MINUS]
    w_max = stdp[P_W_MAX]
    n_spikes = 0
    ev = ev_lo
    for step in range(n_steps):
        t = t0 + step
        slot = t % r
        # 1. input
        for i in range(n):
            cur[i] = _FZERO
        while ev < ev_hi and ev_t[ev] == step:
            cur[ev_n[ev]] = i_stim
            ev += 1
        # 2. spikes registered now: v crossed v_peak in the previous step's integration
        cnt = 0
        for i in range(n):
            if v[i] >= v_peak:
                v[i] = c[i]
                u[i] = u[i] + d[i]
                fired_ring[slot, cnt] = i
                cnt += 1
        fired_cnt[slot] = cnt
        for q in range(cnt):
            lo = fired_ring[slot, q] * n_syn
            for p in range(lo, lo + n_syn):
                due = slot + delays[p] - 1
                if due >= r:
                    due -= r
                queue[due, queue_cnt[due]] = p
                queue_cnt[due] += 1
        if record:
            for q in range(cnt):
                rec_t[rec_lo + n_spikes + q] = step
                rec_n[rec_lo + n_spikes + q] = fired_ring[slot, q]
        n_spikes += cnt
        if plastic:
            for q in range(cnt):
                i = fired_ring[slot, q]
                # potentiation by arrivals up to step t - 1: the pre trace at step t - delay,
                # decayed once more because an arrival lags its spike by delay - 1 steps
                for e in range(in_ptr[i], in_ptr[i + 1]):
                    x = pre_hist[(t - in_delay[e] + r) % r, in_pre[e]] * decay_plus
                    if x > _FZERO:
                        p = in_syn[e]
                        if rule == RULE_PAIR:
                            w_new = w[p] + x
                            w[p] = w_max if w_new > w_max else w_new
                        else:
                            sd[p] += x
            for i in range(n):
                y = post_trace[i] * decay_minus
                post_trace[i] = y if y > _TRACE_FLOOR else _FZERO
            prev = (t - 1 + r) % r
            for j in range(n_exc):
                x = pre_hist[prev, j] * decay_plus
                pre_hist[slot, j] = x if x > _TRACE_FLOOR else _FZERO
            for q in range(cnt):
                i = fired_ring[slot, q]
                if rule == RULE_PAIR:
                    post_trace[i] = post_trace[i] + a_minus
                    if i < n_exc:
                        pre_hist[slot, i] = pre_hist[slot, i] + a_plus
                else:
                    post_trace[i] = a_minus
                    if i < n_exc:
                        pre_hist[slot, i] = a_plus
        # 3. delivery of this step's arrivals
        if plastic:
            for e in range(queue_cnt[slot]):
                p = queue[slot, e]
                tgt = post[p]
                cur[tgt] = cur[tgt] + w[p]
                if p < n_exc_syn:
                    if rule == RULE_PAIR:
                        w_new = w[p] - post_trace[tgt]
                        w[p] = _FZERO if w_new < _FZERO else w_new
                    else:
                        sd[p] -= post_trace[tgt]
        else:
            for e in range(queue_cnt[slot]):
                p = queue[slot, e]
                tgt = post[p]
                cur[tgt] = cur[tgt] + w[p]
        queue_cnt[slot] = 0
        # 4. integration, in the reference code's order of operations
        for i in range(n):
            vi = v[i]
            ui = u[i]
            ii = cur[i]
            vi = _half_step(_half_step(vi, ui, ii), ui, ii)
            v[i] = vi
            u[i] = ui + a[i] * (b[i] * vi - ui)
        if plastic and rule == RULE_REFERENCE and (t + 1) % ref_period == 0:
            drift = stdp[P_REF_DRIFT]
            sd_decay = stdp[P_REF_SD_DECAY]
            for p in range(n_exc_syn):
                w_new = w[p] + (drift + sd[p])
                sd[p] = sd[p] * sd_decay
                if w_new < _FZERO:
                    w_new = _FZERO
                elif w_new > w_max:
                    w_new = w_max
                w[p] = w_new
    return n_spikes


@njit(cache=True)
def train_presentations(v0, u0, a, b, c, d, post, delays, w, in_ptr, in_syn, in_pre,
                        in_delay, n_exc, max_delay, ev_ptr, ev_t, ev_n, order, t_ms, i_stim,
                        v_peak, rule, ref_period, stdp, snapshot_every, record, rec_ptr,
                        rec_t, rec_n):
    """Plastic simulation: input ``order[p]`` (CSR ``ev_ptr``/``ev_t``/``ev_n``) for ``t_ms``
    steps per presentation, one continuous run from ``v0``/``u0``; ``w`` is updated in
    place. Every ``snapshot_every`` presentations the 2-norm of the weight change since the
    previous snapshot goes into the returned array, returned with the total number of spikes.
    With ``record``, the
    spikes of presentation ``p`` go to ``rec_t``/``rec_n`` from ``rec_ptr[p]`` (filled here;
    the buffers hold ``N * t_ms`` spikes per presentation).
    """
    n = v0.shape[0]
    r = max_delay + 1
    v = v0.copy()
    u = u0.copy()
    cur = np.zeros(n, np.float32)
    fired_ring = np.zeros((r, n), np.int32)
    fired_cnt = np.zeros(r, np.int32)
    queue = np.empty((r, w.shape[0]), np.int32)
    queue_cnt = np.zeros(r, np.int32)
    pre_hist = np.zeros((r, max(n_exc, 1)), np.float32)
    post_trace = np.zeros(n, np.float32)
    sd = np.zeros(w.shape[0], np.float32)
    n_pres = order.shape[0]
    norms = np.zeros(n_pres // snapshot_every, np.float64)
    w_prev = w.copy()
    empty_i = np.empty(0, np.int32)
    out_t = rec_t if record else empty_i
    out_n = rec_n if record else empty_i
    total = 0
    for p in range(n_pres):
        k = order[p]
        if record:
            rec_ptr[p] = total
        total += run_steps(v, u, cur, a, b, c, d, post, delays, w, in_ptr, in_syn, in_pre,
                           in_delay, fired_ring, fired_cnt, queue, queue_cnt, pre_hist,
                           post_trace, sd, ev_t, ev_n, ev_ptr[k], ev_ptr[k + 1], p * t_ms,
                           t_ms, i_stim, v_peak, n_exc, max_delay, True, rule, ref_period,
                           stdp, out_t, out_n, total)
        if (p + 1) % snapshot_every == 0:
            acc = 0.0
            for q in range(w.shape[0]):
                diff = np.float64(w[q]) - np.float64(w_prev[q])
                acc += diff * diff
                w_prev[q] = w[q]
            norms[(p + 1) // snapshot_every - 1] = np.sqrt(acc)
    if record:
        rec_ptr[n_pres] = total
    return norms, total


@njit(cache=True)
def frozen_work(n, max_delay, n_synapses, t_ms):
    """The state arrays one frozen-weight run needs, allocated once and reused input after
    input: ``v, u, cur, fired_ring, fired_cnt, queue, queue_cnt`` for ``n`` neurons and
    ``n_synapses`` synapses in all, and record arrays ``rec_t, rec_n`` for ``n * t_ms`` spikes
    (the worst case)."""
    r = max_delay + 1
    return (np.empty(n, np.float32), np.empty(n, np.float32), np.zeros(n, np.float32),
            np.zeros((r, n), np.int32), np.zeros(r, np.int32), np.empty((r, n_synapses), np.int32),
            np.zeros(r, np.int32), np.empty(n * t_ms, np.int32), np.empty(n * t_ms, np.int32))


@njit(cache=True)
def frozen_response(v0, u0, a, b, c, d, post, delays, w, in_ptr, in_syn, in_pre, in_delay,
                    n_exc, max_delay, ev_t, ev_n, ev_lo, ev_hi, t_ms, i_stim, v_peak,
                    v, u, cur, fired_ring, fired_cnt, queue, queue_cnt, rec_t, rec_n, pos):
    """One input's frozen-weight run (events ``ev_t/ev_n[ev_lo:ev_hi]``) for ``t_ms`` steps from
    ``v0``/``u0``, in the work arrays of :func:`frozen_work`; its spikes are written to
    ``rec_t/rec_n`` from ``pos``. Returns their number."""
    v[:] = v0
    u[:] = u0
    fired_cnt[:] = 0
    queue_cnt[:] = 0
    no_hist = np.zeros((1, 1), np.float32)
    no_vec = np.zeros(1, np.float32)
    return run_steps(v, u, cur, a, b, c, d, post, delays, w, in_ptr, in_syn, in_pre, in_delay,
                     fired_ring, fired_cnt, queue, queue_cnt, no_hist, no_vec, no_vec, ev_t, ev_n,
                     ev_lo, ev_hi, 0, t_ms, i_stim, v_peak, n_exc, max_delay, False, RULE_PAIR,
                     1, np.zeros(7, np.float32), rec_t, rec_n, pos)


@njit(cache=True, parallel=True)
def simulate_batch(v0, u0, a, b, c, d, post, delays, w, in_ptr, in_syn, in_pre, in_delay,
                   n_exc, max_delay, ev_ptr, ev_t, ev_n, t_ms, i_stim, v_peak, n_chunks):
    """Frozen-weight simulation of each input ``k`` (CSR ``ev_ptr``/``ev_t``/``ev_n``) for
    ``t_ms`` steps, each from ``v0``/``u0``, in parallel over the inputs.

    Returns ``counts`` (spikes per input), ``rec_start``, ``rec_t``, ``rec_n``: input ``k``'s
    spikes are ``rec_t/rec_n[rec_start[k]:rec_start[k] + counts[k]]``. The inputs are split
    into ``n_chunks`` contiguous chunks (a few per thread), each allocating its state once and
    writing its inputs' spikes one after the other from its first input times ``N * t_ms``.
    The record arrays (``B * N * t_ms``, the worst case) are allocated here, by numba, so that
    they stay plain virtual memory touched only where spikes land (numpy would ask for huge
    pages, which costs ~15 % of the run zeroing 2 MiB per chunk).
    """
    n = v0.shape[0]
    n_in = ev_ptr.shape[0] - 1
    counts = np.zeros(n_in, np.int64)
    rec_start = np.zeros(n_in, np.int64)
    rec_t = np.empty(n_in * n * t_ms, np.int32)
    rec_n = np.empty(n_in * n * t_ms, np.int32)
    n_chunks = max(1, min(n_in, n_chunks))
    for ch in prange(n_chunks):
        v, u, cur, fired_ring, fired_cnt, queue, queue_cnt, _, _ = frozen_work(
            n, max_delay, w.shape[0], 0)
        k_lo = ch * n_in // n_chunks
        pos = k_lo * n * t_ms
        for k in range(k_lo, (ch + 1) * n_in // n_chunks):
            rec_start[k] = pos
            counts[k] = frozen_response(v0, u0, a, b, c, d, post, delays, w, in_ptr, in_syn,
                                        in_pre, in_delay, n_exc, max_delay, ev_t, ev_n,
                                        ev_ptr[k], ev_ptr[k + 1], t_ms, i_stim, v_peak, v, u,
                                        cur, fired_ring, fired_cnt, queue, queue_cnt, rec_t,
                                        rec_n, pos)
            pos += counts[k]
    return counts, rec_start, rec_t, rec_n


@njit(cache=True)
def compact(rec_t, rec_n, rec_start, counts, out_t, out_n, offsets):
    """Copy input ``k``'s ``counts[k]`` spikes from ``rec_start[k]`` to ``offsets[k]``."""
    for k in range(counts.shape[0]):
        src = rec_start[k]
        dst = offsets[k]
        for q in range(counts[k]):
            out_t[dst + q] = rec_t[src + q]
            out_n[dst + q] = rec_n[src + q]
