"""Running observation normalisation with clipping (not in the paper; the recipe known to learn the Fetch tasks,
Andrychowicz et al. 2017, OpenAI baselines' ``Normalizer``).

    ŝ = clip((s − μ) / max(σ, ε), −c, c)

μ and σ are the mean and standard deviation of every raw observation the trainer has stored so far, merged batch by
batch in float64 (Chan et al.'s parallel update of count, mean and M2), so the order of batches changes nothing
but rounding. The replay buffer keeps raw observations and the agent normalises each sampled batch with the
statistics of the moment, as baselines does; the collector's policy normalises with the same module.
"""

from __future__ import annotations

import torch
from torch import nn

from esdrl.errors import ConfigError


class RunningObsNorm(nn.Module):
    """ŝ = clip((s − μ)/max(σ, ε), ±clip) over the last dim of ``s``; :meth:`update` folds raw observations in.

    Before the first update μ = 0 and σ = 1 (the identity, up to the clip). All statistics are buffers, so they
    travel with ``state_dict`` (checkpoints, the shipped actor) and with ``TensorDict.from_module`` (the
    pipelined collector's weight sync).
    """

    def __init__(self, dim: int, clip: float = 5.0, eps: float = 1e-2):
        super().__init__()
        if int(dim) < 1:
            raise ConfigError(owner="RunningObsNorm", field="dim", value=dim, allowed="an integer ≥ 1")
        if not clip > 0:
            raise ConfigError(owner="RunningObsNorm", field="clip", value=clip, allowed="a number > 0")
        if not eps > 0:
            raise ConfigError(owner="RunningObsNorm", field="eps", value=eps, allowed="a number > 0")
        self.clip, self.eps = float(clip), float(eps)
        self.register_buffer("count", torch.zeros((), dtype=torch.float64))
        self.register_buffer("mean", torch.zeros(int(dim), dtype=torch.float64))
        self.register_buffer("m2", torch.zeros(int(dim), dtype=torch.float64))
        self.register_buffer("loc", torch.zeros(int(dim)))
        self.register_buffer("scale", torch.ones(int(dim)))

    @torch.no_grad()
    def update(self, obs: torch.Tensor) -> None:
        """Fold the raw observations ``obs`` (``(..., dim)``; non-finite rows are skipped) into μ and σ."""
        flat = obs.detach().reshape(-1, self.mean.shape[0]).double()
        flat = flat[torch.isfinite(flat).all(-1)]
        n = flat.shape[0]
        if n == 0:
            return
        batch_mean = flat.mean(0)
        batch_m2 = ((flat - batch_mean) ** 2).sum(0)
        total = self.count + n
        delta = batch_mean - self.mean
        self.mean += delta * (n / total)
        self.m2 += batch_m2 + delta**2 * (self.count * n / total)
        self.count.copy_(total)
        self.loc.copy_(self.mean)
        self.scale.copy_((self.m2 / self.count).sqrt().clamp_min(self.eps))

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return ((obs - self.loc) / self.scale).clamp(-self.clip, self.clip)

    def extra_repr(self) -> str:
        return f"dim={self.mean.shape[0]}, clip={self.clip}, eps={self.eps}"
