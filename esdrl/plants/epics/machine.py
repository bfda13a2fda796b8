"""The simulated machine behind the soft IOC: a plant with absolute actions (the LEBT's 22 gradients), stepped one
measurement at a time with its time variation (the magnet perturbation, the geometric drift) applied inside, as on
a real machine whose drifts no controller sees.

It is the in-process plant stepped exactly as a TorchRL rollout steps it (the transforms' inverse on the action,
the plant, the transforms' forward on the output, ``step_mdp`` between steps, no reset on ``done``): with no lag and
no noise the same setpoints give the in-process plant's numbers bit for bit. The field in force follows the
setpoints through an optional first-order lag, and the readbacks add optional Gaussian noise.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from hydra.utils import instantiate
from torchrl.envs import Compose, TransformedEnv, step_mdp

from esdrl import keys
from esdrl.plants.epics.conf import MachineConf
from esdrl.plants.epics.pvmap import PVMap


@dataclass
class Reading:
    """One measurement, as the IOC serves it."""

    readback: np.ndarray  # (magnets,) float64
    observation: np.ndarray  # (rows, points) float32
    objective: float
    status: int
    diagnostics: dict[str, np.ndarray]  # dotted key -> float64 values
    counter: int


class SimulatedMachine:
    """``conf.plant`` (one env, absolute actions) and ``conf.transforms``, measured on demand (module docstring)."""

    def __init__(self, conf: MachineConf, pv_map: PVMap):
        self.conf, self.pv_map = conf.validate(), pv_map
        plant = instantiate(conf.plant, batch_size=1, seed=int(conf.seed))
        if getattr(plant, "action_mode", "absolute") != "absolute":
            raise ValueError(f"machine.plant: action_mode={plant.action_mode!r} is invalid; allowed: 'absolute'")
        if hasattr(plant, "max_steps"):
            plant.max_steps = None  # a machine runs on; episodes are the client's
        transforms = [instantiate(node) for node in conf.transforms.values()]
        self.env = TransformedEnv(plant, Compose(*transforms)) if transforms else TransformedEnv(plant)
        self.readback_key = tuple(conf.readback_key.split("."))
        self.noise_rng = np.random.default_rng(int(conf.seed) + 1)
        self.counter = 0
        self.td = None
        self._last_out = None  # the last step's output, until advance() moves on to it
        self._has_status: bool | None = None
        self.field: np.ndarray | None = None
        self.setpoint = np.zeros(pv_map.n_magnets)
        self.frozen: float | None = None
        n = self.env.action_spec.shape[-1]
        if n != pv_map.n_magnets:
            raise ValueError(f"machine.plant has {n} actions; the PV map has {pv_map.n_magnets} setpoints")

    def seed(self, seed: int) -> None:
        """Reseed the plant's generator (the beams of the next resets), as ``plant(seed=seed)`` does."""
        self.env.set_seed(int(seed))
        self.noise_rng = np.random.default_rng(int(seed) + 1)

    def reset(self) -> Reading:
        """Start an episode: the plant's reset (its beam, its initial setting); the setpoints become the setting in
        force."""
        self._last_out = None
        self.td = self.env.reset()
        self.field = self.td.get(self.readback_key)[0].double().numpy().copy()
        self.setpoint = self.field.copy()
        return self._reading(self.td)

    def step(self, setpoint: np.ndarray) -> Reading:
        """One measurement after the setpoints ``setpoint`` (as written, float64): the field moves toward them
        (lag), the plant steps under the machine's own time variation."""
        self.advance()
        if self.td is None:
            self.reset()
        self.setpoint = np.asarray(setpoint, dtype=np.float64).copy()
        lag = self.conf.lag
        applied = self.setpoint if lag == 0 else self.field + (1.0 - lag) * (self.setpoint - self.field)
        self.td.set(keys.ACTION, torch.from_numpy(applied.astype(np.float32)).reshape(1, -1))
        out = self.env.step(self.td)
        nxt = out.get("next")
        self.field = nxt.get(self.readback_key)[0].double().numpy().copy()
        reading = self._reading(nxt)
        self._last_out = out
        return reading

    def advance(self) -> None:
        """Move on from the last step's output to the next step's input (TorchRL's ``step_mdp``, as a rollout
        does between steps). :meth:`step` does it first if it has not been done; the IOC does it once the
        measurement is on its way, off the path of the client's step."""
        if self._last_out is not None:
            self.td = step_mdp(self._last_out, keep_other=True)
            self._last_out = None

    def _reading(self, td) -> Reading:
        self.counter += 1
        readback = self.field.copy()
        if self.conf.noise > 0:
            readback = readback + self.noise_rng.normal(0.0, self.conf.noise, size=readback.shape)
        obs = td.get(keys.OBSERVATION)[0].numpy().astype(np.float32, copy=True)
        obs = obs.reshape(-1, obs.shape[-1])
        objective = float(td.get(keys.OBJECTIVE)[0, 0])
        if self._has_status is None:
            self._has_status = keys.STATUS in td.keys(True)
        status = int(td.get(keys.STATUS)[0, 0]) if self._has_status else 0
        diagnostics = {
            key: td.get(tuple(key.split(".")))[0].double().numpy().reshape(-1).copy() for key in self.pv_map.diagnostics
        }
        hostile = self.conf.hostile if self.counter > self.conf.hostile_after else "none"
        if hostile == "nan_readback":
            readback[:] = np.nan
        elif hostile == "stuck_readback":
            i = self.conf.hostile_magnet
            self.frozen = float(readback[i]) if self.frozen is None else self.frozen
            readback[i] = self.frozen
        elif hostile == "nan_objective":
            objective = float("nan")
        elif hostile == "nan_observation":
            obs[:, ::7] = np.nan
        return Reading(readback, obs, objective, status, diagnostics, self.counter)
