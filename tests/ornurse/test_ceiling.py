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
