"""esdrl: robust control of time-varying systems by deep RL (DDPG) combined with bounded extremum seeking.

Layers (imports point down only): experiments -> harness -> training / transforms -> plants / control -> the ground
floor (keys, hparams, errors, config, ...); ARCHITECTURE.md describes them.
"""

__version__ = "0.1.0"
