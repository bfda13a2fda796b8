"""The array backends that the bounded-ES update is written against: torch (any batch, any device), and for the
lean single-env path on the CPU (``BoundedES._update_one``) numpy views of the tensordict's leaves and plain
numbers for the per-env values (:class:`ScalarOps`, with which the option formulas of ``esdrl.control.es_adaptive``
run unchanged); the lean path's n parameters go through the compiled kernel of :mod:`esdrl.control.es_kernel`.

At batch 1 a torch operation costs a few µs of dispatch whatever its size, and a ``TensorDict`` get or set
with validation a few more; one ES update needs ~20 of them. :class:`NumpyIO` reaches the tensordict's leaves
without re-validating what is already valid.
Only the small set of operations below is used. The basic arithmetic is IEEE-exact on every backend; float64
``cos`` (numpy's, the C library's) and torch's fused ``add(alpha=)`` when k·y is not exact in float64 can differ
from torch's by one ulp (measured: ~0.2 % of cos values), which the float32 rounding of the dither hides except
with probability ~2⁻²⁹ per value; the tests compare the two paths bit for bit over 200 steps of 22 parameters."""

from __future__ import annotations

import math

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
    def all_finite(x) -> bool:
        """Whether every value is finite: one sum, and the elementwise test only where the sum is not finite (a
        value that is not, or an overflow)."""
        return bool(torch.isfinite(x.sum())) or bool(torch.isfinite(x).all())

    @staticmethod
    def uniform(x) -> bool:
        """Whether all elements are equal."""
        return bool(x.amin() == x.amax())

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

    cat = staticmethod(lambda xs: np.concatenate(xs, axis=-1))
    row_all = staticmethod(lambda x: x.all(-1, keepdims=True))
    true_like = staticmethod(lambda x: np.ones(x.shape, dtype=bool))

    @staticmethod
    def all(x) -> bool:
        return bool(np.logical_and.reduce(x, axis=None))  # the ufunc itself: ndarray.all's wrapper costs µs

    @staticmethod
    def where_all(mask_rows) -> list[int]:
        return np.flatnonzero(mask_rows.reshape(-1)).tolist()


class ScalarOps:
    """The operations on one env's per-env values (cost, clock, amplitude, statistics) as numbers: Python or
    numpy float64, and numpy.float32 where the batched path is float32 (numpy scalars round as its arrays do)."""

    f32 = np.float32
    exp = math.exp  # the C library's, as the single-env formulas of es_adaptive
    abs = abs
    clamp_min = max
    clamp_max = min
    where = staticmethod(lambda condition, a, b: a if condition else b)
    clip = staticmethod(lambda x, lo, hi: type(x)(min(max(x, lo), hi)))  # float32 stays float32, as torch.clamp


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
    calls its public ``get``/``set`` end in; tensordict is pinned).

    One instance per module remembers the numpy view of the last leaf it wrote or read under each key: when the
    next call finds the same tensor object there (the module's own state, carried by the env), the view is
    reused instead of asking torch for a new one (``Tensor.numpy()`` costs a few µs). The view shares the tensor's
    memory, so an in-place change of the leaf is seen as well — unless the leaf's storage was moved since, as
    ``share_memory_()`` moves a tensor made from a numpy array: a leaf moved after this module read or wrote it
    is read from its old memory. Checking each leaf's ``data_ptr()`` would cost a call per leaf and step;
    TorchRL's ``ParallelEnv`` copies its input into shared buffers of its own (``update_``) rather than moving
    the policy's outputs."""

    ops = NumpyOps

    def __init__(self):
        self._views: dict = {}

    @staticmethod
    def leaf(tensordict: TensorDictBase, key: NestedKey):
        """The tensor under ``key``, or ``None``."""
        node = tensordict
        for part in (key,) if isinstance(key, str) else key:
            node = node._get_str(part, None)
            if node is None:
                return None
        return node

    def opt(self, tensordict: TensorDictBase, key: NestedKey):
        """The numpy view of the leaf under ``key``, or ``None``."""
        node = self.leaf(tensordict, key)
        return None if node is None else self._view(key, node)

    def get(self, tensordict: TensorDictBase, key: NestedKey):
        value = self.opt(tensordict, key)
        return tensordict.get(key) if value is None else value  # missing: the public get raises its KeyError

    def set(self, tensordict: TensorDictBase, key: NestedKey, value) -> torch.Tensor:
        """Store ``value`` (an array of this call) as a new leaf and return it as a tensor, which shares its
        memory."""
        tensor = torch.from_numpy(value)
        parts = (key,) if isinstance(key, str) else key
        parent = tensordict
        for part in parts[:-1]:
            parent = parent._get_str(part, None)
            if parent is None:
                tensordict.set(key, tensor)
                return tensor
        return self._store(parent, parts[-1], key, value, tensor)

    def state_get(self, tensordict: TensorDictBase, state: TensorDictBase, key: tuple):
        """:meth:`get` of a leaf of the sub-tensordict ``state`` at ``key[:-1]`` (the module's state leaves)."""
        node = state._get_str(key[-1], None)
        if node is None:
            return tensordict.get(key)  # the public get raises its KeyError
        return self._view(key, node)

    def state_scalar(self, state: TensorDictBase, key: tuple, shape: tuple, cell: tuple, dtype, value) -> None:
        """:meth:`state_set` of a new one-element leaf of ``shape`` holding ``value`` (a single env's per-env
        value; ``cell`` indexes its element — a set item costs less than ``fill``)."""
        array = np.empty(shape, dtype)
        array[cell] = value
        self.state_set(state, key, array)

    def state_flag(self, state: TensorDictBase, key: tuple, shape: tuple, cell: tuple, value: bool) -> None:
        """:meth:`state_scalar` of a bool leaf, except where the leaf already holds ``value`` in that shape: a flag
        seldom changes, and a leaf that keeps its value need not be created anew (at batch 1 that creation is most of
        the cost). The tensordict holds the same values either way."""
        node = state._get_str(key[-1], None)
        if node is not None and node.dtype == torch.bool and node.shape == shape:
            if bool(self._view(key, node)[cell]) == value:
                return
        self.state_scalar(state, key, shape, cell, np.bool_, value)

    def state_set(self, state: TensorDictBase, key: tuple, value, tensor: torch.Tensor | None = None) -> torch.Tensor:
        """:meth:`set` of a leaf of the sub-tensordict ``state`` at ``key[:-1]`` (``tensor``: the tensor of
        ``value`` that an earlier ``set`` made under another key)."""
        return self._store(state, key[-1], key, value, torch.from_numpy(value) if tensor is None else tensor)

    def _view(self, key: NestedKey, node: torch.Tensor):
        """The numpy view of ``node``, the leaf under ``key``: the one remembered if ``node`` is the tensor last
        seen there (written by this instance, or read and left in place)."""
        seen = self._views.get(key)
        if seen is not None and seen[0] is node:
            return seen[1]
        view = (node.detach() if node.requires_grad else node).numpy()  # ES never backpropagates
        self._views[key] = (node, view)
        return view

    def _store(self, parent: TensorDictBase, name: str, key: NestedKey, value, tensor: torch.Tensor) -> torch.Tensor:
        """Set ``tensor`` (which shares ``value``'s memory) as leaf ``name`` of ``parent`` and remember ``value``
        as its view."""
        parent._set_str(name, tensor, inplace=False, validated=True, non_blocking=False)
        self._views[key] = (tensor, value)
        return tensor
