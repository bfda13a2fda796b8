"""LEBT plant physics: the lattice, the batched KV envelope kernel (eq. kvx, kvy, G-map), its reference
solution, the paper's reward, and the "Solutions of the KV equations" figure."""

from esdrl.plants.lebt.kernel import KVResult, KVStatus, integrate_envelopes, solve_kv
from esdrl.plants.lebt.lattice import Lattice, gradient_profile, lattice_from_dict, load_lattice, quad_focusing
from esdrl.plants.lebt.reward import Penalty, RewardWeights, penalty, reward, trajectory_diagnostics

__all__ = [
    "KVResult",
    "KVStatus",
    "Lattice",
    "Penalty",
    "RewardWeights",
    "gradient_profile",
    "integrate_envelopes",
    "lattice_from_dict",
    "load_lattice",
    "penalty",
    "quad_focusing",
    "reward",
    "solve_kv",
    "trajectory_diagnostics",
]
