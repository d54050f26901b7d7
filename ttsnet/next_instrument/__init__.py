"""Next-instrument prediction from the instruments requested so far (paper sections III.D, V.D;
issue 12).

- :mod:`~ttsnet.next_instrument.sequences`: instrument ids, the Table 3 trigram observation,
  random over-sampling;
- :mod:`~ttsnet.next_instrument.hmm`: the paper's per-instrument HMMs (:class:`InstrumentHMM`,
  equations 9-10) and their batched forward/E-step numerics;
- :mod:`~ttsnet.next_instrument.baselines`: the five Table 3 baselines on the trigram;
- :mod:`~ttsnet.next_instrument.ngram`: smoothed n-gram models of request sequences;
- :mod:`~ttsnet.next_instrument.features`: a logistic regression over features of the whole
  trial so far (counts, position, run length, a trial cache), kept up to date one request at a
  time by :class:`TrialState`;
- :mod:`~ttsnet.next_instrument.predictor`: the robot's calibrated model, chosen on the training
  subjects, and :class:`NextInstrumentPredictor`, the object the policy asks during a trial;
- :mod:`~ttsnet.next_instrument.scores`: weighted F1 median/MAD, accuracy, log loss, Brier,
  reliability and ECE;
- :mod:`~ttsnet.next_instrument.evaluate`: the leave-one-subject-out harness
  (:func:`evaluate_next_instrument`, Table 3 and beyond).
"""

from ttsnet.next_instrument.baselines import BASELINES, fit_baseline, make_baseline
from ttsnet.next_instrument.evaluate import (
    COUNTS,
    METHODS,
    TABLE3_METHODS,
    check_requests,
    evaluate_next_instrument,
)
from ttsnet.next_instrument.features import FeatureModel, TrialState, trial_features, trial_state
from ttsnet.next_instrument.hmm import (
    BatchedCategoricalHMM,
    InstrumentHMM,
    hmm_log_likelihood,
    scaled_forward,
)
from ttsnet.next_instrument.ngram import NgramConfig, NgramModel
from ttsnet.next_instrument.predictor import (
    NextInstrumentPredictor,
    RobotModel,
    candidate_grid,
    fit_robot,
    select_ngram,
)
from ttsnet.next_instrument.scores import (
    brier,
    commit_rate,
    expected_calibration_error,
    log_loss,
    median_mad,
    reliability_table,
    score_predictions,
    top_k_accuracy,
    weighted_f1,
)
from ttsnet.next_instrument.sequences import (
    ORDER,
    history_trigram,
    id_sequences,
    instrument_ids,
    random_oversample,
    trigram_dataset,
)

__all__ = [
    "BASELINES", "COUNTS", "METHODS", "ORDER", "TABLE3_METHODS", "BatchedCategoricalHMM",
    "FeatureModel", "InstrumentHMM", "NextInstrumentPredictor", "NgramConfig", "NgramModel",
    "RobotModel", "TrialState", "brier", "candidate_grid", "check_requests", "commit_rate",
    "evaluate_next_instrument", "expected_calibration_error", "fit_baseline", "fit_robot",
    "history_trigram", "hmm_log_likelihood", "id_sequences", "instrument_ids", "log_loss",
    "make_baseline", "median_mad", "random_oversample", "reliability_table", "scaled_forward",
    "score_predictions", "select_ngram", "top_k_accuracy", "trial_features",
    "trial_state", "trigram_dataset", "weighted_f1",
]
