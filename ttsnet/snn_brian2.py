"""The same network in Brian2, for cross-checks (tests) and speed comparisons (benchmarks).

Brian2 is a test dependency and is imported only when these functions run. The model mirrors
:mod:`ttsnet.snn_kernels` step for step: float32 state, the input current cleared in the
``start`` slot, stimulation and synaptic delivery in the ``synapses`` slot (stimulus first), a
reference-code integration written as single-operation statements in the ``end`` slot (so that
Brian2's code generation cannot reorder the float32 arithmetic), and an ``on_pre`` delay of
``d - 1`` ms for an engine delay of ``d`` ms (see the delay semantics in :mod:`ttsnet.snn`).
With STDP, the postsynaptic pathway runs before the presynaptic one, which gives the engine's
pairing: an arrival in the step its target spikes is depression.

The caller picks the code-generation target or device (``brian2.prefs.codegen.target`` or
``brian2.set_device``) before calling :func:`build`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ttsnet.snn import SpikingNetwork
from ttsnet.errors import InputError

# Two 0.5 ms half-steps of v, then u: the reference code's order of operations, one statement
# per float operation so that Brian2 rounds as the engine does.
_HALF_STEP = """
k = 0.04*v**2
k = k + 5*v
k = k + 140
k = k - u
k = k + I
v = v + 0.5*k
"""
_INTEGRATION = _HALF_STEP + _HALF_STEP + "u = u + a*(b*v - u)\n"

_NEURON_MODEL = """
v : 1
u : 1
I : 1
a : 1 (constant)
b : 1 (constant)
c : 1 (constant)
d : 1 (constant)
"""


@dataclass
class Brian2Model:
    """A built Brian2 network of ``n_copies`` independent copies of the engine's network side
    by side (copy ``r`` owns neurons ``r * N .. (r + 1) * N - 1``)."""

    network: object
    neurons: object
    spikes: object  # SpikeMonitor of all neurons
    exc_synapses: object  # None without excitatory neurons
    n_copies: int
    n_synapses: int

    def run(self, duration_ms: int) -> None:
        import brian2 as b2

        self.network.run(duration_ms * b2.ms, namespace={})

    def spike_trains(self) -> tuple[np.ndarray, np.ndarray]:
        """Recorded ``(times_ms, neurons)`` sorted by time, then neuron (the engine's order)."""
        import brian2 as b2

        times = np.round(np.asarray(self.spikes.t / b2.ms)).astype(np.int64)
        neurons = np.asarray(self.spikes.i, np.int64)
        order = np.lexsort((neurons, times))
        return times[order], neurons[order]

    def exc_weights(self) -> np.ndarray:
        """Excitatory weights of copy 0 as ``(n_exc, S)``, rows as in the engine."""
        w = np.asarray(self.exc_synapses.w[:])
        return w.reshape(self.n_copies, -1)[0].reshape(-1, self.n_synapses)


def build(net: SpikingNetwork, times_ms: np.ndarray, neurons: np.ndarray, plastic: bool = False,
          n_copies: int = 1, record: bool = True, dtype=np.float32) -> Brian2Model:
    """Brian2 twin of ``net`` (its current weights) driven by stimulus events: neuron
    ``neurons[e]`` gets ``I = i_stim`` in step ``times_ms[e]`` (global ms; repeated pairs
    count once). Neuron indices may address any of the ``n_copies`` copies. ``plastic`` adds
    the pair STDP rule of ``net.config.stdp`` to the excitatory synapses."""
    import brian2 as b2

    cfg = net.config
    if plastic and cfg.stdp.rule != "pair":
        raise InputError("snn_brian2.build: only the pair STDP rule has a Brian2 twin")
    n, n_exc = net.n_neurons, net.n_exc
    n_all = n * n_copies
    times_ms = np.asarray(times_ms, np.int64)
    neurons = np.asarray(neurons, np.int64)
    if times_ms.shape != neurons.shape or (neurons.size and (
            neurons.min() < 0 or neurons.max() >= n_all or times_ms.min() < 0)):
        raise InputError("snn_brian2.build: stimulus times (ms >= 0) and neurons must be "
                         f"equal-length arrays with neurons in [0, {n_all})")
    events = np.unique(np.stack([times_ms, neurons], 1), axis=0)

    group = b2.NeuronGroup(n_all, _NEURON_MODEL, threshold="v >= v_peak",
                           reset="v = c; u = u + d", dtype=dtype,
                           namespace={"v_peak": cfg.v_peak}, name="izhikevich")
    v0, u0 = net.initial_state()
    abcd = [np.tile(x, n_copies) for x in net.neuron_parameters()]
    group.a, group.b, group.c, group.d = abcd
    group.v = np.tile(v0, n_copies)
    group.u = np.tile(u0, n_copies)
    clear = group.run_regularly("I = 0", when="start", name="clear_input")
    integrate = group.run_regularly(_INTEGRATION, when="end", name="integrate")

    gen = b2.SpikeGeneratorGroup(n_all, events[:, 1], events[:, 0] * b2.ms, name="stimulus")
    stim = b2.Synapses(gen, group, on_pre="I_post += i_stim", namespace={"i_stim": cfg.i_stim},
                       name="stimulus_synapses")
    stim.connect(j="i")
    stim.pre.order = -10  # the stimulus current comes first, as in the engine

    offs = (np.arange(n_copies) * n)[:, None, None]
    pre_all = (np.arange(n)[None, :, None] + offs) * np.ones((1, 1, cfg.n_synapses), np.int64)
    post_all = net.post[None].astype(np.int64) + offs
    delay_all = np.broadcast_to(net.delays[None], post_all.shape)
    w_all = np.broadcast_to(net.weights[None], post_all.shape)
    exc = np.broadcast_to((np.arange(n) < n_exc)[None, :, None], post_all.shape)

    objects = [group, clear, integrate, gen, stim]
    syn_groups = {}
    for kind, mask in (("exc", exc), ("inh", ~exc)):
        if not mask.any():
            continue
        if kind == "exc" and plastic:
            st = cfg.stdp
            syn = b2.Synapses(
                group, group,
                """w : 1
                dapre/dt = -apre/tau_plus : 1 (event-driven)
                dapost/dt = -apost/tau_minus : 1 (event-driven)""",
                on_pre="""I_post += w
                apre += a_plus
                w = clip(w - apost, 0, w_max)""",
                on_post="""apost += a_minus
                w = clip(w + apre, 0, w_max)""",
                namespace={"tau_plus": st.tau_plus_ms * b2.ms, "tau_minus": st.tau_minus_ms * b2.ms,
                           "a_plus": st.a_plus, "a_minus": st.a_minus, "w_max": cfg.w_max},
                dtype=dtype, name="exc_synapses")
        else:
            syn = b2.Synapses(group, group, "w : 1", on_pre="I_post += w", dtype=dtype,
                              name=f"{kind}_synapses")
        syn.connect(i=pre_all[mask], j=post_all[mask])
        syn.w = w_all[mask]
        syn.delay = (delay_all[mask] - 1) * b2.ms
        if kind == "exc" and plastic:
            syn.post.order = -2  # potentiation before this step's arrivals are depressed
        syn_groups[kind] = syn
        objects.append(syn)
    monitor = b2.SpikeMonitor(group, record=record, name="spikes")
    objects.append(monitor)
    b2.defaultclock.dt = 1 * b2.ms
    return Brian2Model(b2.Network(*objects), group, monitor, syn_groups.get("exc"), n_copies,
                       cfg.n_synapses)
