"""esdrl: robust control of time-varying systems by deep RL (DDPG) combined with bounded extremum seeking.

Layers (imports point down only): experiments -> training / control -> transforms -> plants.
"""

from esdrl.optional_modules import mark_missing

__version__ = "0.1.0"

mark_missing()
