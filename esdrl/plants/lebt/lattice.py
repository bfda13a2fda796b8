"""The LEBT lattice: beam, grid, aperture and the 22 quadrupoles, loaded from ``conf/lebt/lattice.yaml``.

Also the paper's G-map (eq. G-map), ``G(z; u) = sum_i u_i sigma_i 1[z_i, z_i + l_i](z)``, in the two forms the
rest of the package needs: per-quad focusing strengths for the integrator (``quad_focusing``) and the signed
gradient profile sampled on a z grid for figures (``gradient_profile``).

Units are SI throughout: metres, radians, T/m, T m.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from scipy import constants

from esdrl.errors import UserError
from esdrl.resources import CONF_DIR


class LatticeError(UserError, ValueError):
    """A lattice file or value that cannot describe a beamline: the message names the field."""


DEFAULT_LATTICE_PATH = CONF_DIR / "lebt" / "lattice.yaml"


@dataclass(frozen=True)
class Lattice:
    """Beam, grid and quadrupole data of the LEBT (all arrays read-only).

    ``K`` is the perveance coefficient of ``K/(X+Y)`` as written in eq. kvx/kvy; ``eps_x``, ``eps_y`` are the
    emittances in those equations; ``brho`` the magnetic rigidity, so ``kappa = G / brho`` (1/m^2).
    ``init_nominal/low/high`` are (X, Y, X', Y') at z = 0. Quad ``i`` occupies ``[start[i], start[i] + length[i]]``
    and focuses in x when ``sigma[i] = +1``.
    """

    brho: float
    K: float
    eps_x: float
    eps_y: float
    z: np.ndarray
    r_max: float
    init_nominal: np.ndarray
    init_low: np.ndarray
    init_high: np.ndarray
    gradient_limits: tuple[float, float]
    quad_names: tuple[str, ...]
    quad_start: np.ndarray
    quad_length: np.ndarray
    quad_sigma: np.ndarray
    quad_nominal: np.ndarray

    def __post_init__(self):
        for name in ("brho", "eps_x", "eps_y", "r_max"):
            _positive(getattr(self, name), f"Lattice.{name}")
        if not np.isfinite(self.K) or self.K < 0.0:
            raise LatticeError(f"Lattice.K: must be finite and >= 0, got {self.K!r}")

    @property
    def z_max(self) -> float:
        return float(self.z[-1])

    @property
    def n_points(self) -> int:
        return int(self.z.size)

    @property
    def dz(self) -> float:
        return float(self.z[1] - self.z[0])

    @property
    def n_quads(self) -> int:
        return len(self.quad_names)

    def quad_index(self, name: str) -> int:
        """Index of the quad called ``name`` (e.g. ``"Q10"`` -> 9)."""
        try:
            return self.quad_names.index(name)
        except ValueError:
            raise LatticeError(f"quads: no quad named {name!r}; names are {', '.join(self.quad_names)}") from None


SPECIES = {"H+": ("proton mass energy equivalent in MeV", 1)}
"""Ion species: (scipy.constants name of the rest energy, charge in units of e)."""


def beam_constants(species: str, kinetic_energy_MeV: float, current_A: float) -> tuple[float, float]:
    """(Bρ [T m], K) of a beam: Bρ = γβ m c / (q e) and K = 4 I / (I0 β³ γ³) with I0 = 4π ε0 m c³ / (q e) — the
    coefficient of K/(X + Y) in eq. kvx/kvy, twice Reiser's generalised perveance (physical constants from
    ``scipy.constants``)."""
    if species not in SPECIES:
        raise LatticeError(f"beam.species: {species!r} is not known; allowed: {sorted(SPECIES)}")
    rest_name, charge = SPECIES[species]
    rest_MeV = constants.physical_constants[rest_name][0]
    mass = rest_MeV * 1e6 * constants.e / constants.c**2
    gamma = 1.0 + _positive(kinetic_energy_MeV, "beam.kinetic_energy_MeV") / rest_MeV
    beta = np.sqrt(1.0 - 1.0 / gamma**2)
    brho = gamma * beta * mass * constants.c / (charge * constants.e)
    current = float(current_A)
    if not np.isfinite(current) or current < 0.0:
        raise LatticeError(f"beam.current_A: must be finite and >= 0, got {current_A!r}")
    i0 = 4.0 * np.pi * constants.epsilon_0 * mass * constants.c**3 / (charge * constants.e)
    return float(brho), float(4.0 * current / (i0 * beta**3 * gamma**3))


def _field(mapping: Any, key: str, where: str) -> Any:
    if not isinstance(mapping, dict) or key not in mapping:
        raise LatticeError(f"{where}.{key}: missing (required field)")
    return mapping[key]


def _positive(value: Any, name: str) -> float:
    v = float(value)
    if not np.isfinite(v) or v <= 0.0:
        raise LatticeError(f"{name}: must be a finite number > 0, got {value!r}")
    return v


def _vector4(value: Any, name: str) -> np.ndarray:
    v = np.asarray(value, dtype=np.float64)
    if v.shape != (4,) or not np.all(np.isfinite(v)):
        raise LatticeError(f"{name}: must be 4 finite numbers [X, Y, X', Y'] (m, m, rad, rad), got {value!r}")
    return v


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a)
    a.setflags(write=False)
    return a


def _parse_initial_condition(ic: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    nominal, low, high = (
        _vector4(_field(ic, k, "initial_condition"), f"initial_condition.{k}") for k in ("nominal", "low", "high")
    )
    if low[0] <= 0.0 or low[1] <= 0.0:
        raise LatticeError(f"initial_condition.low: X and Y must be > 0, got {low.tolist()}")
    if np.any(low > nominal) or np.any(nominal > high):
        raise LatticeError(
            "initial_condition: must satisfy low <= nominal <= high element-wise, got "
            f"low={low.tolist()}, nominal={nominal.tolist()}, high={high.tolist()}"
        )
    return nominal, low, high


def _parse_quads(rows: Any, z_max: float, limits: tuple[float, float]) -> dict[str, Any]:
    if not isinstance(rows, list) or not rows:
        raise LatticeError("quads: must be a non-empty list of [name, start_m, length_m, sigma, nominal_T_per_m]")
    names, start, length, sigma, nominal = [], [], [], [], []
    for i, row in enumerate(rows):
        if not isinstance(row, (list, tuple)) or len(row) != 5:
            raise LatticeError(f"quads[{i}]: must be [name, start_m, length_m, sigma, nominal_T_per_m], got {row!r}")
        name, s, ell, sg, g = row
        name = str(name)
        if name in names:
            raise LatticeError(f"quads[{i}].name: duplicate name {name!r}")
        s = float(s)
        if not np.isfinite(s) or s < 0.0:
            raise LatticeError(f"quads[{i}] ({name}).start: must be finite and >= 0, got {row[1]!r}")
        ell = _positive(ell, f"quads[{i}] ({name}).length")
        if s + ell > z_max:
            raise LatticeError(f"quads[{i}] ({name}): ends at {s + ell} m, beyond grid.z_max_m = {z_max} m")
        if sg not in (1, -1):
            raise LatticeError(f"quads[{i}] ({name}).sigma: must be +1 or -1, got {sg!r}")
        g = float(g)
        if not (limits[0] <= g <= limits[1]):
            raise LatticeError(
                f"quads[{i}] ({name}).nominal: must lie in gradient_limits_T_per_m {list(limits)}, got {row[4]!r}"
            )
        if names and s < start[-1] + length[-1]:
            raise LatticeError(
                f"quads[{i}] ({name}): starts at {s} m, before the previous quad {names[-1]} ends at "
                f"{start[-1] + length[-1]} m; quads must be listed in order and must not overlap"
            )
        names.append(name), start.append(s), length.append(ell), sigma.append(float(sg)), nominal.append(g)
    return dict(
        quad_names=tuple(names),
        quad_start=_readonly(np.array(start)),
        quad_length=_readonly(np.array(length)),
        quad_sigma=_readonly(np.array(sigma)),
        quad_nominal=_readonly(np.array(nominal)),
    )


def lattice_from_dict(cfg: dict[str, Any]) -> Lattice:
    """Build and validate a ``Lattice`` from the parsed YAML mapping (same layout as conf/lebt/lattice.yaml)."""
    beam = _field(cfg, "beam", "lattice")
    grid = _field(cfg, "grid", "lattice")
    z_max = _positive(_field(grid, "z_max_m", "grid"), "grid.z_max_m")
    n_points = _field(grid, "n_points", "grid")
    if isinstance(n_points, bool) or not isinstance(n_points, int) or n_points < 2:
        raise LatticeError(f"grid.n_points: must be an integer >= 2, got {n_points!r}")
    brho, K = beam_constants(
        str(_field(beam, "species", "beam")),
        _field(beam, "kinetic_energy_MeV", "beam"),
        _field(beam, "current_A", "beam"),
    )
    limits = _field(cfg, "gradient_limits_T_per_m", "lattice")
    if (
        not isinstance(limits, (list, tuple))
        or len(limits) != 2
        or not all(np.isfinite(limits))
        or not 0.0 <= limits[0] < limits[1]
    ):
        raise LatticeError(f"gradient_limits_T_per_m: must be [low, high] with 0 <= low < high, got {limits!r}")
    limits = (float(limits[0]), float(limits[1]))
    nominal, low, high = _parse_initial_condition(_field(cfg, "initial_condition", "lattice"))
    return Lattice(
        brho=brho,
        K=K,
        eps_x=_positive(_field(beam, "emittance_x_m_rad", "beam"), "beam.emittance_x_m_rad"),
        eps_y=_positive(_field(beam, "emittance_y_m_rad", "beam"), "beam.emittance_y_m_rad"),
        z=_readonly(np.linspace(0.0, z_max, n_points)),
        r_max=_positive(_field(cfg, "aperture_r_max_m", "lattice"), "aperture_r_max_m"),
        init_nominal=_readonly(nominal),
        init_low=_readonly(low),
        init_high=_readonly(high),
        gradient_limits=limits,
        **_parse_quads(_field(cfg, "quads", "lattice"), z_max, limits),
    )


def load_lattice(path: str | Path | None = None) -> Lattice:
    """Load and validate a lattice YAML file (default: the repository's conf/lebt/lattice.yaml)."""
    path = Path(path) if path is not None else DEFAULT_LATTICE_PATH
    with open(path) as f:
        cfg = yaml.safe_load(f)
    return lattice_from_dict(cfg)


def _per_env(a: Any, n: int, name: str, batch: int | None = None) -> np.ndarray:
    """``a`` as a C-contiguous float64 (B, n) array; a 1-D ``(n,)`` input is one env (or broadcast to ``batch``)."""
    a = np.asarray(a, dtype=np.float64)
    if a.ndim == 1:
        a = a[None, :]
    if a.ndim != 2 or a.shape[1] != n:
        raise LatticeError(f"{name}: must have shape (B, {n}) or ({n},), got {a.shape}")
    if batch is not None and a.shape[0] != batch:
        if a.shape[0] != 1:
            raise LatticeError(f"{name}: batch size {a.shape[0]} does not match {batch}")
        a = np.broadcast_to(a, (batch, n))
    if not np.all(np.isfinite(a)):
        raise LatticeError(f"{name}: must be finite")
    return np.ascontiguousarray(a)


def _check_shifted(lattice: Lattice, q_start: np.ndarray, q_end: np.ndarray) -> None:
    """Shifted quads must stay on the grid [0, z_max] and in order without overlapping."""
    off = (q_start < 0.0) | (q_end > lattice.z_max)
    overlap = q_start[:, 1:] < q_end[:, :-1]
    if off.any():
        env, i = map(int, np.argwhere(off)[0])
        raise LatticeError(
            f"quad_shift: env {env} moves {lattice.quad_names[i]} to [{q_start[env, i]:.4f}, "
            f"{q_end[env, i]:.4f}] m; allowed: shifts that keep every quad inside [0, {lattice.z_max}] m"
        )
    if overlap.any():
        env, i = map(int, np.argwhere(overlap)[0])
        a, b = lattice.quad_names[i], lattice.quad_names[i + 1]
        raise LatticeError(
            f"quad_shift: env {env} makes {a} [{q_start[env, i]:.4f}, {q_end[env, i]:.4f}] m and {b} "
            f"[{q_start[env, i + 1]:.4f}, {q_end[env, i + 1]:.4f}] m overlap; allowed: shifts that "
            "keep the quads in order and apart"
        )


def quad_focusing(lattice: Lattice, gradients: Any, quad_shift: Any = None) -> tuple[np.ndarray, ...]:
    """Per-env quad edges and focusing strengths for the integrator (eq. G-map with kappa = G/(B rho)).

    ``gradients`` (B, 22) or (22,) are magnitudes in T/m (polarity comes from ``sigma``); ``quad_shift``
    (B, 22) or (22,), metres, moves each quad's start (the paper's geometric drift of Q10), default none.
    Returns ``(q_start, q_end, kx, ky)``, each (B, 22) float64, with ``kx = sigma u / brho`` the coefficient of
    ``-X`` in eq. kvx and ``ky = -kx`` the coefficient of ``-Y`` in eq. kvy.
    """
    u = _per_env(gradients, lattice.n_quads, "gradients")
    b = u.shape[0]
    shift = (
        np.zeros((b, lattice.n_quads))
        if quad_shift is None
        else _per_env(quad_shift, lattice.n_quads, "quad_shift", batch=b)
    )
    q_start = lattice.quad_start[None, :] + shift
    q_end = q_start + lattice.quad_length[None, :]
    if quad_shift is not None:
        _check_shifted(lattice, q_start, q_end)
    kx = u * (lattice.quad_sigma / lattice.brho)[None, :]
    return q_start, q_end, kx, np.ascontiguousarray(-kx)


def gradient_profile(lattice: Lattice, gradients: Any, z: Any, quad_shift: Any = None) -> np.ndarray:
    """Signed gradient G(z; u) in T/m at the points ``z`` for one setting (eq. G-map), shape ``z.shape``."""
    u = _per_env(gradients, lattice.n_quads, "gradients")
    if u.shape[0] != 1:
        raise LatticeError(f"gradients: gradient_profile takes one setting, got batch {u.shape[0]}")
    q_start, q_end, kx, _ = quad_focusing(lattice, u, quad_shift)
    z = np.asarray(z, dtype=np.float64)
    inside = (z[..., None] >= q_start[0]) & (z[..., None] <= q_end[0])
    return (inside * (kx[0] * lattice.brho)).sum(axis=-1)
