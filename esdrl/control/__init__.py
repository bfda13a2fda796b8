"""Controllers as TensorDictModules: bounded ES, supervisors, and the hybrid ES-DRL policy."""

from esdrl.control.es import BoundedES, ESConfig, NonFiniteCostError, NonFiniteStateError, dither_ratios
from esdrl.control.hybrid import HybridPolicy, Mixer
from esdrl.control.supervisors import AlwaysES, AlwaysRL, HandoffOnce, Supervisor, SupervisorBank, Threshold

__all__ = [
    "AlwaysES",
    "AlwaysRL",
    "BoundedES",
    "ESConfig",
    "HandoffOnce",
    "HybridPolicy",
    "Mixer",
    "NonFiniteCostError",
    "NonFiniteStateError",
    "Supervisor",
    "SupervisorBank",
    "Threshold",
    "dither_ratios",
]
