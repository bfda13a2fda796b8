"""A replay buffer's checkpoint holds only its filled part: TorchRL's ``LazyTensorStorage`` pre-allocates all
``size`` rows on the first write and its ``state_dict`` carries every one (~300 MB for a 10⁶-transition FetchPush
buffer holding 30k transitions). :func:`compact` keeps the first ``len`` rows; :func:`expand` pads them back to
the storage's size with zeros (rows the buffer has not written and never samples), so the loaded buffer is the
same as the saved one. A full (wrapped) buffer, or a disk-backed one, is stored as it is."""

from __future__ import annotations

import torch

COMPACTED = "_esdrl_compacted_from"


def _map_rows(tree, fn):
    """``tree`` with ``fn`` applied to every tensor; a dict's attributes (TensorDict keeps its batch size in the
    state dict's ``_metadata``) are kept."""
    if isinstance(tree, dict):
        mapped = type(tree)((k, _map_rows(v, fn)) for k, v in tree.items())
        mapped.__dict__.update(getattr(tree, "__dict__", {}))
        return mapped
    return fn(tree) if isinstance(tree, torch.Tensor) else tree


def compact(state: dict, size: int) -> dict:
    """``state`` (a ``TensorDictReplayBuffer.state_dict()``) with its storage cut to the rows written."""
    storage = state.get("_storage")
    if not isinstance(storage, dict) or not isinstance(storage.get("_storage"), dict):
        return state
    n = int(storage.get("_len", size))
    if n >= size:
        return state
    rows = _map_rows(storage["_storage"], lambda t: t[:n].clone() if t.ndim and t.shape[0] == size else t)
    return {**state, "_storage": {**storage, "_storage": rows, COMPACTED: int(size)}}


def expand(state: dict) -> dict:
    """Inverse of :func:`compact` (a state that was not compacted is returned as it is)."""
    storage = state.get("_storage")
    if not isinstance(storage, dict) or COMPACTED not in storage:
        return state
    size, n = int(storage[COMPACTED]), int(storage["_len"])

    def pad(t: torch.Tensor) -> torch.Tensor:
        if not t.ndim or t.shape[0] != n:
            return t
        full = torch.zeros((size, *t.shape[1:]), dtype=t.dtype)
        full[:n] = t
        return full

    rows = _map_rows(storage["_storage"], pad)
    restored = {k: v for k, v in storage.items() if k != COMPACTED}
    return {**state, "_storage": {**restored, "_storage": rows}}
