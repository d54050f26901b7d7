"""The TTSNet spiking network: Izhikevich neurons with delays and STDP (paper section IV.B).

A :class:`SpikingNetwork` holds connectivity, conduction delays and weights; the numerics live
in :mod:`ttsnet.snn_kernels`. Units: time in ms (one simulation step is 1 ms), membrane
potential in mV, currents and weights in the dimensionless units of Izhikevich's model.

Stimulus format: one input is an integer array of shape ``(K, 2)`` of ``(time_ms, neuron)``
pairs; each pair means "this neuron receives ``I = i_stim`` during that 1 ms step" (a repeated
pair counts once). Times lie in ``[0, T)`` for a run of ``T`` ms.

Delay semantics: a spike is *registered* at step ``t`` when ``v`` reached ``v_peak`` in the
integration of step ``t - 1`` (spike times below are registration steps). Through a synapse of
delay ``d`` ms its weight is added to the target's input current of step ``t + d - 1`` and
integrated in that step, so a 1 ms synapse acts in the step its spike is registered, as in
Izhikevich's reference code (a Brian2 ``on_pre`` delay of ``d - 1`` ms with integration in the
``end`` slot). A stimulus at step ``t`` can thus make its neuron spike at step ``t + 1`` at the
earliest.

Every run (training or inference) starts from the same initial state: ``v = -65`` mV for every
neuron and ``u = b * v``, the resting state used in the reference code.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numba
import numpy as np

from ttsnet import snn_kernels as K
from ttsnet.checks import is_int, is_real, plain_numbers
from ttsnet.errors import ConfigError, InputError
from ttsnet.saved import read_npz

# Paper Table 1 (Izhikevich 2003): (a, b, c, d) of each neuron kernel.
KERNELS: dict[str, tuple[float, float, float, float]] = {
    "RS": (0.02, 0.2, -65.0, 8.0),  # regular spiking, excitatory
    "IB": (0.02, 0.2, -55.0, 4.0),  # intrinsically bursting, excitatory
    "CH": (0.02, 0.2, -50.0, 2.0),  # chattering, excitatory
    "FS": (0.1, 0.2, -65.0, 2.0),  # fast spiking, inhibitory
    "LTS": (0.02, 0.25, -65.0, 2.0),  # low-threshold spiking, inhibitory
}
EXCITATORY_KERNELS = ("RS", "IB", "CH")
INHIBITORY_KERNELS = ("FS", "LTS")

V_INIT_MV = -65.0  # initial membrane potential of every run; u starts at b * v
FLOAT32_MAX = float(np.finfo(np.float32).max)  # the kernels run in float32
SERIAL_BELOW = 4  # batches smaller than this run on one thread
FORMAT_VERSION = 1


STDP_RULES = ("pair", "reference")


@dataclass(frozen=True)
class STDPConfig:
    """Spike-timing-dependent plasticity of excitatory synapses (paper section V.B.1).

    ``rule="pair"`` (the paper): additive pair-based traces, each change applied to the weight
    in the step it happens. ``rule="reference"``: Izhikevich's reference scheme, nearest-spike
    traces whose changes accumulate in a derivative ``sd``; every ``ref_period_ms`` the weight
    gets ``w += ref_drift + sd``, then ``sd *= ref_sd_decay``. Trace decay per ms is
    ``exp(-1 / tau)`` in both (the reference code's 0.95 corresponds to tau = 19.5 ms).
    """

    a_plus: float = 0.1  # V.B.1: potentiation amplitude A+
    a_minus: float = 0.12  # V.B.1: depression amplitude A-
    tau_plus_ms: float = 20.0  # V.B.1: tau+
    tau_minus_ms: float = 20.0  # V.B.1: tau-
    rule: str = "pair"
    ref_period_ms: int = 1000  # reference code: weights updated once a second
    ref_drift: float = 0.01  # reference code: constant added to every weight each update
    ref_sd_decay: float = 0.9  # reference code: the derivative decays by this each update

    def __post_init__(self) -> None:
        for name in ("a_plus", "a_minus", "ref_drift"):
            value = getattr(self, name)
            if not (is_real(value) and 0 <= value <= FLOAT32_MAX):
                raise ConfigError(f"STDPConfig.{name} must be a finite number >= 0 (within "
                                  f"float32), got {value!r}")
        for name in ("tau_plus_ms", "tau_minus_ms"):
            value = getattr(self, name)
            if not (is_real(value) and value > 0):
                raise ConfigError(f"STDPConfig.{name} must be a finite number > 0 ms, got {value!r}")
        if self.rule not in STDP_RULES:
            raise ConfigError(f"STDPConfig.rule must be one of {STDP_RULES}, got {self.rule!r}")
        if not is_int(self.ref_period_ms, low=1):
            raise ConfigError(
                f"STDPConfig.ref_period_ms must be an integer >= 1, got {self.ref_period_ms!r}")
        if not (is_real(self.ref_sd_decay) and 0 <= self.ref_sd_decay <= 1):
            raise ConfigError(
                f"STDPConfig.ref_sd_decay must be in [0, 1], got {self.ref_sd_decay!r}")
        plain_numbers(self, ("a_plus", "a_minus", "ref_drift", "tau_plus_ms", "tau_minus_ms",
                              "ref_sd_decay"), ("ref_period_ms",))


@dataclass(frozen=True)
class SNNConfig:
    """Size, connectivity, weights and timing of the network (paper section IV.B, Table 1)."""

    n_exc: int = 200  # IV.B: excitatory neurons (indices 0 .. n_exc-1)
    n_inh: int = 50  # IV.B: inhibitory neurons (indices n_exc .. N-1)
    n_synapses: int = 25  # IV.B: outgoing synapses per neuron, distinct targets, no self
    max_delay_ms: int = 20  # IV.B: conduction delays uniform in [1, max_delay_ms]
    w_exc: float = 6.0  # IV.B: initial excitatory weight
    w_inh: float = -5.0  # IV.B: inhibitory weight (fixed)
    w_max: float = 10.0  # V.B.1: excitatory weights stay in [0, w_max]
    i_stim: float = 20.0  # IV.B: current a stimulated neuron receives for 1 ms
    v_peak: float = 30.0  # IV.B: spike cut-off, mV
    t_ms: int = 250  # IV.B: duration T of one input presentation, ms
    n_presentations: int = 3600  # V.B.1: training presentations (900 s at T = 250 ms)
    kernels: tuple[str, str] = ("RS", "FS")  # Table 1: (excitatory, inhibitory) kernel
    stdp: STDPConfig = field(default_factory=STDPConfig)

    def __post_init__(self) -> None:
        for name, low in (("n_exc", 0), ("n_inh", 0), ("n_synapses", 0), ("max_delay_ms", 1),
                          ("t_ms", 1), ("n_presentations", 1)):
            value = getattr(self, name)
            if not is_int(value, low=low):
                raise ConfigError(f"SNNConfig.{name} must be an integer >= {low}, got {value!r}")
        if self.n_exc + self.n_inh < 1:
            raise ConfigError("SNNConfig.n_exc + n_inh must be >= 1, got 0 neurons")
        if self.n_synapses > self.n_exc + self.n_inh - 1:
            raise ConfigError(
                f"SNNConfig.n_synapses={self.n_synapses} exceeds the {self.n_exc + self.n_inh - 1}"
                " distinct non-self targets")
        if self.n_inh > 0 and self.n_synapses > self.n_exc:
            raise ConfigError(
                f"SNNConfig.n_synapses={self.n_synapses} exceeds n_exc={self.n_exc}: inhibitory"
                " neurons project to distinct excitatory targets only")
        for name in ("w_exc", "w_inh", "w_max", "i_stim", "v_peak"):
            value = getattr(self, name)
            if not (is_real(value) and abs(value) <= FLOAT32_MAX):
                raise ConfigError(f"SNNConfig.{name} must be a finite number (within float32, "
                                  f"which the kernels use), got {value!r}")
        if not self.i_stim > 0:
            raise ConfigError(f"SNNConfig.i_stim must be > 0, got {self.i_stim!r}")
        if not self.w_max > 0:
            raise ConfigError(f"SNNConfig.w_max must be > 0, got {self.w_max!r}")
        if not 0 <= self.w_exc <= self.w_max:
            raise ConfigError(
                f"SNNConfig.w_exc must be in [0, w_max={self.w_max}], got {self.w_exc!r}")
        if not self.w_inh <= 0:
            raise ConfigError(f"SNNConfig.w_inh must be <= 0, got {self.w_inh!r}")
        if not (isinstance(self.kernels, tuple) and len(self.kernels) == 2):
            raise ConfigError(
                f"SNNConfig.kernels must be an (excitatory, inhibitory) pair, got {self.kernels!r}")
        exc, inh = self.kernels
        if exc not in EXCITATORY_KERNELS:
            raise ConfigError(f"SNNConfig.kernels[0]: unknown excitatory kernel {exc!r}; "
                             f"expected one of {EXCITATORY_KERNELS}")
        if inh not in INHIBITORY_KERNELS:
            raise ConfigError(f"SNNConfig.kernels[1]: unknown inhibitory kernel {inh!r}; "
                             f"expected one of {INHIBITORY_KERNELS}")
        resets = max(KERNELS[exc][2], KERNELS[inh][2])
        if not self.v_peak > resets:  # else a neuron is past its cut-off again right after reset
            raise ConfigError(f"SNNConfig.v_peak must be above the kernels' reset potential c "
                              f"({resets:g} mV), got {self.v_peak!r}")
        if not isinstance(self.stdp, STDPConfig):
            raise ConfigError(
                f"SNNConfig.stdp must be an STDPConfig, got {type(self.stdp).__name__}")
        plain_numbers(self, ("w_exc", "w_inh", "w_max", "i_stim", "v_peak"),
                       ("n_exc", "n_inh", "n_synapses", "max_delay_ms", "t_ms", "n_presentations"))

    @property
    def n_neurons(self) -> int:
        return self.n_exc + self.n_inh

    def to_dict(self) -> dict:
        out = asdict(self)
        out["kernels"] = list(self.kernels)
        return out

    @classmethod
    def from_dict(cls, data: dict) -> SNNConfig:
        """Inverse of :meth:`to_dict`; unknown or missing keys raise ValueError."""
        if not isinstance(data, dict):
            raise ConfigError(f"SNNConfig: expected a JSON object, got {type(data).__name__}")
        data = dict(data)
        try:
            stdp = STDPConfig(**data.pop("stdp", {}))
            kernels = tuple(data.pop("kernels", cls.kernels))
            return cls(**data, kernels=kernels, stdp=stdp)
        except TypeError as exc:  # unknown field names
            raise ConfigError(f"SNNConfig: {exc}") from None


def validate_stimulus(stimulus: np.ndarray, n_neurons: int, t_ms: int,
                      where: str = "stimulus") -> np.ndarray:
    """Check one input and return it as int32 ``(K, 2)`` rows of (time_ms, neuron), sorted by
    time. Raises ValueError naming ``where`` and the first offending row."""
    arr = np.asarray(stimulus)
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise InputError(f"{where}: expected shape (K, 2) of (time_ms, neuron), got {arr.shape}")
    if arr.dtype.kind == "f":
        bad = ~np.isfinite(arr)
        if bad.any():
            row = int(np.argwhere(bad)[0, 0])
            raise InputError(f"{where}: row {row} is not finite: {arr[row].tolist()}")
        frac = arr != np.round(arr)
        if frac.any():
            row = int(np.argwhere(frac)[0, 0])
            raise InputError(f"{where}: row {row} has a non-integer time or neuron: "
                             f"{arr[row].tolist()} (times are whole 1 ms steps)")
        raise InputError(f"{where}: expected an integer dtype, got {arr.dtype}; times are whole "
                         "ms steps, neurons are indices")
    if arr.dtype.kind not in "iu":
        raise InputError(f"{where}: expected an integer dtype, got {arr.dtype}")
    times = arr[:, 0].astype(np.int64)
    neurons = arr[:, 1].astype(np.int64)
    bad_t = (times < 0) | (times >= t_ms)
    if bad_t.any():
        row = int(np.argmax(bad_t))
        raise InputError(f"{where}: row {row} time {times[row]} ms outside [0, {t_ms})")
    bad_n = (neurons < 0) | (neurons >= n_neurons)
    if bad_n.any():
        row = int(np.argmax(bad_n))
        raise InputError(f"{where}: row {row} neuron {neurons[row]} outside [0, {n_neurons})")
    order = np.argsort(times, kind="stable")
    return np.stack([times[order], neurons[order]], axis=1).astype(np.int32)


def _pack_stimuli(stimuli: Sequence[np.ndarray], n_neurons: int, t_ms: int):
    if isinstance(stimuli, np.ndarray) and stimuli.ndim == 2:
        raise InputError("stimuli: expected a sequence of (K, 2) inputs, got a single array; "
                         "wrap it in a list")
    if len(stimuli) == 0:
        raise InputError("stimuli: expected at least one input, got none")
    arrays = [np.asarray(s) for s in stimuli]
    for i, arr in enumerate(arrays):  # cheap checks here; the values are checked all at once
        if arr.ndim != 2 or arr.shape[-1] != 2 or arr.dtype.kind not in "iu":
            validate_stimulus(arr, n_neurons, t_ms, where=f"stimuli[{i}]")  # raises
    lengths = np.array([len(a) for a in arrays], np.int64)
    ptr = np.zeros(len(arrays) + 1, np.int64)
    ptr[1:] = np.cumsum(lengths)
    events = np.concatenate(arrays).astype(np.int64) if ptr[-1] else np.zeros((0, 2), np.int64)
    times, neurons = events[:, 0], events[:, 1]
    bad = (times < 0) | (times >= t_ms) | (neurons < 0) | (neurons >= n_neurons)
    if bad.any():
        i = int(np.searchsorted(ptr, np.argmax(bad), side="right") - 1)
        validate_stimulus(arrays[i], n_neurons, t_ms, where=f"stimuli[{i}]")  # raises
    owner = np.repeat(np.arange(len(arrays), dtype=np.int64), lengths)
    order = np.argsort(owner * t_ms + times, kind="stable")  # by input, then time
    return (ptr, np.ascontiguousarray(times[order], np.int32),
            np.ascontiguousarray(neurons[order], np.int32))


def presentation_order(n_inputs: int, n_presentations: int,
                       rng: np.random.Generator) -> np.ndarray:
    """Random repeated order: consecutive random permutations of the inputs, cut at
    ``n_presentations``, so every input is shown equally often (within one)."""
    n_rounds = -(-n_presentations // n_inputs)
    keys = rng.random((n_rounds, n_inputs))
    return np.argsort(keys, axis=1).reshape(-1)[:n_presentations].astype(np.int64)


@dataclass(frozen=True)
class SpikeBatch:
    """Spikes of a batch of inputs, CSR: input ``k`` owns
    ``times/neurons[offsets[k]:offsets[k + 1]]``, sorted by time (ms, registration step
    relative to the input's start), then neuron."""

    offsets: np.ndarray  # (B + 1,) int64
    times: np.ndarray  # (n,) int32, ms
    neurons: np.ndarray  # (n,) int32
    n_neurons: int
    t_ms: int

    def __len__(self) -> int:
        return len(self.offsets) - 1

    def _check(self, i: int) -> int:
        if not is_int(i, low=-len(self), high=len(self) - 1):
            raise InputError(f"SpikeBatch: input index {i!r} outside [0, {len(self)})")
        return int(i) % len(self)

    def spikes(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        """``(times_ms, neurons)`` of input ``i``."""
        i = self._check(i)
        lo, hi = self.offsets[i], self.offsets[i + 1]
        return self.times[lo:hi], self.neurons[lo:hi]

    def counts(self) -> np.ndarray:
        """Number of spikes of each input, ``(B,)``."""
        return np.diff(self.offsets)

    def firing_map(self, i: int) -> np.ndarray:
        """Paper eq. (7): ``(N, T)`` bool, ``[n, t]`` true iff neuron ``n`` spiked at step ``t``."""
        times, neurons = self.spikes(i)
        out = np.zeros((self.n_neurons, self.t_ms), bool)
        out[neurons, times] = True
        return out

    def firing_maps(self) -> np.ndarray:
        """All firing maps, ``(B, N, T)`` bool."""
        out = np.zeros((len(self), self.n_neurons, self.t_ms), bool)
        batch = np.repeat(np.arange(len(self)), self.counts())
        out[batch, self.neurons, self.times] = True
        return out

    def counts_per_ms(self, i: int) -> np.ndarray:
        """Population spike count at each step of input ``i``, ``(T,)`` int64."""
        times, _ = self.spikes(i)
        return np.bincount(times, minlength=self.t_ms).astype(np.int64)


@dataclass(frozen=True)
class TrainingLog:
    """What :meth:`SpikingNetwork.train` measured. ``weight_change_norm[k]`` is the 2-norm of
    the weight change between snapshot ``k - 1`` (the initial weights for ``k = 0``) and
    snapshot ``k``, taken at ``times_s[k]`` seconds of simulated time."""

    times_s: np.ndarray
    weight_change_norm: np.ndarray
    order: np.ndarray  # input index shown at each presentation
    n_spikes: int  # spikes of all neurons over the whole run
    spikes: SpikeBatch | None = None  # per presentation, when requested


class SpikingNetwork:
    """Izhikevich network of paper section IV.B: ``n_exc`` excitatory then ``n_inh`` inhibitory
    neurons, each with ``n_synapses`` outgoing synapses ``(post, delays, weights)`` of shape
    ``(N, S)``. Build with :meth:`build`, learn with :meth:`train`, run with :meth:`simulate`.
    """

    def __init__(self, config: SNNConfig, post: np.ndarray, delays: np.ndarray,
                 weights: np.ndarray, seed: int | None = None) -> None:
        if not isinstance(config, SNNConfig):
            raise InputError(
                f"SpikingNetwork: config must be an SNNConfig, got {type(config).__name__}")
        self.config = config
        self.seed = seed
        n, s = config.n_neurons, config.n_synapses
        post = self._check_array("post", post, (n, s), "iu")
        delays = self._check_array("delays", delays, (n, s), "iu")
        # ranges on the given integers: a cast to int32 first would wrap 2**32 + k into k
        if post.size and (post.min() < 0 or post.max() >= n):
            raise InputError(f"SpikingNetwork.post: target indices must lie in [0, {n})")
        if delays.size and (delays.min() < 1 or delays.max() > config.max_delay_ms):
            raise InputError(
                f"SpikingNetwork.delays: must be whole ms in [1, {config.max_delay_ms}]")
        self.post, self.delays = post.astype(np.int32), delays.astype(np.int32)
        # a copy: training changes the weights in place, never the caller's array
        self.weights = np.array(self._check_array("weights", weights, (n, s), "iuf"),
                                dtype=np.float32, order="C")
        self._validate_connectivity()
        a, b, c, d = (np.empty(n, np.float32) for _ in range(4))
        for lo, hi, name in ((0, config.n_exc, config.kernels[0]),
                             (config.n_exc, n, config.kernels[1])):
            a[lo:hi], b[lo:hi], c[lo:hi], d[lo:hi] = KERNELS[name]
        self._abcd = (a, b, c, d)
        self._incoming = None  # incoming-synapse tables, built on first use

    @staticmethod
    def _check_array(name: str, arr, shape: tuple[int, int], kinds: str) -> np.ndarray:
        arr = np.asarray(arr)
        if arr.shape != shape:
            raise InputError(f"SpikingNetwork.{name}: expected shape {shape}, got {arr.shape}")
        if arr.dtype.kind not in kinds:
            raise InputError(f"SpikingNetwork.{name}: unexpected dtype {arr.dtype}")
        return arr

    def _validate_connectivity(self) -> None:
        cfg = self.config
        n = cfg.n_neurons
        post, w = self.post, self.weights
        if (post == np.arange(n)[:, None]).any():
            raise InputError("SpikingNetwork.post: self-synapses are not allowed")
        if post.size and (np.diff(np.sort(post, axis=1), axis=1) == 0).any():
            raise InputError("SpikingNetwork.post: each neuron's targets must be distinct")
        if (post[cfg.n_exc:] >= cfg.n_exc).any():
            raise InputError("SpikingNetwork.post: inhibitory neurons must target excitatory ones")
        if not np.isfinite(w).all():
            raise InputError("SpikingNetwork.weights: must be finite")
        w_exc = w[: cfg.n_exc]
        if w_exc.size and (w_exc.min() < 0 or w_exc.max() > cfg.w_max):
            raise InputError(f"SpikingNetwork.weights: excitatory weights must lie in "
                             f"[0, {cfg.w_max}]")
        if (w[cfg.n_exc:] > 0).any():
            raise InputError("SpikingNetwork.weights: inhibitory weights must be <= 0")

    @classmethod
    def build(cls, config: SNNConfig = SNNConfig(), seed: int = 0) -> SpikingNetwork:
        """Draw the connectivity of paper IV.B from ``seed``: distinct uniform targets without
        self-synapses (inhibitory neurons: excitatory targets only), delays uniform in
        ``[1, max_delay_ms]``, weights ``w_exc`` / ``w_inh``."""
        if not isinstance(config, SNNConfig):
            raise InputError(f"build: config must be an SNNConfig, got {type(config).__name__}")
        if not is_int(seed, low=0):
            raise InputError(f"build: seed must be an integer >= 0, got {seed!r}")
        rng = np.random.default_rng(int(seed))
        n, s, n_exc = config.n_neurons, config.n_synapses, config.n_exc
        # the s smallest of i.i.d. keys is a uniform draw of s distinct targets
        keys = rng.random((n, n))
        keys[np.arange(n), np.arange(n)] = np.inf
        keys[n_exc:, n_exc:] = np.inf
        post = np.sort(np.argpartition(keys, s - 1, axis=1)[:, :s] if s else
                       np.zeros((n, 0), np.int64), axis=1)
        delays = rng.integers(1, config.max_delay_ms + 1, size=(n, s))
        weights = np.full((n, s), config.w_exc, np.float32)
        weights[n_exc:] = config.w_inh
        return cls(config, post, delays, weights, seed=int(seed))

    @property
    def n_neurons(self) -> int:
        return self.config.n_neurons

    @property
    def n_exc(self) -> int:
        return self.config.n_exc

    def neuron_parameters(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Per-neuron ``(a, b, c, d)`` of Table 1 (float32 copies), excitatory rows first."""
        return tuple(x.copy() for x in self._abcd)

    def initial_state(self) -> tuple[np.ndarray, np.ndarray]:
        """``(v, u)`` every run starts from: ``v = -65`` mV, ``u = b * v`` (float32)."""
        v = np.full(self.n_neurons, V_INIT_MV, np.float32)
        return v, self._abcd[1] * v

    def kernel_arrays(self) -> tuple[np.ndarray, ...]:
        """What the numba kernels (:mod:`ttsnet.snn_kernels`) read of the network: flat
        ``post``, ``delays``, ``weights`` (views: do not write to them) and the incoming-synapse
        tables ``in_ptr, in_syn, in_pre, in_delay`` (computed once: connectivity and delays
        never change after construction)."""
        if self._incoming is None:
            self._incoming = K.incoming_tables(self.post, self.delays, self.n_exc)
        return (self.post.reshape(-1), self.delays.reshape(-1), self.weights.reshape(-1),
                *self._incoming)

    def simulate(self, stimuli: Sequence[np.ndarray], t_ms: int | None = None) -> SpikeBatch:
        """Frozen-weight run of each input for ``t_ms`` (default ``config.t_ms``) ms, every input
        from :meth:`initial_state`, the whole batch in one parallel numba call."""
        t_ms = self.config.t_ms if t_ms is None else t_ms
        if not is_int(t_ms, low=1):
            raise InputError(f"simulate: t_ms must be an integer >= 1 ms, got {t_ms!r}")
        t_ms = int(t_ms)
        ptr, ev_t, ev_n = _pack_stimuli(stimuli, self.n_neurons, t_ms)
        v0, u0 = self.initial_state()
        tables = self.kernel_arrays()
        cap = self.n_neurons * t_ms  # a neuron spikes at most once a step
        n_in = len(ptr) - 1
        # the record buffers are virtual memory, touched only where spikes land; a kernel
        # call's buffers are bounded to 512 MiB of address space
        chunk = max(1, min(n_in, (1 << 26) // cap))
        counts = np.zeros(n_in, np.int64)
        parts = []
        threads = numba.get_num_threads()
        if n_in < SERIAL_BELOW:
            # waking the thread pool costs more than a few inputs take (tens of ms when the
            # cores are busy): a streaming predictor simulates one input at a time
            numba.set_num_threads(1)
        try:
            for lo in range(0, n_in, chunk):
                hi = min(n_in, lo + chunk)
                counts[lo:hi], rec_start, rec_t, rec_n = K.simulate_batch(
                    v0, u0, *self._abcd, *tables, self.n_exc, self.config.max_delay_ms,
                    ptr[lo:hi + 1], ev_t, ev_n, t_ms, np.float32(self.config.i_stim),
                    np.float32(self.config.v_peak), 4 * numba.get_num_threads())
                parts.append((lo, hi, rec_t, rec_n, rec_start))
        finally:
            numba.set_num_threads(threads)
        offsets = np.zeros(n_in + 1, np.int64)
        offsets[1:] = np.cumsum(counts)
        times = np.empty(offsets[-1], np.int32)
        neurons = np.empty(offsets[-1], np.int32)
        for lo, hi, rec_t, rec_n, rec_start in parts:
            K.compact(rec_t, rec_n, rec_start, counts[lo:hi], times, neurons, offsets[lo:hi])
        return SpikeBatch(offsets, times, neurons, self.n_neurons, t_ms)

    def train(self, stimuli: Sequence[np.ndarray], n_presentations: int | None = None,
              seed: int | None = None, snapshot_every: int = 4,
              record_spikes: bool = False) -> TrainingLog:
        """Plastic simulation (paper V.B.1): inputs shown in random repeated order
        (:func:`presentation_order`, drawn from ``seed``, default the network's seed), each for
        ``config.t_ms`` ms, as one continuous run from :meth:`initial_state`. ``weights`` are
        updated in place. A snapshot is taken every ``snapshot_every`` presentations (default
        4 = 1 s at T = 250 ms). ``record_spikes`` keeps every presentation's spikes (memory
        grows with ``n_presentations * N * T``; meant for short runs)."""
        cfg = self.config
        n_pres = cfg.n_presentations if n_presentations is None else n_presentations
        for name, value in (("n_presentations", n_pres), ("snapshot_every", snapshot_every)):
            if not is_int(value, low=1):
                raise InputError(f"train: {name} must be an integer >= 1, got {value!r}")
        n_pres = int(n_pres)
        seed = (self.seed or 0) if seed is None else seed
        if not is_int(seed, low=0):
            raise InputError(f"train: seed must be an integer >= 0, got {seed!r}")
        ptr, ev_t, ev_n = _pack_stimuli(stimuli, self.n_neurons, cfg.t_ms)
        order = presentation_order(len(ptr) - 1, n_pres, np.random.default_rng([int(seed), 1]))
        v0, u0 = self.initial_state()
        tables = self.kernel_arrays()
        st = cfg.stdp
        stdp = np.zeros(7, np.float32)
        stdp[K.P_A_PLUS] = st.a_plus
        stdp[K.P_A_MINUS] = st.a_minus
        stdp[K.P_DECAY_PLUS] = math.exp(-1.0 / st.tau_plus_ms)
        stdp[K.P_DECAY_MINUS] = math.exp(-1.0 / st.tau_minus_ms)
        stdp[K.P_W_MAX] = cfg.w_max
        stdp[K.P_REF_DRIFT] = st.ref_drift
        stdp[K.P_REF_SD_DECAY] = st.ref_sd_decay
        cap = n_pres * self.n_neurons * cfg.t_ms if record_spikes else 0
        rec_ptr = np.zeros(n_pres + 1, np.int64)
        rec_t = np.empty(cap, np.int32)
        rec_n = np.empty(cap, np.int32)
        norms, n_spikes = K.train_presentations(
            v0, u0, *self._abcd, *tables, self.n_exc, cfg.max_delay_ms, ptr, ev_t, ev_n, order,
            cfg.t_ms, np.float32(cfg.i_stim), np.float32(cfg.v_peak),
            K.RULE_PAIR if st.rule == "pair" else K.RULE_REFERENCE, st.ref_period_ms, stdp,
            int(snapshot_every), bool(record_spikes), rec_ptr, rec_t, rec_n)
        self.weights = tables[2].reshape(self.weights.shape)  # the same memory when contiguous
        spikes = None
        if record_spikes:
            n_rec = rec_ptr[-1]
            spikes = SpikeBatch(rec_ptr, rec_t[:n_rec].copy(), rec_n[:n_rec].copy(),
                                self.n_neurons, cfg.t_ms)
        times_s = np.arange(1, len(norms) + 1) * (int(snapshot_every) * cfg.t_ms / 1000.0)
        return TrainingLog(times_s=times_s, weight_change_norm=norms, order=order,
                           n_spikes=int(n_spikes), spikes=spikes)

    def save(self, path: str | Path) -> Path:
        """Write ``.npz`` with arrays ``post``, ``delays``, ``weights`` and a JSON string
        ``meta`` (format version, config, seed). No pickle."""
        path = Path(path)
        meta = {"format": "ttsnet.SpikingNetwork", "version": FORMAT_VERSION,
                "config": self.config.to_dict(), "seed": self.seed}
        with open(path, "wb") as fh:  # keeps the exact file name (np.savez would add .npz)
            np.savez(fh, post=self.post, delays=self.delays, weights=self.weights,
                     meta=np.array(json.dumps(meta)))
        return path

    @classmethod
    def load(cls, path: str | Path) -> SpikingNetwork:
        """Read a file written by :meth:`save`; every array and field is validated."""
        path = Path(path)
        arrays = read_npz(path, ("post", "delays", "weights", "meta"))
        try:
            meta = json.loads(str(arrays["meta"]))
        except json.JSONDecodeError as exc:
            raise InputError(f"{path}: meta is not valid JSON ({exc})") from None
        if not isinstance(meta, dict):
            raise InputError(f"{path}: meta must be a JSON object, got {type(meta).__name__}")
        if meta.get("format") != "ttsnet.SpikingNetwork" or meta.get("version") != FORMAT_VERSION:
            raise InputError(f"{path}: unsupported format {meta.get('format')!r} "
                             f"version {meta.get('version')!r}")
        if meta.get("seed") is not None and not is_int(meta["seed"], low=0):
            raise InputError(f"{path}: meta seed must be an integer >= 0 (or null), got "
                             f"{meta['seed']!r}")
        try:
            config = SNNConfig.from_dict(meta["config"])
            return cls(config, arrays["post"], arrays["delays"], arrays["weights"],
                       seed=meta.get("seed"))
        except (KeyError, ValueError) as exc:
            raise InputError(f"{path}: {exc}") from None
