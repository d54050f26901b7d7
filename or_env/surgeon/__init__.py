"""The synthetic surgeon: 50-channel multimodal cue streams with annotated turn events.

A stand-in for the paper's (non-public) recordings of 12 surgeons (Zhou & Wachs, section VI.A).
Each trial is one continuous stream at ``RATE_HZ`` of the channels in ``or_env.channels``:

    operating (keep events inside) -> request (give event) -> handover -> operating -> ...

The generator works in two stages, both vectorised over the whole trial:

1. *Latent behaviour* (:mod:`.behaviour`, one value a frame, mostly in [0, 1]) on the trial's
   layout (:mod:`.layout`): head turn towards the nurse, arm extension and forearm rotation, hand
   opening, hand work (gripping rhythm), the spoken request, non-request talk, glances and hand
   repositioning. Each is a max of smooth episodes whose onsets, durations and amplitudes come
   from the subject's style (:mod:`.style`) and the trial's timeline.
2. *Observation model* (:mod:`.observe`): the latents drive every sensor, one function each
   (:mod:`.kinect` head, hands and audio; :mod:`.myo`; :mod:`.emotiv`), with per-subject gains
   and offsets, per-trial variation, sensor noise, slow drift, quantisation to the sensor's
   resolution and NaN dropout runs.

Every number is a named field of a config dataclass reachable from :class:`SurgeonConfig`; the
difficulty presets are :data:`DIFFICULTIES`. See docs/CORPUS.md for the cue model, the
difficulty settings and their calibration.
"""

from or_env.surgeon.config import SurgeonConfig, WaitingConfig
from or_env.surgeon.difficulty import DIFFICULTIES, Difficulty
from or_env.surgeon.generator import SyntheticSurgeon, default_corpus
from or_env.surgeon.style import StyleConfig, SubjectStyle

__all__ = ["DIFFICULTIES", "Difficulty", "StyleConfig", "SubjectStyle", "SurgeonConfig",
           "SyntheticSurgeon", "WaitingConfig", "default_corpus"]
