"""The record of one frame's propagation paths (what the tracer produces and the FMCW synthesis
consumes), and closed-form paths of point scatterers."""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np


@dataclass
class Paths:
    """Propagation paths of one frame, from the radar's reference point (RX0) and back.

    Attributes:
        length_m: total path length [m], ``[p]``.
        amplitude: complex field ratio without antenna gains, ``[p]`` (|a|² = P_rx / (P_tx·G_t·G_r)).
        departure: unit vectors from the radar towards the first interaction, ``[p, 3]``.
        arrival: unit vectors from the radar towards the last interaction, ``[p, 3]``.
        length_rate_m_per_s: dL/dt [m/s], ``[p]``; −2·v for a monostatic target closing at v.
        bounces: interactions before the return, ``[p]`` (1 = direct backscatter).
    """

    length_m: np.ndarray
    amplitude: np.ndarray
    departure: np.ndarray
    arrival: np.ndarray
    length_rate_m_per_s: np.ndarray | None = None
    bounces: np.ndarray | None = None

    def __post_init__(self) -> None:
        self.length_m = np.atleast_1d(np.asarray(self.length_m, dtype=np.float64))
        n = len(self.length_m)
        self.amplitude = np.broadcast_to(np.asarray(self.amplitude, dtype=np.complex128), (n,)).copy()
        self.departure = np.asarray(self.departure, dtype=np.float64).reshape(n, 3)
        self.arrival = np.asarray(self.arrival, dtype=np.float64).reshape(n, 3)
        rate = np.zeros(n) if self.length_rate_m_per_s is None else self.length_rate_m_per_s
        self.length_rate_m_per_s = np.broadcast_to(np.asarray(rate, dtype=np.float64), (n,)).copy()
        bounces = np.ones(n, dtype=np.int32) if self.bounces is None else self.bounces
        self.bounces = np.broadcast_to(np.asarray(bounces, dtype=np.int32), (n,)).copy()

    def __len__(self) -> int:
        return len(self.length_m)

    @classmethod
    def empty(cls) -> Paths:
        """No paths (a frame that sees nothing)."""
        return cls(np.zeros(0), np.zeros(0), np.zeros((0, 3)), np.zeros((0, 3)))

    def _arrays(self) -> tuple[np.ndarray, ...]:
        """Every per-path array, in the constructor's order (the dataclass fields are the one list)."""
        return tuple(getattr(self, f.name) for f in fields(self))

    def select(self, mask: np.ndarray) -> Paths:
        """The paths where ``mask [p]`` (boolean or indices) holds, or a ``slice`` of them (views where
        the constructor need not copy)."""
        return type(self)(*(array[mask] for array in self._arrays()))

    @classmethod
    def concatenate(cls, parts: list[Paths]) -> Paths:
        return cls(*(np.concatenate(arrays) for arrays in zip(*(p._arrays() for p in parts), strict=True)))


def point_target_paths(positions_m: np.ndarray, rcs_m2: np.ndarray | float, wavelength_m: float,
                       velocities_m_per_s: np.ndarray | None = None) -> Paths:
    """Monostatic point scatterers at ``positions_m [n, 3]`` with radar cross-section ``rcs_m2``:
    |a|² = λ² σ / ((4π)³ R⁴), L = 2R, L̇ = 2·(v·û)."""
    positions = np.atleast_2d(np.asarray(positions_m, dtype=np.float64))
    r = np.linalg.norm(positions, axis=1)
    u = positions / r[:, None]
    amplitude = np.sqrt(wavelength_m**2 * np.asarray(rcs_m2, dtype=np.float64) / ((4 * np.pi) ** 3 * r**4))
    rate = None
    if velocities_m_per_s is not None:
        rate = 2 * np.sum(np.atleast_2d(velocities_m_per_s) * u, axis=1)
    return Paths(2 * r, amplitude, u, u, rate)


