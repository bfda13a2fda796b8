"""Fused rollouts: the closed loop of a small plant and its controller on plain tensors, the same numbers as the
tensordict path (:func:`esdrl.harness.evaluation.run_closed_loop`) in a fraction of its time. ``scalar``: the 1-D
plant under the hybrid chain (Fig. 1), and the driver of every fused loop; ``lebt``: the LEBT under its magnet
perturbation and drift, with the robustness study's controllers (Fig. combined)."""

from esdrl.fused.scalar import NotFusable, closed_loop, fusable, fused_closed_loop

__all__ = ["NotFusable", "closed_loop", "fusable", "fused_closed_loop"]
