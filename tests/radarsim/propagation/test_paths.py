"""The ``Paths`` record: selection and concatenation keep every per-path array, and the
closed-form point-target paths."""

from dataclasses import fields

import numpy as np
import pytest

from radarsim.constants import SPEED_OF_LIGHT_M_PER_S
from radarsim.propagation.paths import Paths, point_target_paths

WAVELENGTH_M = SPEED_OF_LIGHT_M_PER_S / 77e9


def random_paths(rng: np.random.Generator, n: int) -> Paths:
    departure = rng.normal(size=(n, 3))
    return Paths(rng.uniform(1, 20, n), rng.normal(size=n) + 1j * rng.normal(size=n),
                 departure / np.linalg.norm(departure, axis=1, keepdims=True), -departure / 2,
                 rng.normal(size=n), rng.integers(1, 4, n))


def assert_same(a: Paths, b: Paths) -> None:
    for f in fields(Paths):
        assert np.array_equal(getattr(a, f.name), getattr(b, f.name)), f.name
        assert getattr(a, f.name).dtype == getattr(b, f.name).dtype, f.name


def test_select_keeps_every_field_of_the_chosen_paths(np_rng):
    paths = random_paths(np_rng, 50)
    mask = paths.bounces > 1
    chosen = paths.select(mask)
    assert len(chosen) == mask.sum()
    for f in fields(Paths):
        assert np.array_equal(getattr(chosen, f.name), getattr(paths, f.name)[mask]), f.name
    assert_same(paths.select(np.arange(len(paths))), paths)
    assert len(paths.select(np.zeros(len(paths), dtype=bool))) == 0


def test_concatenate_inverts_a_split(np_rng):
    paths = random_paths(np_rng, 40)
    single = paths.bounces <= 1
    order = np.concatenate([np.nonzero(single)[0], np.nonzero(~single)[0]])
    assert_same(Paths.concatenate([paths.select(single), paths.select(~single)]), paths.select(order))


def test_empty_paths_and_defaults():
    empty = Paths.empty()
    assert len(empty) == 0 and empty.departure.shape == (0, 3) and empty.bounces.dtype == np.int32
    one = Paths([4.0], [1.0], [[1.0, 0, 0]], [[1.0, 0, 0]])
    assert one.length_rate_m_per_s.tolist() == [0.0] and one.bounces.tolist() == [1]


def test_point_target_paths_follow_the_radar_equation():
    """|a|² = λ²σ/((4π)³R⁴), L = 2R, L̇ = 2·v·û (negative when closing)."""
    paths = point_target_paths([[3.0, 4.0, 0.0]], 2.0, WAVELENGTH_M, [[-1.0, 0.0, 0.0]])
    assert paths.length_m[0] == pytest.approx(10.0)
    assert np.abs(paths.amplitude[0]) ** 2 == pytest.approx(WAVELENGTH_M**2 * 2.0 / ((4 * np.pi) ** 3 * 5.0**4))
    assert paths.length_rate_m_per_s[0] == pytest.approx(2 * -1.0 * 3.0 / 5.0)
    assert np.allclose(paths.departure, [[0.6, 0.8, 0.0]]) and np.allclose(paths.arrival, paths.departure)
