"""Shared figures: the supervisors' β(t) as the share of runs in ES mode."""

import torch

from esdrl.harness import figures


def test_the_es_share_panel_counts_runs_with_beta_zero(tmp_path, monkeypatch):
    drawn = {}
    monkeypatch.setattr(figures.plt.Axes, "plot", lambda ax, x, y, **kw: drawn.setdefault(kw["label"], (x, y)))
    beta = torch.tensor([[1.0, 0.0, 0.0], [1.0, 1.0, 0.0]])  # 2 runs x 3 steps
    path = figures.plot_es_share({"esdrl": beta}, tmp_path / "beta.png", "caption", dt=0.5)
    x, share = drawn["esdrl"]
    assert share.tolist() == [0.0, 0.5, 1.0] and x.tolist() == [0.5, 1.0, 1.5]
    assert path.read_bytes()[:4] == b"\x89PNG"
