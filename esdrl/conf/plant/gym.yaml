# Any registered Gymnasium env through TorchRL's GymEnv (esdrl.plants.gym_plant.GymPlant); its drift is a
# perturbation transform (esdrl.transforms.attribute_drift.AttributeDrift, e.g. Pendulum-v1's gravity g).
defaults:
  - gym_schema
  - _self_
_target_: esdrl.plants.gym_plant.GymPlant
env_name: Pendulum-v1
objective_key: null        # null: ES climbs the reward; a name: that entry of the env's info dict
max_episode_steps: null    # null: the registered TimeLimit; -1: none
reset_objective: 0.0       # the objective on reset, before any reward
failure_objective: -1000.0 # the objective where an observation or the objective is not finite
make_kwargs: {}
