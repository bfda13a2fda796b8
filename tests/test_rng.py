"""Every generator a run draws from is seeded, captured and restored together (exact resume)."""

import random

import numpy as np
import torch

from esdrl.rng import rng_state, seed_everything, set_rng_state


def draws():
    return random.random(), float(np.random.rand()), float(torch.rand(()))


def test_a_restored_state_repeats_the_draws_of_every_generator():
    seed_everything(3)
    state = rng_state()
    first = draws()
    set_rng_state(state)
    assert draws() == first
    seed_everything(3)
    assert draws() == first
    seed_everything(4)
    assert all(a != b for a, b in zip(draws(), first))
