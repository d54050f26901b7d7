"""The Kinect v2 facing the surgeon: head pose, both hands and their states, the speech beam.

Kinect camera frame (``or_env.channels``): x to the surgeon's left, y up, z away from the camera,
metres; the nurse stands at the surgeon's right (-x), a head turn towards it is +yaw.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from or_env.channels import CHANNEL_NAMES, CHANNELS
from or_env.surgeon.behaviour import Latents
from or_env.surgeon.kernels import ar1
from or_env.surgeon.style import SubjectStyle
from ttsnet.checks import config_numbers
from ttsnet.errors import ConfigError

_CH = {name: i for i, name in enumerate(CHANNEL_NAMES)}


@dataclass(frozen=True)
class KinectConfig:
    """Body kinematics as the Kinect tracks it, and its noise (noise levels x ``noise_scale``)."""

    head_trial_sd: float = 0.04  # m, the head's position from trial to trial
    head_drift: float = 0.0015  # m per unit of the trial's random-walk drift
    head_noise: float = 0.004  # m, tracking noise of the head position
    head_noise_rho: float = 0.9  # its lag-one correlation
    head_shift_per_yaw: float = 0.04  # m per rad: turning right moves the head slightly right
    head_rise: float = 0.04  # m, the head lifts this much when looking up from the patient
    angle_noise_rho: float = 0.8  # lag-one correlation of the head angle noise
    yaw_noise: float = 0.03  # rad
    pitch_lift: float = 0.7  # share of the downward pitch undone when looking up
    pitch_noise: float = 0.03  # rad
    roll_per_yaw: float = 0.1  # rad per rad: the head rolls a little as it turns
    roll_noise: float = 0.02  # rad
    work_phase_y: float = 1.3  # rad, phase of the hand work's vertical motion
    work_z_share: float = 0.6  # depth amplitude of hand work (twice its rhythm), x work_amp
    right_hand_home: tuple[float, float, float] = (-0.2, -0.45, -0.35)  # m from the head
    left_hand_home: tuple[float, float, float] = (0.2, -0.45, -0.35)  # m from the head
    left_work_share: float = 0.5  # the left hand's share of the hand work motion
    reach_direction: tuple[float, float, float] = (-1.0, 0.35, -0.3)  # x reach: right, up, forward
    reposition: tuple[float, float, float] = (0.15, 0.2, -0.05)  # m: towards the far side, up
    hand_noise: float = 0.006  # m
    hand_noise_rho: float = 0.7
    flicker_prob: float = 0.08  # hand-state misclassifications per frame
    right_state_closed: float = 0.1  # hand-state value of a closed right hand ...
    right_state_open_gain: float = 0.8  # ... plus this when open
    left_state: float = 0.15  # the left hand stays closed on its instrument
    state_noise: float = 0.05
    other_speaker_angles: tuple[float, ...] = (-0.6, 0.5)  # rad, where the rest of the team stands
    other_angle_trial_sd: float = 0.05  # rad
    audio_floor: float = 0.08  # speech beam confidence with nobody speaking
    audio_floor_noise: float = 0.05
    audio_floor_rho: float = 0.6
    speech_steady: float = 0.85  # a speaker's confidence varies frame to frame from this share ...
    speech_jitter: float = 0.15  # ... up to this much more
    other_speech_conf: tuple[float, float] = (0.4, 0.8)  # the team's peak confidence, per trial
    beam_threshold: float = 0.25  # confidence the beam needs to lock onto a speaker
    ambient_beam: float = 0.3  # rad, the beam's wander with nobody speaking
    ambient_beam_rho: float = 0.95
    beam_noise: float = 0.02  # rad

    def __post_init__(self) -> None:
        # ranges=False: other_speaker_angles is a list of angles, not a (lo, hi) range
        config_numbers(self, ranges=False, non_negative=("speech_steady", "speech_jitter",
                                                         "ambient_beam", "audio_floor"))
        for name in ("right_hand_home", "left_hand_home", "reach_direction", "reposition"):
            if len(getattr(self, name)) != 3:  # a 1-vector broadcast silently onto x, y and z
                raise ConfigError(f"KinectConfig.{name} must be an (x, y, z) triple, got "
                                  f"{getattr(self, name)!r}")
        if not self.other_speaker_angles:
            raise ConfigError("KinectConfig.other_speaker_angles must name at least one angle")
        if not (len(self.other_speech_conf) == 2
                and 0.0 <= self.other_speech_conf[0] <= self.other_speech_conf[1] <= 1.0):
            raise ConfigError("KinectConfig.other_speech_conf must be a (lo, hi) range in [0, 1], "
                              f"got {self.other_speech_conf!r}")
        if not 0.0 <= self.beam_threshold <= 1.0:
            raise ConfigError(f"KinectConfig.beam_threshold must lie in [0, 1] (a confidence), "
                              f"got {self.beam_threshold!r}")


def kinect_head(rng: np.random.Generator, c: KinectConfig, st: SubjectStyle, lat: Latents,
                ns: float, tv: float, drift: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Head position (m) and angles (rad) into ``x``; returns the true head position (n, 3) and
    pitch (n,) for the sensors that move with the head."""
    n = lat.n
    head = st.head_pos + tv * rng.normal(0, c.head_trial_sd, 3) + c.head_drift * drift \
        + c.head_noise * ns * ar1(rng, n, 3, c.head_noise_rho)
    head[:, 0] -= c.head_shift_per_yaw * lat.yaw
    head[:, 1] += c.head_rise * lat.lift
    yaw = lat.yaw + c.yaw_noise * ns * ar1(rng, n, 1, c.angle_noise_rho)[:, 0]
    pitch = st.pitch_down * (1.0 - c.pitch_lift * lat.lift) \
        + c.pitch_noise * ns * ar1(rng, n, 1, c.angle_noise_rho)[:, 0]
    roll = c.roll_per_yaw * lat.yaw + c.roll_noise * ns * ar1(rng, n, 1, c.angle_noise_rho)[:, 0]
    x[:, _CH["kinect.head_x"]:_CH["kinect.head_z"] + 1] = head
    x[:, _CH["kinect.head_yaw"]] = yaw
    x[:, _CH["kinect.head_pitch"]] = pitch
    x[:, _CH["kinect.head_roll"]] = roll
    return head, pitch


def kinect_hands(rng: np.random.Generator, c: KinectConfig, st: SubjectStyle, lat: Latents,
                 ns: float, head: np.ndarray, phase: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Both hands' positions (m) and open/closed states into ``x``; returns the right hand's
    position (n, 3), which the Myo on that forearm feels as acceleration."""
    n = lat.n
    work_motion = st.work_amp * lat.work[:, None] * np.stack(
        [np.sin(phase), np.sin(phase + c.work_phase_y), c.work_z_share * np.sin(2 * phase)], axis=1)
    hand_home = head[:, :] + np.array(c.right_hand_home)
    reach_vec = st.reach * np.array(c.reach_direction)
    other_vec = np.array(c.reposition)
    right = hand_home + work_motion + lat.ext[:, None] * reach_vec \
        + lat.reach_other[:, None] * other_vec + c.hand_noise * ns * ar1(rng, n, 3, c.hand_noise_rho)
    left = head + np.array(c.left_hand_home) + c.left_work_share * work_motion[:, ::-1] \
        + c.hand_noise * ns * ar1(rng, n, 3, c.hand_noise_rho)
    x[:, _CH["kinect.handRight_x"]:_CH["kinect.handRight_z"] + 1] = right
    x[:, _CH["kinect.handLeft_x"]:_CH["kinect.handLeft_z"] + 1] = left
    flicker = rng.random((n, 2)) < c.flicker_prob * ns
    r_state = c.right_state_closed + c.right_state_open_gain * lat.open \
        + c.state_noise * ns * rng.standard_normal(n)
    l_state = c.left_state + c.state_noise * ns * rng.standard_normal(n)
    x[:, _CH["kinect.handRight_state"]] = np.where(flicker[:, 0], rng.random(n), r_state)
    x[:, _CH["kinect.handLeft_state"]] = np.where(flicker[:, 1], rng.random(n), l_state)
    return right


def kinect_audio(rng: np.random.Generator, c: KinectConfig, st: SubjectStyle, lat: Latents,
                 ns: float, tv: float, head: np.ndarray, x: np.ndarray) -> None:
    """Speech beam confidence and angle (towards the loudest speaker) into ``x``."""
    n = lat.n
    own_angle = np.arctan2(head[:, 0], head[:, 2])
    other_angle = rng.choice(c.other_speaker_angles) + tv * rng.normal(0, c.other_angle_trial_sd)
    floor = np.clip(c.audio_floor + c.audio_floor_noise * ns * ar1(rng, n, 1, c.audio_floor_rho)[:, 0],
                    0, None)
    own = lat.own_speech * st.speech_conf * (c.speech_steady + c.speech_jitter * rng.random(n))
    other = lat.other_speech * rng.uniform(*c.other_speech_conf) \
        * (c.speech_steady + c.speech_jitter * rng.random(n))
    x[:, _CH["kinect.audioConfidence"]] = np.maximum.reduce([floor, own, other])
    beam_ch = CHANNELS[_CH["kinect.audioBeamAngle"]]
    ambient = np.clip(c.ambient_beam * ar1(rng, n, 1, c.ambient_beam_rho)[:, 0], beam_ch.low, beam_ch.high)
    beam = np.where(own > np.maximum(other, c.beam_threshold), own_angle,
                    np.where(other > c.beam_threshold, other_angle, ambient))
    x[:, _CH["kinect.audioBeamAngle"]] = beam + c.beam_noise * ns * rng.standard_normal(n)
