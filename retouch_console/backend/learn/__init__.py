"""Learning from recordings: a bilateral policy's training set (more to come: the model, its
training, the policy as a leader).

    from retouch_console.backend.learn import training_set
    data = training_set([store.load(name) for name in names], config)
    data.sequences[0].inputs       # (T, 3n): the follower's θ, θ̇, τ_res at policy steps
    data.sequences[0].targets      # (T, 3n): the command's θ, θ̇, τ one policy step later
    data.inputs.apply(x)           # normalised as the policy sees it
"""

from retouch_console.backend.learn.dataset import (
    INPUT_SIGNALS,
    TARGET_SIGNALS,
    Sequence,
    Source,
    TrainingSet,
    check_recording,
    training_set,
)
from retouch_console.backend.learn.normalizer import Normalizer

__all__ = [
    "INPUT_SIGNALS",
    "TARGET_SIGNALS",
    "Normalizer",
    "Sequence",
    "Source",
    "TrainingSet",
    "check_recording",
    "training_set",
]
