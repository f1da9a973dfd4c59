"""Multipath labels against closed forms: for paths that share one geometry, the single- and
multi-bounce heatmaps are the same response scaled by their amplitudes, so the share of every
bin is |a_multi|² / (|a_single|² + |a_multi|²) and the label is uint8(share × 255)."""

import numpy as np
import pytest

from radarsim.propagation.paths import Paths
from radarsim.radar.dsp import frame_to_radarhd_image, range_azimuth_heatmap
from radarsim.radar.labels import multipath_label_image, multipath_share_heatmap, split_signals
from tests.radarsim.radar.point_targets import clean, polar, target

LABEL_TOL = 1  # uint8 levels: floor(share × 255) on a share rounded to float64
SIGNAL_RTOL = 1e-9  # the split is linear; only summation order differs


def with_bounces(paths: Paths, bounces: int) -> Paths:
    return Paths(paths.length_m, paths.amplitude, paths.departure, paths.arrival, paths.length_rate_m_per_s,
                 np.full(len(paths), bounces))


def label_and_kept(paths: Paths) -> tuple[np.ndarray, np.ndarray]:
    """The label image and the pixels the radar image keeps (a share of 1 everywhere written with
    the same binning)."""
    synth = clean()
    heatmap = range_azimuth_heatmap(synth.frame(paths))
    label = multipath_label_image(heatmap, multipath_share_heatmap(synth, paths))
    return label, multipath_label_image(heatmap, np.ones_like(heatmap)) > 0


@pytest.mark.parametrize("multi_share", [0.0, 0.25, 0.5, 0.75, 1.0])
def test_share_of_coincident_single_and_multi_bounce_paths_is_their_power_ratio(multi_share):
    """0 for single-bounce paths only, 255 for a pure two-bounce path, ~127 for an equal pair."""
    geometry = target(*polar(4.0, 20.0))
    parts = [with_bounces(geometry, 1), with_bounces(geometry, 2)]
    parts[0].amplitude *= np.sqrt(1 - multi_share)
    parts[1].amplitude *= np.sqrt(multi_share)
    label, kept = label_and_kept(Paths.concatenate([p for p in parts if np.all(p.amplitude != 0)]))
    assert kept.sum() > 10
    assert np.all(np.abs(label[kept].astype(int) - int(multi_share * 255)) <= LABEL_TOL)
    assert np.all(label[~kept] == 0)  # only the pixels the radar image fills are labelled


def test_separate_targets_keep_their_own_labels():
    """A single-bounce target and a far weaker two-bounce one 2 m behind: the direct target's
    pixel is labelled single, the ghost's pixel multipath."""
    direct, ghost = target(*polar(3.0, -10.0)), with_bounces(target(*polar(5.0, 10.0)), 2)
    ghost.amplitude *= 0.5
    paths = Paths.concatenate([direct, ghost])
    label, kept = label_and_kept(paths)
    image = frame_to_radarhd_image(clean().frame(paths))
    assert label[np.unravel_index(np.argmax(image), image.shape)] <= LABEL_TOL
    rows = np.searchsorted(np.linspace(0, 10.8, 256), 5.0)
    ghost_pixels = label[rows - 1:rows + 2] * kept[rows - 1:rows + 2]
    assert ghost_pixels.max() >= 200


def test_split_signals_add_up_to_the_signal_of_all_paths():
    paths = Paths.concatenate([target(3.0, 1.0), with_bounces(target(6.0, -1.0, rcs=0.3), 2),
                               with_bounces(target(4.5, 0.5), 3)])
    synth = clean()
    single, multi = split_signals(synth, paths)
    whole = synth.signal(paths, "first_loop")
    assert np.allclose(single + multi, whole, rtol=0, atol=SIGNAL_RTOL * np.abs(whole).max())
    assert np.allclose(single, synth.signal(paths.select(paths.bounces <= 1), "first_loop"))


def test_azimuth_only_signals_leave_the_elevation_chirp_empty_and_the_heatmaps_unchanged():
    paths = Paths.concatenate([target(3.0, 1.0, z=0.4), with_bounces(target(6.0, -1.0, rcs=0.3), 2)])
    synth = clean()
    full = split_signals(synth, paths)
    lean = split_signals(synth, paths, azimuth_only=True)
    for f, a in zip(full, lean, strict=True):
        assert np.array_equal(a[[0, 2]], f[[0, 2]])  # TX0 and TX2 (tx_order 0, 1, 2)
        assert np.all(a[1] == 0) and np.abs(f[1]).max() > 0
        assert np.array_equal(range_azimuth_heatmap(a), range_azimuth_heatmap(f))
