"""The generator: :class:`SyntheticSurgeon` and the one default corpus, :func:`default_corpus`."""

from __future__ import annotations

import functools

import numpy as np

from or_env.channels import CHANNEL_NAMES, INSTRUMENTS, RATE_HZ
from or_env.procedure import sample_preferences, sample_requests
from or_env.surgeon.behaviour import Latents, behave
from or_env.surgeon.config import SurgeonConfig
from or_env.surgeon.difficulty import DIFFICULTIES
from or_env.surgeon.kernels import bumps
from or_env.surgeon.layout import lay_out
from or_env.surgeon.observe import observe
from or_env.surgeon.style import SubjectStyle, draw_style
from ttsnet.checks import is_int
from ttsnet.corpus import Corpus, Event, Recording
from ttsnet.errors import InputError


class SyntheticSurgeon:
    """Deterministic generator of the synthetic corpus (see :mod:`or_env.surgeon`)."""

    def __init__(self, config: SurgeonConfig = SurgeonConfig()):
        if not isinstance(config, SurgeonConfig):
            raise InputError(f"SyntheticSurgeon needs a SurgeonConfig, got {type(config).__name__}")
        self.config = config
        self.difficulty = DIFFICULTIES[config.difficulty]
        width = max(2, len(str(config.n_subjects)))
        self._ids = [f"S{i:0{width}d}" for i in range(1, config.n_subjects + 1)]
        self._styles: dict[str, tuple[SubjectStyle, object]] = {}

    # ------------------------------------------------------------------ public API
    @property
    def subject_ids(self) -> list[str]:
        """Subject ids ``S01``..``Snn`` in order."""
        return list(self._ids)

    @property
    def channels(self) -> list[str]:
        return list(CHANNEL_NAMES)

    @property
    def instruments(self) -> list[str]:
        return list(INSTRUMENTS)

    def style(self, subject: str) -> SubjectStyle:
        """The subject's style (deterministic from the seed and the subject)."""
        return self._subject(subject)[0]

    def trial(self, subject: str, trial: int) -> tuple[Recording, list[Event]]:
        """One trial's stream and its events (time order); depends only on seed, subject, trial.

        ``trial`` counts from 1; :meth:`corpus` uses trials 1..n_trials, later ones also work.
        """
        recording, events, _ = self.trial_with_speech(subject, trial)
        return recording, events

    def trial_with_speech(self, subject: str, trial: int) -> tuple[Recording, list[Event], dict[int, int]]:
        """:meth:`trial` and which requests the surgeon names aloud, and when.

        The third item maps the first frame of each give event whose instrument is said aloud
        to the frames after that first frame at which the name has been said (the utterance's
        end; it may lie past the event's end). Requests missing from it are not named.
        """
        rng, lay, lat, said = self._behaviour(subject, trial)
        signals = self._observe(rng, self._subject(subject)[0], lat, trial_variation=True)
        return Recording(subject, int(trial), signals), lay.events, said

    def latents(self, subject: str, trial: int) -> tuple[Latents, list[Event]]:
        """The behaviour behind :meth:`trial`'s stream, before any sensor sees it (noise-free,
        one value a frame for each latent of :class:`or_env.surgeon.behaviour.Latents`), and
        the trial's events. For analysis only: what the cues could tell at best."""
        _, lay, lat, _ = self._behaviour(subject, trial)
        return lat, lay.events

    def corpus(self) -> Corpus:
        """All subjects x trials 1..n_trials as a :class:`Corpus`."""
        events, recordings = [], {}
        for s in self._ids:
            for t in range(1, self.config.n_trials + 1):
                rec, evs = self.trial(s, t)
                recordings[(s, t)] = rec
                events.extend(evs)
        return Corpus(RATE_HZ, list(CHANNEL_NAMES), list(INSTRUMENTS), events, recordings)

    def waiting_frames(self, subject: str, n: int, rng: np.random.Generator) -> np.ndarray:
        """(n x 50) frames of the surgeon waiting, hand held out, for a requested instrument.

        Head turned to the nurse, arm extended and supinated, hand open, no hand work; the
        surgeon repeats the request now and then (``SurgeonConfig.waiting``, about every 2 s).
        Uses the subject's mean pose (no trial offset, no drift), so the first frame can differ
        slightly from the recording's.
        """
        if not is_int(n, low=0):
            raise InputError(f"waiting_frames: n must be a non-negative integer, got {n!r}")
        if not isinstance(rng, np.random.Generator):
            raise InputError("waiting_frames: rng must be a numpy.random.Generator")
        style, _ = self._subject(subject)
        n = int(n)
        if n == 0:
            return np.empty((0, len(CHANNEL_NAMES)))
        w, edge = self.config.waiting, self.config.cues.speech_edge
        ones = np.ones(n)
        repeats = np.arange(int(rng.uniform(*w.first_repeat)), n, int(rng.uniform(*w.repeat_every)))
        speech = bumps(n, repeats, edge, repeats + rng.uniform(*w.repeat_frames, repeats.size), edge, 1.0)
        lat = Latents(yaw=ones * style.yaw_amp, lift=ones, ext=ones, rot=ones, open=ones,
                      work=np.zeros(n), reach_other=np.zeros(n), own_speech=speech,
                      other_speech=np.zeros(n), request=ones)
        return self._observe(rng, style, lat, trial_variation=False)

    # ------------------------------------------------------------------ internals
    def _behaviour(self, subject: str, trial: int):
        """The trial's generator (positioned for the sensors), layout, latents and speech."""
        if not is_int(trial, low=1):
            raise InputError(f"trial must be an integer >= 1, got {trial!r}")
        cfg = self.config
        style, prefs = self._subject(subject)
        rng = np.random.default_rng([cfg.seed, self._ids.index(subject) + 1, int(trial), 1])
        requests = sample_requests(rng, prefs, cfg.grammar)
        lay = lay_out(rng, cfg.event_frames, cfg.operating_frames, cfg.handover_frames,
                      cfg.p_second_keep, cfg.keep_margin, subject, int(trial), requests)
        lat, said = behave(rng, style, self.difficulty, cfg.cues, cfg.distractors, lay, RATE_HZ)
        return rng, lay, lat, said

    def _observe(self, rng, style: SubjectStyle, lat: Latents, trial_variation: bool) -> np.ndarray:
        d = self.difficulty
        return observe(rng, self.config.sensors, style, lat, d.noise_scale, d.dropout_scale,
                       trial_variation, RATE_HZ)

    def _subject(self, subject: str):
        if subject not in self._ids:
            raise InputError(f"unknown subject {subject!r}; this surgeon has {self._ids[0]}.."
                             f"{self._ids[-1]}")
        if subject not in self._styles:
            rng = np.random.default_rng([self.config.seed, self._ids.index(subject) + 1, 0, 0])
            self._styles[subject] = (draw_style(rng, self.difficulty, self.config.style),
                                     sample_preferences(rng, self.config.grammar))
        return self._styles[subject]


@functools.lru_cache(maxsize=4)
def default_corpus(seed: int = 0) -> Corpus:
    """The default synthetic corpus (12 subjects x 5 trials, default difficulty) for ``seed``.

    Every experiment, benchmark and the demo take their corpus from here, so there is one
    definition of "the default corpus"; it is cached per process (the result is deterministic).
    Treat it as read-only.
    """
    return SyntheticSurgeon(SurgeonConfig(seed=seed)).corpus()
