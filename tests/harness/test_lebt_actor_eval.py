import numpy as np
import torch
from tensordict.nn import TensorDictModuleBase

from esdrl import keys
from esdrl.harness import lebt_actor_eval
from esdrl.plants.lebt.env import LEBTEnv


class ZeroAction(TensorDictModuleBase):
    """Q(1) = Q(0): the nominal setting."""

    in_keys, out_keys = [keys.OBSERVATION], [keys.ACTION]

    def forward(self, td):
        return td.set(keys.ACTION, torch.zeros(*td.batch_size, 22))


class GoodOnceThenLost(TensorDictModuleBase):
    """Q(0) from Q(0) (step 0), then no focusing at all: fine one step from Q(0), lost in the closed loop."""

    in_keys, out_keys = [keys.OBSERVATION, keys.PLANT_STEP], [keys.ACTION]

    def forward(self, td):
        first = td.get(keys.PLANT_STEP) == 0
        return td.set(keys.ACTION, torch.where(first, 0.0, -6.0).expand(*td.batch_size, 22))


def _eval_cfg():
    from hydra import compose, initialize_config_dir

    from esdrl.cli import CONF_DIR

    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose(config_name="config", overrides=["experiment=lebt_eval", "plant.relative_range=6.0"])


def test_closed_loop_catches_an_actor_that_is_good_only_from_q0():
    m = lebt_actor_eval.evaluate_actor(
        _eval_cfg().plant,
        GoodOnceThenLost(),
        beams=3,
        seed=5,
        generations=2,
        lam=4,
        optimiser_seed=0,
        closed_loop_steps=4,
    )
    assert m["actor_failures"] == 0  # one step from Q(0) it is the nominal setting
    loop = m["closed_loop"]
    assert loop["steps"] == 4 and loop["failures"] == 3 * 3  # every later step loses the beam
    assert loop["ratio_median_per_step"][0] > 0.3 and loop["ratio_median_per_step"][1:] == [0.0] * 3
    assert loop["ratio_last_step"]["median"] == 0.0


def test_optimiser_improves_on_nominal_inside_its_box():
    plant = LEBTEnv(batch_size=1)
    lat = plant.lattice
    beams = np.array([[3e-3, 3e-3, 0.0, 0.0], [2e-3, 4e-3, 5e-3, -5e-3]])
    start = np.broadcast_to(lat.quad_nominal, (2, 22)).copy()
    low, high = start - 0.3, start + 0.3
    best, best_r = lebt_actor_eval.optimise_per_beam(plant, beams, start, low, high, generations=15, lam=16, seed=0)
    nominal = lebt_actor_eval.beam_rewards(plant, start, beams)
    assert bool((best_r > nominal + 0.01).all())
    assert bool((best >= low - 1e-12).all() and (best <= high + 1e-12).all())
    assert np.allclose(lebt_actor_eval.beam_rewards(plant, best, beams), best_r)


def test_zero_action_actor_scores_the_nominal_setting(tmp_path):
    from hydra import compose, initialize_config_dir

    from esdrl.cli import CONF_DIR

    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(config_name="config", overrides=["experiment=lebt_eval"])
    m = lebt_actor_eval.evaluate_actor(
        cfg.plant, ZeroAction(), beams=3, seed=5, generations=5, lam=8, optimiser_seed=0, closed_loop_steps=10
    )
    assert m["actor_failures"] == 0
    assert np.allclose(m["per_beam"]["ratio_actor"], m["per_beam"]["ratio_nominal"], rtol=1e-5)
    assert all(r <= 1.0 + 1e-9 for r in m["per_beam"]["ratio_nominal"])  # the search starts from nominal
    assert not lebt_actor_eval.meets_target(m) or m["ratio_actor_to_optimiser"]["p10"] >= 0.8
    ratio = m["ratio_actor_to_optimiser"]["median"]  # Q(0) held: every closed-loop step scores the nominal setting
    assert np.allclose(m["closed_loop"]["ratio_median_per_step"], ratio, rtol=1e-5)
    assert m["closed_loop"]["failures"] == 0 and m["closed_loop"]["steps"] == 10


def test_target_needs_median_p10_and_no_failure():
    ok = {"ratio_actor_to_optimiser": {"median": 0.92, "p10": 0.81}, "actor_failures": 0}
    assert lebt_actor_eval.meets_target(ok)
    assert not lebt_actor_eval.meets_target({**ok, "actor_failures": 1})
    assert not lebt_actor_eval.meets_target({**ok, "ratio_actor_to_optimiser": {"median": 0.92, "p10": 0.79}})
