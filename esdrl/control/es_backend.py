"""The two array backends that one bounded-ES update is written against: torch (any batch, any device) and
numpy (the lean path for a single env on the CPU).

At batch 1 a torch operation costs a few µs of dispatch whatever its size, and a ``TensorDict`` get or set
with validation a few more; one ES update needs ~20 of them. The numpy backend runs the *same* update code
(``esdrl.control.es``, ``esdrl.control.es_adaptive``) on numpy views of the same tensors, and
:class:`NumpyIO` reaches the tensordict's leaves without re-validating what is already valid.
Only the small set of operations below is used, so both backends give the same numbers up to the last float
bit of a transcendental function.
"""

from __future__ import annotations

import numpy as np
import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey


class TorchOps:
    """Array operations on torch tensors."""

    f64 = staticmethod(lambda x: x.double())
    f32 = staticmethod(lambda x: x.float())
    like = staticmethod(lambda x, ref: x.to(ref.dtype))
    cos = staticmethod(torch.cos)
    exp = staticmethod(torch.exp)
    abs = staticmethod(torch.abs)
    where = staticmethod(torch.where)
    remainder = staticmethod(torch.remainder)
    isfinite = staticmethod(torch.isfinite)
    clip = staticmethod(torch.clamp)
    clamp_min = staticmethod(lambda x, v: x.clamp(min=v))
    clamp_max = staticmethod(lambda x, v: x.clamp(max=v))
    axpy = staticmethod(lambda a, b, alpha: torch.add(a, b, alpha=alpha))  # a + alpha·b
    cat = staticmethod(lambda xs: torch.cat(xs, dim=-1))
    row_all = staticmethod(lambda x: x.all(-1, keepdim=True))
    true_like = staticmethod(lambda x: torch.ones_like(x, dtype=torch.bool))

    @staticmethod
    def all(x) -> bool:
        return bool(x.all())

    @staticmethod
    def where_all(mask_rows) -> list[int]:
        """Indices (flattened over the batch) where ``mask_rows`` (shape ``(*batch, 1)``) is True."""
        return mask_rows.reshape(-1).nonzero().reshape(-1).tolist()


class NumpyOps:
    """The same operations on numpy arrays (views of CPU tensors)."""

    f64 = staticmethod(lambda x: x.astype(np.float64, copy=False))
    f32 = staticmethod(lambda x: x.astype(np.float32, copy=False))
    like = staticmethod(lambda x, ref: x.astype(ref.dtype, copy=False))
    cos = staticmethod(np.cos)
    exp = staticmethod(np.exp)
    abs = staticmethod(np.abs)
    where = staticmethod(np.where)
    remainder = staticmethod(np.remainder)
    isfinite = staticmethod(np.isfinite)
    clip = staticmethod(lambda x, lo, hi: np.minimum(np.maximum(x, lo), hi))  # np.clip's wrapper costs µs
    clamp_min = staticmethod(np.maximum)
    clamp_max = staticmethod(np.minimum)

    @staticmethod
    def axpy(a, b, alpha):
        """a + alpha·b rounded once, as torch's fused ``add(alpha=)``: float32 via an exact float64 product."""
        if a.dtype == np.float32:
            return (a + np.float64(np.float32(alpha)) * b.astype(np.float64)).astype(np.float32)
        return a + alpha * b
    cat = staticmethod(lambda xs: np.concatenate(xs, axis=-1))
    row_all = staticmethod(lambda x: x.all(-1, keepdims=True))
    true_like = staticmethod(lambda x: np.ones(x.shape, dtype=bool))

    @staticmethod
    def all(x) -> bool:
        return bool(x.all())

    @staticmethod
    def where_all(mask_rows) -> list[int]:
        return np.flatnonzero(mask_rows.reshape(-1)).tolist()


class TorchIO:
    """Tensordict access through the public API, values as tensors."""

    ops = TorchOps

    @staticmethod
    def get(tensordict: TensorDictBase, key: NestedKey):
        return tensordict.get(key)

    @staticmethod
    def opt(tensordict: TensorDictBase, key: NestedKey):
        return tensordict.get(key, None)

    @staticmethod
    def set(tensordict: TensorDictBase, key: NestedKey, value) -> None:
        tensordict.set(key, value)


class NumpyIO:
    """Tensordict access for a single CPU env: numpy views in, new tensors out, without re-validating leaves
    whose shape and device are right by construction (tensordict's private ``_get_str``/``_set_str``, the
    calls its public ``get``/``set`` end in; tensordict is pinned)."""

    ops = NumpyOps

    @staticmethod
    def opt(tensordict: TensorDictBase, key: NestedKey):
        node = tensordict
        for part in (key,) if isinstance(key, str) else key:
            node = node._get_str(part, None)
            if node is None:
                return None
        return (node.detach() if node.requires_grad else node).numpy()  # ES never backpropagates

    @classmethod
    def get(cls, tensordict: TensorDictBase, key: NestedKey):
        value = cls.opt(tensordict, key)
        return tensordict.get(key) if value is None else value  # missing: the public get raises its KeyError

    @staticmethod
    def set(tensordict: TensorDictBase, key: NestedKey, value) -> None:
        parts = (key,) if isinstance(key, str) else tuple(key)
        node = tensordict
        for part in parts[:-1]:
            node = node._get_str(part, None)
            if node is None:
                tensordict.set(key, torch.from_numpy(value))
                return
        node._set_str(parts[-1], torch.from_numpy(value), inplace=False, validated=True, non_blocking=False)
