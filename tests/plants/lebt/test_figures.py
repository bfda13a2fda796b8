"""The "Solutions of the KV equations" figure."""

import numpy as np
from matplotlib.image import imread

from esdrl.plants.lebt import load_lattice
from esdrl.plants.lebt.figures import plot_kv_solution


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
