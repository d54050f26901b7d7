"""The cue-ceiling experiment's latent corpus."""

import numpy as np

from ornurse.experiments.ceiling import LEFT_OUT, latent_corpus
from or_env.surgeon import SurgeonConfig, SyntheticSurgeon


def test_the_latent_corpus_has_the_same_events_and_no_label_latent():
    surgeon = SyntheticSurgeon(SurgeonConfig(n_subjects=2, n_trials=1, seed=4))
    sensors, latents = surgeon.corpus(), latent_corpus(surgeon)
    assert latents.events == sensors.events
    assert "request" in LEFT_OUT and "request" not in latents.channels
    assert latents.channels[:3] == ["yaw", "lift", "ext"]
    for key, rec in sensors.recordings.items():
        lat = latents.recordings[key].signals
        assert lat.shape == (rec.signals.shape[0], len(latents.channels))
        assert np.all(np.isfinite(lat))
    latents.validate()


def test_the_ceiling_report_counts_the_folds_it_ran():
    from ornurse.experiments.ceiling import markdown

    curve = {"f1": {"0.1": 0.5, "1.0": 0.7}, "auc": 0.6, "roc_auc": {"0.1": 0.6, "0.5": 0.7, "1.0": 0.8},
             "give_rate": {"0.1": 0.5, "0.5": 0.5, "1.0": 0.5},
             "folds": [{"subject": "S01"}, {"subject": "S02"}, {"subject": "S03"}]}
    results = {"config": {"seed": 0, "difficulty": "default"}, "events": 10,
               "channels": {"sensors": ["a"], "latents": ["yaw", "lift"]},
               "views": {"sensors": curve, "latents": curve}}
    text = markdown(results)
    assert "3 leave-one-subject-out folds" in text and "rf-stats on the 2 behaviour latents" in text
