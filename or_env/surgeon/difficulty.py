"""How clear the synthetic surgeon's cues are: the ``easy``, ``default`` and ``hard`` presets.

Calibrated in docs/CORPUS.md (python benchmarks/calibration.py).
"""

from __future__ import annotations

from dataclasses import dataclass

from ttsnet.checks import config_numbers


@dataclass(frozen=True)
class Difficulty:
    """How clear the cues are. Named presets: ``DIFFICULTIES``; calibrated in docs/CORPUS.md."""

    implicit_cue_prob: tuple[float, float]  # per-subject P(cue used in a request) ~ U(lo, hi)
    speech_prob: tuple[float, float]  # per-subject P(the instrument is named) ~ U(lo, hi)
    latency_scale: float  # multiplies cue latency means and spreads (frames)
    noise_scale: float  # multiplies every sensor noise level
    keep_distractor_prob: float  # P(a keep event contains a glance/talk/reach/pause)
    distractor_rate_per_min: float  # background glances + talk while operating
    amplitude_spread: float  # relative between-subject spread of cue amplitudes
    dropout_scale: float  # multiplies dropout run rates
    work_stop_prob: tuple[float, float]  # per-subject P(hand work pauses during a request)
    request_amplitude_sd: float  # log-normal spread of cue amplitudes between requests
    keep_second_distractor_prob: float  # P(a distracted keep event has a second distractor)
    verbal_only_prob: tuple[float, float]  # per-subject P(a request is only spoken, eyes down)

    def __post_init__(self) -> None:
        config_numbers(self, non_negative=("latency_scale", "noise_scale", "distractor_rate_per_min",
                                           "amplitude_spread", "dropout_scale"))


DIFFICULTIES: dict[str, Difficulty] = {
    "easy": Difficulty(implicit_cue_prob=(0.85, 1.0), speech_prob=(0.85, 1.0), latency_scale=0.7,
                       noise_scale=0.6, keep_distractor_prob=0.3, distractor_rate_per_min=2.0,
                       amplitude_spread=0.15, dropout_scale=0.5, work_stop_prob=(0.9, 1.0),
                       request_amplitude_sd=0.1, keep_second_distractor_prob=0.2,
                       verbal_only_prob=(0.0, 0.1)),
    "default": Difficulty(implicit_cue_prob=(0.45, 0.85), speech_prob=(0.5, 0.85),
                          latency_scale=1.0, noise_scale=1.0, keep_distractor_prob=0.9,
                          distractor_rate_per_min=4.0, amplitude_spread=0.3, dropout_scale=1.0,
                          work_stop_prob=(0.4, 0.8), request_amplitude_sd=0.35,
                          keep_second_distractor_prob=0.6, verbal_only_prob=(0.25, 0.5)),
    "hard": Difficulty(implicit_cue_prob=(0.3, 0.7), speech_prob=(0.35, 0.7), latency_scale=1.3,
                       noise_scale=1.5, keep_distractor_prob=0.95, distractor_rate_per_min=6.0,
                       amplitude_spread=0.45, dropout_scale=2.0, work_stop_prob=(0.2, 0.6),
                       request_amplitude_sd=0.5, keep_second_distractor_prob=0.7,
                       verbal_only_prob=(0.3, 0.6)),
}
