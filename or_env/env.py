"""``ornurse/ScrubNurse-v0``: the robotic scrub nurse in the operating room, as a Gymnasium env.

One episode is one trial of a surgeon: of the synthetic surgeon (:mod:`or_env.surgeon`), or of
a corpus directory in the ``ttsnet.corpus`` layout. One step is one cue frame, ``dt`` = 1 / 20 s
= 50 ms, with ``frame_skip`` physics steps of 2 ms inside (both derived from the model's timestep
and ``or_env.channels.RATE_HZ``; a corpus at another rate is rejected). The surgeon's timeline
rules (requests, waiting, refusals) are those of :mod:`or_env.timeline`; the arm's motion is
:mod:`controllers.handover`'s state machine. See docs/ENVIRONMENT.md for the full description.

Actions, ``Discrete(FETCH0 + 3 K)`` for the K instrument kinds in ``env.instruments``
(``controllers.actions``):
    0 noop: carry on with the current command;
    1 cancel: put a held instrument back into its slot, then go home;
    2 prepare: pre-position above the middle of the tray and wait there (only an arm that is
      empty-handed with no job moves; otherwise ignored, with ``info["ignored"]`` saying why);
    3 ask "which one?": the ready surgeon says the instrument's name, heard through ``heard``
      ``SpeechConfig.answer_delay_s + latency_s`` later (:mod:`or_env.speech`); a surgeon asking
      for nothing does not answer;
    4 present: hand the staged instrument over (at once from the staging pose, or on arrival
      there); ignored with nothing held or being fetched;
    FETCH0 + j fetch ``instruments[j]`` and present it at the surgeon's hand, handle first. While busy:
      the same kind again presents it if staged and otherwise changes nothing; another kind
      re-plans to that slot when the arm is empty-handed, and puts the held instrument back first
      when it holds one. A kind with no instrument left on the tray is ignored (``info["ignored"]``);
    FETCH0 + K + j stage ``instruments[j]``: fetch it and hold it at the staging pose near the
      handover point, out of the surgeon's way (phase ``staged``), until a present;
    FETCH0 + 2K + j park ``instruments[j]``: set it down on a free spot of the spare tray beside
      the handover point (the held one, else one from the Mayo tray), then go home; ignored when
      no spot is free (``info["ignored"]``). An instrument put down on the way to another one
      goes to whichever of its slot and a free spare spot is on the shorter path (the cheap
      swap); every fetch takes the instrument of that kind nearest to the arm.
Observation (``Dict``), nothing from the ground truth:
    cues (W x M float32): the latest W cue frames as the sensors gave them, oldest first, with
      dropouts (NaN) and the frames before the trial's start set to 0 (values clipped to each
      channel's documented range widened to include 0; the synthetic surgeon never leaves it);
    dropout (W x M int8, MultiBinary): 1 where ``cues`` holds no measurement;
    delivered (K int64): instruments of each kind the surgeon has taken so far;
    last_delivered (3, MultiDiscrete K + 1): kind ids (1..K, 0 = none) of the last three taken,
      oldest first (the trigram next-instrument models use);
    qpos, qvel (6 float32): the arm's joint angles (rad) and speeds (rad/s, clipped to twice the
      data-sheet limit);
    phase (Discrete): the arm's motion phase (``controllers.handover.PHASE_NAMES``);
    target (Discrete K + 1): the kind being fetched or presented (0 = none);
    held (Discrete K + 1): the kind on the magnet (0 = none);
    in_hand (Discrete K + 1): the kind in the surgeon's hand (0 = none);
    tray (K int64): instruments of each kind resting on a tray (the Mayo tray or a spare spot);
    spare (S, MultiDiscrete K + 1): the kind id on each of the S spare spots (0 = free);
    heard (2 int64): the speech recogniser's output (:mod:`or_env.speech`), ``[kind id of the
      latest recognised name (0 = none yet), names recognised so far]``. A name is recognised
      only when the surgeon said one (or answered "which one?"), ``SpeechConfig.latency_s`` after
      the surgeon finished saying it, and is another kind's with ``confusion_rate``; names of
      requests already served are dropped, so a new count always names the request being served;
    hand_out (Discrete 2): 1 while the surgeon's open hand is held out inside the handover box
      (``EnvConfig.handover_low`` .. ``handover_high``), as the robot's camera sees it: the gesture
      a policy reads as "I am waiting for something" when no name came.
Reward per step: minus the surgeon's idle seconds in that step (``dt`` while waiting) minus
``EnvConfig.wrong_delivery_penalty`` for a wrong delivery (once per request); the two terms are
in ``info["reward_terms"]``.
``info["oracle"]`` holds ground truth for oracle policies and benchmarks only (never for a
policy under evaluation): the current frame's event label, the requested instrument, whether
the surgeon is waiting, and the frames until the next request starts.
"""

from __future__ import annotations

import copy
import os
import sys
import time
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces

from controllers.actions import ASK, CANCEL, FETCH0, NOOP, PREPARE, PRESENT, n_actions  # noqa: F401 (re-exported)
from controllers.handover import PHASE_NAMES, WAITING_PHASES, HandoverConfig, HandoverController
from controllers.ik import ArmIK, IKConfig, UnreachableTargetError
from controllers.trajectory import UR5E_LIMITS, JointTrajectory, MotionScale
from controllers.weld import weld_attach, weld_detach
from or_env.channels import CHANNEL_NAMES, CHANNELS, RATE_HZ
from or_env.scene import HAND, Room, Tray, load_arm, load_room, room_point
from or_env.speech import SpeechConfig, SpeechRecogniser
from or_env.surgeon import SurgeonConfig, SyntheticSurgeon
from or_env.surgeon.config import MAX_PERIOD_FRAMES
from or_env.surgeon_figure import FigureConfig, SurgeonFigure
from or_env.timeline import SurgeonTimeline
from ttsnet.checks import config_parts, first_difference, is_int, is_real
from ttsnet.corpus import load_corpus
from ttsnet.errors import ConfigError, CorpusError, InputError

CAMERAS = ("overview", "nurse", "surgeon")
# MjData fields that mujoco's pickling leaves out (4.1: the sleeping-island counters); without
# them an unpickled env's next mj_step fails mujoco's own consistency check
_UNPICKLED_DATA = ("nbody_awake", "ntree_awake", "nv_awake", "solver_nnz")


@dataclass(frozen=True)
class EnvConfig:
    """Settings of the scrub-nurse environment (units in the comments)."""

    window: int = 20  # cue frames in an observation (1 s at 20 Hz)
    wrong_delivery_penalty: float = 2.0  # s of surgeon idle time one wrong delivery costs
    capture_radius: float = 0.15  # m, handle to palm for the surgeon to take it (HandoverSim)
    max_wait_s: float = 60.0  # a single wait longer than this truncates the episode
    waiting_chunk: int = 40  # waiting frames generated at a time
    trial_cache: int = 8  # synthetic trials kept in memory (about 1.2 MB each)
    # The presentation follows the sensed hand inside this box (m), else waits at nominal_hand.
    handover_low: tuple[float, float, float] = (0.34, -0.12, 1.18)
    handover_high: tuple[float, float, float] = (0.66, 0.10, 1.36)
    surgeon: SurgeonConfig = field(default_factory=SurgeonConfig)
    speech: SpeechConfig = field(default_factory=SpeechConfig)
    figure: FigureConfig = field(default_factory=FigureConfig)
    handover: HandoverConfig = field(default_factory=HandoverConfig)
    motion: MotionScale = field(default_factory=MotionScale)
    ik: IKConfig = field(default_factory=IKConfig)

    def __post_init__(self) -> None:
        # window and waiting_chunk size arrays (10**7 frames made a 2 GB observation space)
        for name, most in (("window", MAX_PERIOD_FRAMES), ("waiting_chunk", MAX_PERIOD_FRAMES),
                           ("trial_cache", None)):
            value = getattr(self, name)
            if not is_int(value, low=1, high=most):
                raise ConfigError(f"EnvConfig.{name} must be a positive integer"
                                  + (f" <= {most} frames (an hour at 20 Hz)" if most else "")
                                  + f", got {value!r}")
        for name, least, strict in (("wrong_delivery_penalty", 0.0, False),
                                    ("capture_radius", 0.0, True), ("max_wait_s", 0.0, True)):
            value = getattr(self, name)
            if not is_real(value) or value < least or (strict and value == least):
                raise ConfigError(f"EnvConfig.{name} must be a finite number "
                                  f"{'>' if strict else '>='} {least:g}, got {value!r}")
        for name in ("handover_low", "handover_high"):
            room_point(f"EnvConfig.{name}", getattr(self, name))
        if any(lo >= hi for lo, hi in zip(self.handover_low, self.handover_high)):
            raise ConfigError("EnvConfig.handover_low must lie below handover_high on every axis")
        config_parts(self, {"surgeon": SurgeonConfig, "speech": SpeechConfig, "figure": FigureConfig,
                            "handover": HandoverConfig, "motion": MotionScale, "ik": IKConfig})


# The process that made the first offscreen renderer: EGL's state does not survive fork(), and a
# renderer made in a child forked after that (Gymnasium's async vector envs fork by default)
# hung without an error
_RENDERED_IN: int | None = None


def _offscreen_renderer(model: mujoco.MjModel, height: int, width: int) -> mujoco.Renderer:
    """A ``mujoco.Renderer``, or a clear error where EGL would hang: in a process forked from one
    that had already rendered with EGL."""
    global _RENDERED_IN
    if _RENDERED_IN not in (None, os.getpid()) and os.environ.get("MUJOCO_GL") == "egl":
        raise RuntimeError("this process was forked from one that had already rendered with EGL "
                           f"(pid {_RENDERED_IN}), and EGL does not survive fork(): rendering here "
                           "would hang. Start the workers with forkserver or spawn, e.g. "
                           'gym.make_vec(..., vectorization_mode="async", '
                           'vector_kwargs={"context": "forkserver"})')
    renderer = mujoco.Renderer(model, height, width)
    _RENDERED_IN = os.getpid()
    return renderer


def _open_viewer(model: mujoco.MjModel, data: mujoco.MjData):
    """MuJoCo's passive viewer for ``render_mode="human"``, or a clear error where no display is
    there to show it (a headless machine, or MUJOCO_GL=egl/osmesa, which have no window)."""
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise RuntimeError("render_mode='human' needs a display, and neither DISPLAY nor WAYLAND_DISPLAY "
                           "is set; on a headless machine use render_mode='rgb_array' with MUJOCO_GL=egl")
    if os.environ.get("MUJOCO_GL", "glfw") in ("egl", "osmesa"):
        raise RuntimeError(f"render_mode='human' opens a window, which MUJOCO_GL={os.environ['MUJOCO_GL']} "
                           "cannot; unset MUJOCO_GL (glfw) for the viewer, or use render_mode='rgb_array'")
    import glfw

    # the viewer's own GLFW start-up ends the interpreter when it fails (a DISPLAY naming no X
    # server, say): start GLFW here first, where a failure can still be raised
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        started = glfw.init()
    if not started:
        why = "; ".join(str(w.message) for w in caught) or "no reason given"
        raise RuntimeError(f"render_mode='human' could not open a window: GLFW did not start ({why}); "
                           "check DISPLAY / WAYLAND_DISPLAY, or use render_mode='rgb_array' with MUJOCO_GL=egl")
    from mujoco import viewer  # needs a display; imported only for human rendering

    return viewer.launch_passive(model, data)


class ScrubNurseEnv(gym.Env):
    """The robotic scrub nurse (see the module docstring for spaces, rules and reward)."""

    # One render frame per step: the cue clock (or_env.channels.RATE_HZ) sets the frame rate.
    metadata = {"render_modes": ["rgb_array", "depth_array", "human"], "render_fps": int(round(RATE_HZ))}

    def __init__(self, render_mode: str | None = None, config: EnvConfig | None = None,
                 corpus: str | Path | None = None, width: int = 640, height: int = 480,
                 camera: str = "overview"):
        config = EnvConfig() if config is None else config
        if not isinstance(config, EnvConfig):
            raise InputError(f"config must be an EnvConfig, got {type(config).__name__}")
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise InputError(f"render_mode must be None or one of {self.metadata['render_modes']}, "
                             f"got {render_mode!r}")
        if camera not in CAMERAS:
            raise InputError(f"camera must be one of {CAMERAS}, got {camera!r}")
        for name, value in (("width", width), ("height", height)):
            if not is_int(value, low=1):
                raise InputError(f"{name} must be a positive integer (pixels), got {value!r}")
        width, height = int(width), int(height)
        self.config, self.render_mode = config, render_mode
        self.width, self.height, self.camera = width, height, camera
        self.model = load_room()
        # the offscreen framebuffer fits the requested frame (as Gymnasium's MuJoCo envs do)
        self.model.vis.global_.offwidth = max(self.model.vis.global_.offwidth, width)
        self.model.vis.global_.offheight = max(self.model.vis.global_.offheight, height)
        self.data = mujoco.MjData(self.model)
        # Gymnasium's MuJoCo vocabulary: frame_skip physics steps make one step of dt seconds, one
        # cue frame; both follow from the model's timestep and the cue clock, never set apart.
        self.rate_hz = RATE_HZ
        self.frame_skip = int(round(1.0 / (RATE_HZ * self.model.opt.timestep)))
        self.dt = float(self.model.opt.timestep * self.frame_skip)
        if self.frame_skip < 1 or abs(self.dt * RATE_HZ - 1.0) > 1e-9 \
                or self.metadata["render_fps"] != int(round(1.0 / self.dt)):
            raise ConfigError(f"the room model's timestep {self.model.opt.timestep} s does not "
                              f"divide the {RATE_HZ:g} Hz cue frame (1 / {RATE_HZ:g} s) into whole "
                              "physics steps")
        self.room = Room(self.model)
        self.tray = Tray(self.room)
        # Pre-positioning hovers above the slot nearest the middle of the tray.
        slots = np.array([item.slot_grip[0] for item in self.room.items])
        self._ready_item = self.room.items[int(np.argmin(np.linalg.norm(slots - slots.mean(0), axis=1)))]
        self.instruments: tuple[str, ...] = self.room.kinds
        self._kind_id = {k: i + 1 for i, k in enumerate(self.instruments)}
        self.speech = SpeechRecogniser(config.speech, self.instruments, RATE_HZ)
        self.controller = HandoverController(
            self.model, self.data, self.room.arm, ArmIK(load_arm(), "tcp", config.ik),
            JointTrajectory(UR5E_LIMITS, config.motion), config.handover,
            hand_site=self.room.surgeon.palm_site, guard=self.room.guard_geoms,
            spares=self.room.spares, items=self.room.items, shoulder=self.room.surgeon.shoulder)
        self._corpus = None if corpus is None else self._load_corpus(corpus)
        self._surgeon = SyntheticSurgeon(config.surgeon)
        # the cue channels of obs["cues"], in column order; fixed for the env's lifetime
        self.channels: tuple[str, ...] = tuple(self._corpus.channels if self._corpus
                                               else CHANNEL_NAMES)
        self.figure = SurgeonFigure(self.room, list(self.channels), config.figure)
        self._box = (np.asarray(config.handover_low), np.asarray(config.handover_high))
        self._nominal = np.asarray(config.figure.nominal_hand, dtype=float)
        try:  # the fixed goals, checked here rather than found out of reach at the first handover
            self.controller.check_reach(self._nominal)
        except UnreachableTargetError as err:
            raise ConfigError(f"FigureConfig.nominal_hand {tuple(config.figure.nominal_hand)} m is out "
                              "of the arm's reach for a handover (with HandoverConfig's stage_/poised_ "
                              f"distance and height and handover_clearance): {err}") from None

        k, w, m = len(self.instruments), config.window, len(self.channels)
        # Cue bounds: each known channel's documented range (or_env.channels), float32's range
        # for channels of a corpus this project does not know; observations are clipped to them.
        known = {c.name: (c.low, c.high) for c in CHANNELS}
        top = float(np.finfo(np.float32).max)
        # The ranges are widened to include 0, the fill value of a dropout.
        self._cue_low = np.array([min(known.get(c, (-top, top))[0], 0.0) for c in self.channels],
                                 np.float32)
        self._cue_high = np.array([max(known.get(c, (-top, top))[1], 0.0) for c in self.channels],
                                  np.float32)
        # Joint speeds are bounded at twice the data-sheet limit (only a collision could exceed it).
        self._qvel_bound = np.float32(2.0) * np.asarray(UR5E_LIMITS.velocity, np.float32)
        rng = self.room.joint_range.astype(np.float32)
        big = np.iinfo(np.int32).max
        self.action_space = spaces.Discrete(n_actions(k))
        self.observation_space = spaces.Dict({
            "cues": spaces.Box(np.tile(self._cue_low, (w, 1)), np.tile(self._cue_high, (w, 1)),
                               (w, m), np.float32),
            "dropout": spaces.MultiBinary((w, m)),
            "delivered": spaces.Box(0, big, (k,), np.int64),
            "last_delivered": spaces.MultiDiscrete([k + 1] * 3),
            "qpos": spaces.Box(rng[:, 0], rng[:, 1], (6,), np.float32),
            "qvel": spaces.Box(-self._qvel_bound, self._qvel_bound, (6,), np.float32),
            "phase": spaces.Discrete(len(PHASE_NAMES)),
            "target": spaces.Discrete(k + 1),
            "held": spaces.Discrete(k + 1),
            "in_hand": spaces.Discrete(k + 1),
            "tray": spaces.Box(0, len(self.room.items), (k,), np.int64),
            "spare": spaces.MultiDiscrete([k + 1] * len(self.room.spares)),
            "heard": spaces.Box(np.zeros(2, np.int64), np.array([k, big], np.int64), (2,), np.int64),
            "hand_out": spaces.Discrete(2),
        })
        self._renderer = None
        self._viewer = None
        self._timeline: SurgeonTimeline | None = None
        self._trials: dict = {}

    def __getstate__(self) -> dict:
        """For ``copy.deepcopy`` and ``pickle``: everything but the renderer and viewer (GL
        contexts do not copy; the copy makes its own on its first ``render``)."""
        state = self.__dict__.copy()
        state["_renderer"] = state["_viewer"] = None
        state["_data_counters"] = {name: np.copy(getattr(self.data, name))
                                   for name in _UNPICKLED_DATA}
        return state

    def __setstate__(self, state: dict) -> None:
        counters = state.pop("_data_counters")
        self.__dict__.update(state)
        for name, value in counters.items():
            setattr(self.data, name, value)

    # ------------------------------------------------------------------ episode set-up
    def _load_corpus(self, path):
        path = Path(path)
        if not path.is_dir():
            raise InputError(f"corpus {str(path)!r} is not a directory")
        corpus = load_corpus(path)
        if abs(float(corpus.rate_hz) - RATE_HZ) > 1e-9:
            raise CorpusError(f"corpus {str(path)!r} is sampled at {corpus.rate_hz:g} Hz (meta.json "
                              f"rate_hz), but the environment steps at the {RATE_HZ:g} Hz cue clock; "
                              "resample it to that rate")
        # what it requests must be on the tray; meta.json may list more (never requested)
        unnamed = [e for e in corpus.events if e.label == "give" and e.instrument is None]
        if unnamed:  # the corpus format allows it; the nurse cannot fetch an unknown instrument
            e = unnamed[0]
            raise InputError(f"corpus {str(path)!r}: {len(unnamed)} give event(s) name no instrument "
                             f"(the first: {e.subject}/{e.trial} frames [{e.start}, {e.end})); "
                             "the environment needs the instrument of every request")
        requested = {e.instrument for e in corpus.events if e.label == "give"}
        missing = sorted(requested - set(self.instruments))
        if missing:
            raise InputError(f"corpus {str(path)!r} requests instruments the tray lacks: {missing}; "
                             f"the tray has {list(self.instruments)}")
        if not corpus.recordings:
            raise InputError(f"corpus {str(path)!r} has no signals.csv: the environment replays "
                             "recorded cue streams")
        return corpus

    def _switch_corpus(self, path) -> None:
        """``reset(options={"corpus": path})``: replay ``path`` (None: the synthetic surgeon) from
        now on. The observation space is fixed at construction, so the cue channels must be the
        ones it was built for, names and order; nothing changes unless the new source is valid."""
        corpus = None if path is None else self._load_corpus(path)
        channels = list(corpus.channels) if corpus is not None else list(CHANNEL_NAMES)
        ours = list(self.channels)
        j = first_difference(channels, ours)
        if j is not None:
            source = f"corpus {str(path)!r}" if corpus is not None else "the synthetic surgeon"
            raise InputError(f"reset: {source} has {len(channels)} cue channels, channel {j} "
                             f"{channels[j] if j < len(channels) else None!r}; the observation "
                             f"space was built for {len(ours)}, channel {j} "
                             f"{ours[j] if j < len(ours) else None!r}: another channel layout "
                             f"needs another env (pass the corpus to the constructor)")
        self._corpus = corpus

    def _pick_trial(self, options: dict):
        unknown = set(options) - {"subject", "trial", "corpus"}
        if unknown:
            raise InputError(f"reset options: unknown keys {sorted(unknown)}; expected 'subject', "
                             "'trial', 'corpus'")
        if "corpus" in options:
            self._switch_corpus(options["corpus"])
        if self._corpus is not None:
            keys = sorted(self._corpus.recordings)
            subjects = sorted({s for s, _ in keys})
        else:
            subjects = self._surgeon.subject_ids
        subject = options.get("subject")
        if subject is None:
            subject = subjects[int(self.np_random.integers(len(subjects)))]
        elif subject not in subjects:
            raise InputError(f"reset: unknown subject {subject!r}; expected one of {subjects}")
        if self._corpus is not None:
            trials = sorted(t for s, t in keys if s == subject)
        else:
            trials = list(range(1, self.config.surgeon.n_trials + 1))
        trial = options.get("trial")
        if trial is None:
            trial = trials[int(self.np_random.integers(len(trials)))]
        elif not is_int(trial) or trial not in trials:
            raise InputError(f"reset: subject {subject!r} has no trial {trial!r}; it has {trials}")
        if self._corpus is None:
            recording, events, said = self._synthetic_trial(subject, trial)
            wait_rng = np.random.default_rng(self.np_random.integers(2**63))
            # partials of bound methods, not lambdas: a copied or pickled env gets its own
            source = partial(self._surgeon.waiting_frames, subject, rng=wait_rng)
        else:
            recording = self._corpus.recordings[(subject, trial)]
            events = [e for e in self._corpus.events if e.subject == subject and e.trial == trial]
            # A corpus does not say which names were spoken: each counts as said at its end.
            said = {e.start: e.length for e in events if e.label == "give"}
            source = partial(self._held_pose, recording.signals)
        return subject, int(trial), recording, events, source, said

    def _held_pose(self, signals: np.ndarray, n: int) -> np.ndarray:
        """``n`` frames of a corpus surgeon waiting. A recording has no waiting model: the
        surgeon holds the request's last frame (each channel's last measurement up to it, so a
        dropout at that frame does not last the whole wait), except for the right hand, which
        is open and held out at the nominal handover point (``SurgeonFigure.held_out``) as the
        synthetic surgeon's ``waiting_frames`` hold it, whatever the recording showed."""
        seen = signals[: self._timeline.request.end]
        valid = np.isfinite(seen)
        last = seen.shape[0] - 1 - np.argmax(valid[::-1], axis=0)
        frame = np.where(valid.any(axis=0), seen[last, np.arange(seen.shape[1])], np.nan)
        return np.repeat(self.figure.held_out(frame)[None], n, axis=0)

    def _synthetic_trial(self, subject: str, trial: int):
        """The synthetic surgeon's trial, from a small cache (generating one takes ~50 ms)."""
        key = (subject, trial)
        if key not in self._trials:
            if len(self._trials) >= self.config.trial_cache:
                self._trials.pop(next(iter(self._trials)))
            self._trials[key] = self._surgeon.trial_with_speech(subject, trial)
        return self._trials[key]

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if options is not None and not isinstance(options, Mapping):
            raise InputError(f"reset options must be a dict (keys 'subject', 'trial', 'corpus'), "
                             f"got {type(options).__name__} {options!r}")
        # a reset that fails leaves the env as it was: its corpus and its random stream
        before = self._corpus, copy.deepcopy((self._np_random, self._np_random_seed))
        try:
            super().reset(seed=seed)
            subject, trial, recording, events, source, said = self._pick_trial(
                dict(options or {}))
            for e in events:
                if e.label == "give" and e.instrument not in self._kind_id:
                    raise InputError(f"trial {subject}/{trial} requests {e.instrument!r}, which "
                                     f"the tray lacks ({list(self.instruments)})")
            timeline = SurgeonTimeline(recording.signals, events, source, RATE_HZ,
                                       self.config.waiting_chunk)
        except BaseException:
            self._corpus, (self._np_random, self._np_random_seed) = before
            raise
        self._timeline = timeline
        for r in self._timeline.requests:
            r.named = r.start in said
        # Drawn after every other use of the reset seed, so the recogniser changes nothing else.
        self.speech.reset(said, np.random.default_rng(self.np_random.integers(2**63)))
        self.subject, self.trial = subject, trial
        mujoco.mj_resetData(self.model, self.data)
        self.data.eq_active[:] = 0
        self.tray.reset()
        self._spare_key = None  # what obs["spare"] was last read for (see _spares)
        self.figure.reset()
        self.controller.reset(0.0)
        self.in_hand = None  # Item in the surgeon's hand
        self.delivered: list[str] = []
        self._ignored = None
        self._refusals, self._refused_item = 0, None  # presentations refused; the last one
        self._warnings0 = 0
        self._cues = np.zeros(self.observation_space["cues"].shape, np.float32)
        self._dropout = np.ones(self.observation_space["dropout"].shape, np.int8)
        self._show_frame()
        mujoco.mj_forward(self.model, self.data)
        self.controller.handover_target = self._nominal.copy()
        if self.render_mode == "human":
            self.render()
        info = self._info(completed=None)
        info["reward_terms"] = self._reward_terms(waiting=False, wrong=False)  # step's keys, zero
        return self._obs(), info

    # ------------------------------------------------------------------ stepping
    def _check_action(self, action) -> int:
        if type(action) is int:  # numpy would hold one beyond 64 bits as an object
            value = action
        else:
            a = np.asarray(action)
            if a.shape != () or not np.issubdtype(a.dtype, np.integer) \
                    or isinstance(action, bool):
                raise InputError(f"action must be one integer in [0, {self.action_space.n}) "
                                 f"(0 noop, 1 cancel, 2 prepare, 3 ask, 4 present, {FETCH0}+j "
                                 f"fetch, {FETCH0 + len(self.instruments)}+j stage and "
                                 f"{FETCH0 + 2 * len(self.instruments)}+j park instruments[j]), "
                                 f"got {action!r}")
            value = int(a)
        if not 0 <= value < self.action_space.n:
            raise InputError(f"action {value} out of range [0, {self.action_space.n}): 0 noop, "
                             f"1 cancel, 2 prepare, 3 ask, 4 present, {FETCH0}+j fetch and "
                             f"{FETCH0 + len(self.instruments)}+j stage, "
                             f"{FETCH0 + 2 * len(self.instruments)}+j park {list(self.instruments)}")
        return value

    def _apply(self, action: int, t: float) -> None:
        ctl = self.controller
        self._ignored = None
        if action == CANCEL:
            ctl.cancel(t)
        elif action == PREPARE:
            if not ctl.prepare(t, self._ready_item):
                self._ignored = "prepare needs an empty-handed arm with no job"
        elif action == ASK:
            # An unanswered question says so only by the silence that follows (nothing in info).
            tl = self._timeline
            self.speech.ask(tl.request, tl.ready, tl.step_index)
        elif action == PRESENT:
            if not ctl.present(t):
                self._ignored = "present needs an instrument held or being fetched"
        elif action >= FETCH0:
            # FETCH0 + j fetches kind j, FETCH0 + K + j stages it, FETCH0 + 2K + j parks it
            # (controllers.actions)
            mode, j = divmod(action - FETCH0, len(self.instruments))
            kind = self.instruments[j]
            current = ctl.held or ctl.job
            item = current if current is not None and current.kind == kind else self.tray.available(
                kind, self.data, self.data.site_xpos[self.room.arm.tcp_site])
            if item is None:
                self._ignored = f"no {kind} left on the tray"
            elif mode == 2:
                if not ctl.park(t, item):
                    self._ignored = f"park {kind}: no spare spot free, or it is being handed over"
            else:
                (ctl.fetch if mode == 0 else ctl.stage)(t, item)

    def _show_frame(self) -> np.ndarray:
        tl = self._timeline
        tl.mark_started()
        if tl.request_starts_now and self.in_hand is not None:  # done with the last one
            weld_detach(self.data, self.room.hand_welds[self.tray.index(self.in_hand)])
            self.tray.discard(self.data, self.in_hand)
            self.in_hand = None
        frame = tl.frame()
        self._cues[:-1], self._dropout[:-1] = self._cues[1:], self._dropout[1:]
        missing = ~np.isfinite(frame)
        self._cues[-1] = np.clip(np.where(missing, 0.0, frame), self._cue_low, self._cue_high)
        self._dropout[-1] = missing
        self.figure.pose(self.data, frame, tl.ready, holding=self.in_hand is not None)
        self.speech.update(tl.request, tl.step_index)
        return frame

    def _surgeon_takes(self) -> bool:
        """Hand the presented instrument over if the ready surgeon accepts it; refuse if wrong."""
        ctl, tl = self.controller, self._timeline
        item = ctl.presenting
        if item is None:
            self._refused_item = None  # the presentation is over: a new one may be refused
            return False
        if not tl.ready:
            return False
        if item.kind != tl.request.instrument:
            if self._refused_item is not item:  # a refusal the policy sees, per presentation
                self._refused_item = item
                self._refusals += 1
            return tl.refuse()
        palm = self.data.site_xpos[self.room.surgeon.palm_site]
        handle = self.data.xpos[item.body] + self.data.xmat[item.body].reshape(3, 3) @ item.handle_in_body
        if not self.figure.hand_open or np.linalg.norm(palm - handle) > self.config.capture_radius:
            return False
        if tl.deliver(item.kind):
            ctl.release(self.data.time)
            weld_attach(self.model, self.data, self.room.hand_welds[self.tray.index(item)])
            self.tray.set(item, HAND)
            self.in_hand = item
            self.delivered.append(item.kind)
        return False

    def step(self, action):
        if self._timeline is None:
            raise InputError("step called before reset")
        if self._timeline.done:
            raise InputError("step called after the episode ended; call reset")
        action = self._check_action(action)
        ctl, tl, cfg = self.controller, self._timeline, self.config
        self._apply(action, self.data.time)
        ctl.handover_target = self._handover_target()
        ctl.hand_out = self._hand_out()
        for _ in range(self.frame_skip):
            ctl.control(self.data.time)
            mujoco.mj_step(self.model, self.data)
        self.tray.sync_robot(ctl.held)
        n_requests_done = tl.current
        wrong = self._surgeon_takes()
        waiting = tl.waiting
        tl.advance(robot_idle=ctl.phase in WAITING_PHASES)
        completed = tl.requests[n_requests_done] if tl.current > n_requests_done else None
        terms = self._reward_terms(waiting, wrong)
        reward = terms["surgeon_idle"] + terms["wrong_delivery"]
        terminated = tl.done
        r = tl.request
        truncated = bool(r is not None and tl.waiting and r.idle_frames / RATE_HZ >= cfg.max_wait_s)
        if not terminated:
            self._show_frame()
        if self.render_mode == "human":
            self.render()
        info = self._info(completed)
        info["reward_terms"] = terms
        if terminated or truncated:
            info["episode_requests"] = tl.summary()
        return self._obs(), float(reward), bool(terminated), truncated, info

    def _reward_terms(self, waiting: bool, wrong: bool) -> dict[str, float]:
        """The reward's terms of one step: the surgeon's idle seconds while waiting, the wrong
        delivery penalty (both negative or zero)."""
        return {"surgeon_idle": -self.dt if waiting else 0.0,
                "wrong_delivery": -self.config.wrong_delivery_penalty if wrong else 0.0}

    def request_log(self) -> list[dict]:
        """Every request of the episode so far, served or not (``SurgeonTimeline.summary``)."""
        if self._timeline is None:
            raise InputError("request_log called before reset")
        return self._timeline.summary()

    # ------------------------------------------------------------------ observation, info
    def _id(self, item) -> int:
        return 0 if item is None else self._kind_id[item.kind]

    def _obs(self) -> dict:
        ctl, k = self.controller, len(self.instruments)
        delivered = np.zeros(k, np.int64)
        for kind in self.delivered:
            delivered[self._kind_id[kind] - 1] += 1
        last = [self._kind_id[x] for x in self.delivered[-3:]]
        q = self.data.qpos[self.room.arm.qpos_adr]
        return {
            "cues": self._cues.copy(),
            "dropout": self._dropout.copy(),
            "delivered": delivered,
            "last_delivered": np.array([0] * (3 - len(last)) + last, np.int64),
            "qpos": np.clip(q, *self.room.joint_range.T).astype(np.float32),
            "qvel": np.clip(self.data.qvel[self.room.arm.dof_adr], -self._qvel_bound,
                            self._qvel_bound).astype(np.float32),
            "phase": int(ctl.phase),
            "target": self._id(ctl.job),
            "held": self._id(ctl.held),
            "in_hand": self._id(self.in_hand),
            "tray": np.array([self.tray.count(kd) for kd in self.instruments], np.int64),
            "spare": self._spares(),
            "heard": self.speech.heard,
            "hand_out": int(self._hand_out()),
        }

    def _spares(self) -> np.ndarray:
        """obs["spare"]. An instrument lands on or leaves a spare spot only with a phase change
        of the arm or a change of where the tray's instruments are: read again only then."""
        key = (len(self.controller.log), tuple(self.tray.where))
        if key != self._spare_key:
            self._spare_key = key
            self._spare_obs = np.array([self._id(it) for it in self.tray.on_spares(self.data)], np.int64)
        return self._spare_obs.copy()

    def _handover_target(self) -> np.ndarray:
        """Where the handle goes: the palm inside the handover box, else the nominal point."""
        palm = self.data.site_xpos[self.room.surgeon.palm_site]
        lo, hi = self._box
        return palm.copy() if np.all((palm >= lo) & (palm <= hi)) else self._nominal.copy()

    def _hand_out(self) -> bool:
        """The surgeon's open hand is held out in the handover box (what the robot's camera sees)."""
        palm = self.data.site_xpos[self.room.surgeon.palm_site]
        lo, hi = self._box
        return bool(self.figure.hand_open and np.all((palm >= lo) & (palm <= hi)))

    def _info(self, completed) -> dict:
        tl = self._timeline
        r = tl.request
        warnings = int(self.data.warning.number.sum())
        label = "wait" if tl.waiting else "operating"
        if r is not None and not tl.waiting and r.start <= tl.t < r.end:
            label = "request"
        info = {
            "subject": self.subject,
            "trial": self.trial,
            "time_s": tl.step_index / RATE_HZ,
            "phase_name": PHASE_NAMES[self.controller.phase],
            "surgeon_idle_s": sum(q.idle_frames for q in tl.requests) / RATE_HZ,
            "robot_idle_s": sum(q.robot_idle_frames for q in tl.requests) / RATE_HZ,
            "wrong_deliveries": sum(q.wrong_deliveries for q in tl.requests),
            "refusals": self._refusals,
            "requests_done": tl.current,
            "requests_total": len(tl.requests),
            "questions": sum(q.questions for q in tl.requests) + self.speech.stray_questions,
            "robot_contacts": self.room.robot_contact_count(self.data),
            "mujoco_warnings": warnings,
            "ignored": self._ignored or "",
            "oracle": {
                "label": label,  # "operating", "request" (a give event's frame) or "wait"
                "requested": r.instrument if r is not None else "",
                "waiting": tl.waiting,
                "frames_to_next_request": 0 if r is None or tl.ready else r.start - tl.t,
            },
        }
        if completed is not None:
            info["request"] = completed.as_dict(RATE_HZ)
        return info

    # ------------------------------------------------------------------ rendering
    def render(self):
        """``rgb_array``: (H, W, 3) uint8; ``depth_array``: (H, W) float32 metres from the camera."""
        if self.render_mode is None:  # as Gymnasium's MuJoCo envs: a warning, not a silent None
            env_id = self.spec.id if self.spec is not None else "ornurse/ScrubNurse-v0"
            gym.logger.warn("You are calling render method without specifying any render mode. You can "
                            "specify the render_mode at initialization, "
                            f'e.g. gym.make("{env_id}", render_mode="rgb_array")')
            return None
        if self.render_mode in ("rgb_array", "depth_array"):
            if self._renderer is None:
                self._renderer = _offscreen_renderer(self.model, self.height, self.width)
                if self.render_mode == "depth_array":
                    self._renderer.enable_depth_rendering()
            self._renderer.update_scene(self.data, camera=self.camera)
            return self._renderer.render()
        if self.render_mode == "human":
            if self._viewer is None:
                self._viewer = _open_viewer(self.model, self.data)
                self._last_frame = time.perf_counter()
            self._viewer.sync()
            pause = 1.0 / self.metadata["render_fps"] - (time.perf_counter() - self._last_frame)
            if pause > 0:
                time.sleep(pause)
            self._last_frame = time.perf_counter()
        return None

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None
