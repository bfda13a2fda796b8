"""Shared figures: the supervisors' β(t) as the share of runs in ES mode."""

import numpy as np
import torch
from matplotlib.image import imread

from esdrl.harness import figures
from esdrl.harness.figures import plot_kv_solution
from esdrl.plants.lebt import load_lattice


def test_the_es_share_panel_counts_runs_with_beta_zero(tmp_path, monkeypatch):
    drawn = {}
    monkeypatch.setattr(figures.plt.Axes, "plot", lambda ax, x, y, **kw: drawn.setdefault(kw["label"], (x, y)))
    beta = torch.tensor([[1.0, 0.0, 0.0], [1.0, 1.0, 0.0]])  # 2 runs x 3 steps
    path = figures.plot_es_share({"esdrl": beta}, tmp_path / "beta.png", "caption", dt=0.5)
    x, share = drawn["esdrl"]
    assert share.tolist() == [0.0, 0.5, 1.0] and x.tolist() == [0.5, 1.0, 1.5]
    assert path.read_bytes()[:4] == b"\x89PNG"


def test_writes_a_png_for_nominal_shifted_and_failed_settings(tmp_path):
    lat = load_lattice()
    shift = np.zeros(22)
    shift[lat.quad_index("Q10")] = 0.15
    for name, g, s in (
        ("nominal", lat.quad_nominal, None),
        ("shifted", lat.quad_nominal, shift),
        ("lost", np.zeros(22), None),
    ):
        path = plot_kv_solution(lat, g, None, tmp_path / "sub" / f"{name}.png", quad_shift=s)
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        img = imread(path)
        assert img.shape[:2] == (660, 1200)  # 10 x 5.5 in at 120 dpi
        assert img[..., :3].std() > 0.05  # not blank


def test_the_training_curves_draw_each_actors_reward_and_the_held_out_score(tmp_path, monkeypatch):
    drawn = []
    monkeypatch.setattr(figures.plt.Axes, "plot", lambda ax, x, y, *a, **kw: drawn.append((list(x), list(y))))
    one = {("train", "reward"): [(1000, 0.5), (2000, 0.7)], ("train", "loss_value"): [(2000, 0.1)]}
    held = {**one, ("heldout", "success_rate"): [(2000, 0.9)]}
    path = figures.plot_training_curves({"a": {"seed0": one, "seed1": one}, "b": {"": held}}, tmp_path / "c.png")
    assert drawn.count(([1.0, 2.0], [0.5, 0.7])) == 3  # the reward of three actors, steps in thousands
    assert ([2.0], [0.9]) in drawn and drawn.count(([2.0], [0.1])) == 3
    assert path.read_bytes()[:4] == b"\x89PNG"
