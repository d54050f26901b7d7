"""The synthetic corpus's settings: :class:`SurgeonConfig` and the settings of its parts."""

from __future__ import annotations

from dataclasses import dataclass, field


from or_env.procedure import ProcedureGrammar
from or_env.surgeon.behaviour import Distractors, RequestCues
from or_env.surgeon.difficulty import DIFFICULTIES
from or_env.surgeon.observe import Sensors
from or_env.surgeon.style import StyleConfig
from ttsnet.checks import config_numbers, config_parts, is_int, is_real, plain_numbers
from ttsnet.errors import ConfigError


@dataclass(frozen=True)
class WaitingConfig:
    """The surgeon waiting for an instrument, hand held out, repeating the request now and then."""

    first_repeat: tuple[float, float] = (25.0, 45.0)  # frames to the first repetition
    repeat_every: tuple[float, float] = (35.0, 50.0)  # frames between repetitions (about 2 s)
    repeat_frames: tuple[float, float] = (5.0, 10.0)  # length of a repetition

    def __post_init__(self) -> None:
        config_numbers(self)
        if min(self.first_repeat + self.repeat_every + self.repeat_frames) <= 0:
            raise ConfigError(f"WaitingConfig: first_repeat, repeat_every and repeat_frames "
                              f"must be > 0 frames, got {self.first_repeat}, "
                              f"{self.repeat_every}, {self.repeat_frames}")


MAX_PERIOD_FRAMES = 72_000  # one hour at 20 Hz: longer events or periods are no surgery


@dataclass(frozen=True)
class SurgeonConfig:
    """The synthetic corpus: subjects x trials, a difficulty preset and the seed.

    Defaults give the paper's corpus size (section VI.A: 12 surgeons, 5 trials each, 846 give and
    1305 keep events). ``style``, ``cues``, ``distractors``, ``sensors`` and ``waiting`` name every
    number of the generator (docs/CORPUS.md describes the model).
    """

    n_subjects: int = 12
    n_trials: int = 5
    difficulty: str = "default"  # "easy", "default" or "hard" (see DIFFICULTIES)
    seed: int = 0
    event_frames: tuple[int, int] = (20, 39)  # event length range, frames (< 40 = 2 s, paper)
    operating_frames: tuple[int, int] = (105, 175)  # operating period between requests, frames
    handover_frames: tuple[int, int] = (18, 32)  # from the end of a request to work resuming
    p_second_keep: float = 0.44  # P(two keep events in one operating period, else one)
    # Frames between a keep event and the ends of its operating period, so a keep event does not
    # contain the first cues of the next request (they may start up to 8 frames before it).
    keep_margin: int = 8
    grammar: ProcedureGrammar = field(default_factory=ProcedureGrammar)
    style: StyleConfig = field(default_factory=StyleConfig)
    cues: RequestCues = field(default_factory=RequestCues)
    distractors: Distractors = field(default_factory=Distractors)
    sensors: Sensors = field(default_factory=Sensors)
    waiting: WaitingConfig = field(default_factory=WaitingConfig)

    def __post_init__(self) -> None:
        for name, low in (("n_subjects", 1), ("n_trials", 1), ("seed", 0), ("keep_margin", 0)):
            value = getattr(self, name)
            if not is_int(value, low=low):
                raise ConfigError(f"SurgeonConfig.{name} must be an integer >= {low}, got {value!r}")
        plain_numbers(self, ints=("n_subjects", "n_trials", "seed", "keep_margin"))
        if self.difficulty not in DIFFICULTIES:
            raise ConfigError(f"SurgeonConfig.difficulty must be one of {sorted(DIFFICULTIES)}, "
                              f"got {self.difficulty!r}")
        for name in ("event_frames", "operating_frames", "handover_frames"):
            value = getattr(self, name)
            if not (isinstance(value, tuple) and len(value) == 2
                    and all(is_int(v, 1, MAX_PERIOD_FRAMES) for v in value)):
                raise ConfigError(f"SurgeonConfig.{name} must be a (lo, hi) pair of whole frames "
                                  f"in 1..{MAX_PERIOD_FRAMES}, got {value!r}")
        lo, hi = self.event_frames
        if not 4 <= lo <= hi:
            raise ConfigError(f"SurgeonConfig.event_frames must satisfy 4 <= lo <= hi, got {self.event_frames}")
        olo, ohi = self.operating_frames
        if olo < 2 * hi + 3 * self.keep_margin or ohi < olo:
            raise ConfigError("SurgeonConfig.operating_frames must fit two keep events with margins "
                              f"(lo >= {2 * hi + 3 * self.keep_margin}), got {self.operating_frames}")
        if not 8 <= self.handover_frames[0] <= self.handover_frames[1]:
            raise ConfigError(f"SurgeonConfig.handover_frames must satisfy 8 <= lo <= hi, "
                              f"got {self.handover_frames}")
        if not (is_real(self.p_second_keep) and 0.0 <= self.p_second_keep <= 1.0):
            raise ConfigError(f"SurgeonConfig.p_second_keep must lie in [0, 1], got {self.p_second_keep!r}")
        config_parts(self, {"grammar": ProcedureGrammar, "style": StyleConfig, "cues": RequestCues,
                            "distractors": Distractors, "sensors": Sensors, "waiting": WaitingConfig})
