"""Trained actors as deployable policies: μ(s) behind the input normalisation it was trained with, saved as a small
file (weights, network shape, action bounds, normalisation) and loaded back for any plant.

A shipped actor (``checkpoints/<plant>/actor.pt``) is what the studies run; :func:`load_actor` needs nothing but
the file. Every actor file is read through :func:`read_actor_file`: it must exist, match the SHA-256 its manifest
records, and load; any failure names the file (:class:`ActorFileError`).
"""

from __future__ import annotations

import dataclasses
import json
from contextlib import contextmanager
from pathlib import Path

import torch
from tensordict.nn import TensorDictModule, TensorDictModuleBase, TensorDictSequential
from torchrl.data import Bounded

from esdrl import keys
from esdrl.errors import UserError
from esdrl.hparams import NetworkConfig
from esdrl.provenance import MANIFEST, file_sha256
from esdrl.resources import package_path
from esdrl.training.networks import FlatMLP, make_actor


def shipped_path(path: str | Path) -> Path:
    """An actor file or folder: ``path`` if absolute or found from the current folder, else the shipped one
    (``checkpoints/fetch/actor.pt``, :func:`esdrl.resources.package_path`)."""
    return package_path(path)


class ActorFileError(UserError):
    """A shipped or saved actor file that is missing, damaged, replaced (its manifest's hash differs) or of another
    plant; the message names the file."""


@contextmanager
def actor_file_errors(path: Path, what: str = "is not an actor this study can load"):
    """Any failure to read or rebuild the actor in ``path`` as an :class:`ActorFileError` naming the file."""
    try:
        yield
    except ActorFileError:
        raise
    except Exception as err:  # torch's zip errors, missing keys, shape mismatches: say which file
        raise ActorFileError(
            f"actor file {str(path)!r} {what} ({type(err).__name__}: {str(err).splitlines()[0]}); "
            "allowed: a file written by this project's training studies"
        ) from err


def verify_manifest(path: Path) -> None:
    """If a ``manifest.json`` beside ``path`` records this file's SHA-256 (``files``), the file must match it."""
    manifest = path.parent / MANIFEST
    if not manifest.exists():
        return
    with actor_file_errors(manifest, "is not a readable manifest"):
        recorded = json.loads(manifest.read_text()).get("files", {}).get(path.name)
    if recorded is not None and file_sha256(path) != recorded:
        raise ActorFileError(
            f"actor file {str(path)!r} does not match its manifest {str(manifest)!r} (SHA-256 "
            f"{file_sha256(path)[:12]}…, the manifest records {recorded[:12]}…): it was replaced or "
            "damaged; allowed: the file the manifest describes, or a retrained actor with its manifest"
        )


def read_actor_file(path: str | Path, train_hint: str = "train one") -> dict:
    """The saved state of an actor file (``torch.load``, weights only), after checking that it exists and matches
    its manifest; every failure is an :class:`ActorFileError` naming the file. A relative ``path`` is found from the
    package's checkout (:func:`shipped_path`)."""
    path = shipped_path(path)
    if not path.exists():
        raise ActorFileError(f"actor file {str(path)!r} does not exist; {train_hint}")
    verify_manifest(path)
    with actor_file_errors(path, "cannot be read"):
        state = torch.load(path, map_location="cpu", weights_only=True)
    if not isinstance(state, dict) or "state_dict" not in state:
        raise ActorFileError(
            f"actor file {str(path)!r} holds no actor (no state_dict); allowed: a file written by "
            "this project's training studies"
        )
    return state


NORMALISED_OBS = "observation_normalised"
"""Where a policy's input normalisation writes ŝ before the MLP reads it."""


class ObsNorm(torch.nn.Module):
    """s ↦ (s − loc) / scale, clipped to ±``clip`` if given: fixed statistics (TorchRL ``ObservationNorm``'s map;
    the frozen form of :class:`~esdrl.training.normalization.RunningObsNorm`)."""

    def __init__(self, loc: torch.Tensor, scale: torch.Tensor, clip: float | None = None):
        super().__init__()
        self.register_buffer("loc", loc.detach().clone().float())
        self.register_buffer("scale", scale.detach().clone().float())
        self.clip = None if clip is None else float(clip)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        out = (obs - self.loc) / self.scale
        return out if self.clip is None else out.clamp(-self.clip, self.clip)


def policy_actor(
    net: torch.nn.Module, action_spec: Bounded, norm: ObsNorm | None, out_key=keys.ACTION_RL
) -> TensorDictModuleBase:
    """μ(s) on the raw observation: the trained MLP ``net`` behind the input normalisation it was trained with."""
    obs_shape = torch.Size([net.body[0].in_features])
    if norm is None:
        return make_actor(obs_shape, action_spec, NetworkConfig(), out_key=out_key, net=net)
    actor = make_actor(obs_shape, action_spec, NetworkConfig(), obs_key=NORMALISED_OBS, out_key=out_key, net=net)
    scale = TensorDictModule(norm, in_keys=[keys.OBSERVATION], out_keys=[NORMALISED_OBS])
    return TensorDictSequential(scale, actor, selected_out_keys=[out_key])


def save_actor(net: FlatMLP, network: NetworkConfig, action_spec: Bounded, norm: ObsNorm | None, path: Path) -> Path:
    """Actor weights only (a few hundred kB), the network shape, the action bounds and the input normalisation."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    state = {
        "network": dataclasses.asdict(network),
        "obs_dim": int(net.body[0].in_features),
        "action_low": action_spec.space.low.reshape(-1).clone(),
        "action_high": action_spec.space.high.reshape(-1).clone(),
        "state_dict": net.state_dict(),
        "obs_norm": None if norm is None else {"loc": norm.loc, "scale": norm.scale, "clip": norm.clip},
    }
    torch.save(state, path)
    return path


def load_parts(
    path: str | Path, default_action_spec: Bounded | None = None, train_hint: str = "train one"
) -> tuple[torch.nn.Module, Bounded]:
    """The network saved by :func:`save_actor` — the MLP behind its input normalisation, on raw observations, before
    the tanh — and its action bounds. ``default_action_spec``: the bounds for a file written before they were
    stored in it. A relative ``path`` is found from the package's checkout (:func:`shipped_path`)."""
    path = shipped_path(path)
    state = read_actor_file(path, train_hint)
    with actor_file_errors(path):
        return _rebuild(state, path, default_action_spec)


def _rebuild(state: dict, path: Path, default_action_spec: Bounded | None) -> tuple[torch.nn.Module, Bounded]:
    if "action_low" in state:
        spec = Bounded(state["action_low"], state["action_high"], shape=state["action_low"].shape, dtype=torch.float32)
    elif default_action_spec is not None:
        spec = default_action_spec
    else:
        raise ActorFileError(f"actor file {str(path)!r} holds no action bounds; allowed: a file written by save_actor")
    net = FlatMLP([torch.Size([state["obs_dim"]])], spec.shape[-1], NetworkConfig(**state["network"]))
    net.load_state_dict(state["state_dict"])
    saved_norm = state["obs_norm"]
    if saved_norm is None:
        return net.eval(), spec
    norm = ObsNorm(saved_norm["loc"], saved_norm["scale"], saved_norm.get("clip"))
    return torch.nn.Sequential(norm, net).eval(), spec


def load_actor(
    path: str | Path, out_key=keys.ACTION_RL, default_action_spec: Bounded | None = None, train_hint: str = "train one"
) -> TensorDictModuleBase:
    """The deterministic actor μ(s) saved by :func:`save_actor` (:func:`load_parts` behind the tanh scaled to the
    action bounds), reading the raw observation, writing ``out_key``."""
    network, spec = load_parts(path, default_action_spec, train_hint)
    net, norm = (network[1], network[0]) if isinstance(network, torch.nn.Sequential) else (network, None)
    return policy_actor(net, spec, norm, out_key=out_key).eval()
