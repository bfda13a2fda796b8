"""esdrl: robust control of time-varying systems by deep RL (DDPG) combined with bounded extremum seeking.

Layers (imports point down only): experiments -> training / transforms -> plants / control -> the ground floor
(keys, hparams, errors, ...); ARCHITECTURE.md describes them.
"""

from esdrl.optional_modules import mark_missing

__version__ = "0.1.0"

mark_missing()
