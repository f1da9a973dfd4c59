"""Dataset statistics on datasets whose answers are known: pixel counts, occupancy, and zero
distance between a dataset and itself."""

import numpy as np
import pytest

from radarapps.analysis.statistics import compare_statistics, frame_statistics, summarise_statistics
from radarcore.data import RadarHDDataset, write_png
from radarcore.layout import frame_path

RANGE_BIN_M = 10.8 / 255  #: spacing of the 256-row range grid [m]


def _dataset(root, radar_row: int, frames: int = 4):
    """Radar frames with one bright row (``radar_row``, all 64 columns), lidar frames with 10 pixels."""
    for i in range(frames):
        radar = np.zeros((256, 64), np.uint8)
        radar[radar_row] = 200
        lidar = np.zeros((256, 512), np.uint8)
        lidar[100, :10] = 255
        write_png(frame_path(root, "radar", "1", i), radar)
        write_png(frame_path(root, "lidar", "1", i), lidar)
    return RadarHDDataset.open(root)


def test_counts_and_occupancy_of_a_known_dataset(tmp_path):
    stats = frame_statistics(_dataset(tmp_path / "a", radar_row=50), every=2)
    assert stats["frames"] == 2  # frames 0 and 2
    assert np.all(stats["radar_nonzero"] == 64) and np.all(stats["lidar_nonzero"] == 10)
    assert stats["radar_range_occupancy"][50] == 1.0 and stats["radar_range_occupancy"].sum() == 1.0
    assert np.all(stats["radar_azimuth_occupancy"] == 1 / 256)
    summary = summarise_statistics(stats)
    assert summary["radar_mean_range_m"] == pytest.approx(50 * RANGE_BIN_M)
    # the one lit row (level 200, 2.12 m) is its band's brightest: 26.02 dB × (200/255 − 1) below the
    # frame's peak, which it is itself (a single-level frame maps its level to 255 in a real image;
    # the statistic reads the level as drawn); every other band unlit
    levels = np.array(summary["band_levels_db_median"])
    lit_band = int(np.searchsorted(summary["level_bands_m"], 50 * RANGE_BIN_M, side="right")) - 1
    assert levels[lit_band] == pytest.approx(20 * np.log10(0.05) * (1 - 200 / 255), abs=0.01)
    assert np.all(np.delete(levels, lit_band) == -30.0)


def test_distances_are_zero_to_itself_and_grow_with_a_range_shift(tmp_path):
    a = frame_statistics(_dataset(tmp_path / "a", radar_row=50))
    b = frame_statistics(_dataset(tmp_path / "b", radar_row=60))
    same = compare_statistics(a, a)
    assert all(v == 1.0 if k.endswith("_ratio") else abs(v) < 1e-12 for k, v in same.items())
    assert compare_statistics(a, b)["radar_range_emd_m"] == pytest.approx(10 * RANGE_BIN_M, rel=1e-6)


def test_frame_structure_of_a_drawn_image():
    from radarapps.analysis.statistics import frame_structure

    image = np.zeros((256, 64), np.uint8)
    image[10:13, 5:9] = 100  # blob 1: 3 rows × 4 columns = 12 px
    image[50, 20:24] = 200  # blob 2: 1 × 4 = 4 px
    image[51, 30] = 250  # blob 3: a single pixel (diagonal neighbours are separate: 4-connected)
    image[52, 31] = 250  # blob 4
    image[100:103, :] = 50  # a band of 3 fully lit rows: one range band, one blob of 192 px
    image[200, :12] = 50  # 12 of 64 columns: below the 25 % band share, a blob of 12 px
    s = frame_structure(image)
    assert s["blobs"] == 6
    assert s["blob_area_px"] == np.median([12, 4, 1, 1, 192, 12])
    assert s["blob_width_columns"] == np.median([4, 4, 1, 1, 64, 12])
    assert s["blob_range_extent_rows"] == np.median([3, 1, 1, 1, 3, 1])
    assert s["range_bands"] == 1
    lit = 12 + 4 + 2 + 192 + 12
    assert s["background_fraction"] == pytest.approx(1 - lit / (256 * 64))
    values = image[image > 0].astype(float)
    assert s["peak_to_floor"] == pytest.approx(np.percentile(values, 99) / np.median(values))
    empty = frame_structure(np.zeros((256, 64), np.uint8))
    assert empty["blobs"] == 0 and empty["background_fraction"] == 1.0 and empty["range_bands"] == 0


def test_structure_distances_are_zero_to_itself_and_see_a_factor_of_two(tmp_path):
    a = frame_statistics(_dataset(tmp_path / "a", radar_row=50))
    assert compare_statistics(a, a)["structure_log10_emd"] == 0.0
    b = {**a, "structure": {**a["structure"], "blobs": a["structure"]["blobs"] * 2 + 1}}
    assert compare_statistics(b, a)["blobs_log10_emd"] == pytest.approx(np.log10(2), abs=1e-12)


def test_lidar_relative_placement_of_a_drawn_frame():
    from radarapps.analysis.statistics import lidar_relative_placement

    lidar = np.zeros((256, 512), np.uint8)
    lidar[100, :80] = 255  # a wall at row 100 in radar columns 0-9 (8 lidar columns each)
    radar = np.zeros((256, 64), np.uint8)
    radar[50, :10] = 90  # 10 pixels in front of the wall
    radar[103, :10] = 200  # 10 at it (within 7 rows)
    radar[150:152, :10] = 120  # 20 behind it
    radar[20, 30:40] = 255  # columns without a lidar return: left out
    shares = lidar_relative_placement(radar, lidar)
    assert shares["front_of_lidar_share"] == pytest.approx(10 / 40)
    assert shares["behind_lidar_share"] == pytest.approx(20 / 40)
    assert lidar_relative_placement(np.zeros_like(radar), lidar) == {"front_of_lidar_share": 0.0,
                                                                      "behind_lidar_share": 0.0}


def test_placement_distance_sees_returns_moved_in_front_of_the_wall(tmp_path):
    """Two datasets with the same lidar wall at row 100: radar at the wall against radar 50 rows in
    front of it; every lit pixel changes side, so the front-share EMD is 1 and the mean 0.5."""
    for name, row in (("at", 102), ("front", 50)):
        for i in range(3):
            radar = np.zeros((256, 64), np.uint8)
            radar[row] = 200
            lidar = np.zeros((256, 512), np.uint8)
            lidar[100] = 255
            write_png(frame_path(tmp_path / name, "radar", "1", i), radar)
            write_png(frame_path(tmp_path / name, "lidar", "1", i), lidar)
    at, front = (frame_statistics(RadarHDDataset.open(tmp_path / n), every=1) for n in ("at", "front"))
    d = compare_statistics(front, at)
    assert d["front_of_lidar_share_emd"] == pytest.approx(1.0) and d["behind_lidar_share_emd"] == pytest.approx(0.0)
    assert d["placement_emd"] == pytest.approx(0.5)
    assert compare_statistics(at, at)["placement_emd"] == 0.0


def test_band_levels_recover_the_power_of_returns_below_the_peak():
    """Three returns drawn into a ``[64, 512]`` magnitude heatmap (0, −6 and −20 dB of power at
    3, 5 and 8 m, boresight) and a weak floor just above the 5 % cut, through the RadarHD image
    chain: ``band_levels_db`` reads each return's level back within one grey level (0.1 dB) of
    26 dB, and an empty band stays at the unlit level."""
    from radarapps.analysis.statistics import LEVEL_BAND_EDGES_M, UNLIT_LEVEL_DB, band_levels_db
    from radarsim.radar.dsp import radarhd_radar_image, range_axis_m

    ranges = range_axis_m()
    heatmap = np.zeros((64, 512))
    heatmap[:, (ranges > 1.2) & (ranges < 1.4)] = 0.051  # weakest kept bins: they set the image's 0
    for range_m, power_db in ((3.05, 0.0), (5.05, -6.0), (8.05, -20.0)):
        heatmap[32, np.argmin(np.abs(ranges - range_m))] = 10 ** (power_db / 20)
    levels = band_levels_db(radarhd_radar_image(heatmap))
    band = {edge: k for k, edge in enumerate(LEVEL_BAND_EDGES_M[:-1])}
    assert levels[band[3.0]] == pytest.approx(0.0, abs=0.11)
    assert levels[band[5.0]] == pytest.approx(-6.0, abs=0.11 + 0.2)  # + the floor's 0.051 against the cut's 0.05
    assert levels[band[8.0]] == pytest.approx(-20.0, abs=0.11 + 0.2)
    assert levels[band[4.0]] == UNLIT_LEVEL_DB and levels[band[9.0]] == UNLIT_LEVEL_DB


def test_nearest_lidar_return_looks_only_inside_the_radar_image_azimuths():
    from radarapps.analysis.statistics import nearest_lidar_return_m
    from radarcore.geometry import LIDAR_AZIMUTH_GRID_DEG, RANGE_GRID_M

    lidar = np.zeros((256, 512), np.uint8)
    assert nearest_lidar_return_m(lidar) == pytest.approx(10.8)  # nothing seen: the image's edge
    lidar[20, np.argmin(np.abs(LIDAR_AZIMUTH_GRID_DEG - 80))] = 255  # 0.85 m but at 80°: outside ±70°
    lidar[50, np.argmin(np.abs(LIDAR_AZIMUTH_GRID_DEG + 30))] = 255
    lidar[90, np.argmin(np.abs(LIDAR_AZIMUTH_GRID_DEG))] = 255
    assert nearest_lidar_return_m(lidar) == pytest.approx(RANGE_GRID_M[50])
    assert nearest_lidar_return_m(lidar, max_azimuth_deg=85) == pytest.approx(RANGE_GRID_M[20])


def test_strongest_return_of_a_point_target_behind_a_lidar_wall():
    """A point target at 4 m, +20° through the RadarHD image chain (conventions §7: row 95, column
    39 expected) with the frame's lidar wall 0.5 m nearer in that direction: the brightest pixel
    reads 4 m (one row, 0.042 m), |azimuth| within one column (2.9°) of 20° and 0.5 m beyond the
    wall (two rows); without a lidar return in its column the offset is NaN."""
    from radarapps.analysis.statistics import strongest_return
    from radarcore.geometry import LIDAR_AZIMUTH_GRID_DEG, RANGE_GRID_M
    from radarsim.radar.dsp import radarhd_radar_image, range_axis_m

    ranges = range_axis_m()
    sin_grid = -2 * np.linspace(-0.5, 0.5, 64)  # conventions §7 step 5: azimuth bin k → sin θ
    heatmap = np.zeros((64, 512))
    heatmap[:, (ranges > 1.2) & (ranges < 1.4)] = 0.051  # weakest kept bins: they set the image's 0
    heatmap[np.argmin(np.abs(sin_grid - np.sin(np.radians(20)))), np.argmin(np.abs(ranges - 4.0))] = 1.0
    radar = radarhd_radar_image(heatmap)
    lidar = np.zeros((256, 512), np.uint8)
    lidar[np.argmin(np.abs(RANGE_GRID_M - 3.5)), np.abs(LIDAR_AZIMUTH_GRID_DEG - 20) < 3] = 255
    peak = strongest_return(radar, lidar)
    assert peak["peak_range_m"] == pytest.approx(4.0, abs=RANGE_BIN_M)
    assert peak["peak_abs_azimuth_deg"] == pytest.approx(20.0, abs=180 / 63)
    assert peak["peak_behind_lidar_m"] == pytest.approx(0.5, abs=2 * RANGE_BIN_M)
    assert np.isnan(strongest_return(radar, np.zeros_like(lidar))["peak_behind_lidar_m"])
    assert all(np.isnan(v) for v in strongest_return(np.zeros_like(radar), lidar).values())


@pytest.mark.parametrize("elements", [8, 4])
def test_peak_lobe_width_of_a_point_target_is_the_array_beam(elements):
    """A point target at boresight seen by an eight-element virtual row (TX0 and TX2) or by its TX0
    half alone (TX2 off), through the RadarHD chain (azimuth FFT, image): the brightest return's lobe
    spans the image columns whose centre lies where the uniform λ/2 array factor
    |sin(Nπu/2) / (N sin(πu/2))|, u = sin θ, is at least the lobe level in the image's log scale
    (10·log10 of the magnitude over a 13-unit span), within one column on each side."""
    from radarapps.analysis.statistics import PEAK_LOBE_LEVEL, strongest_return
    from radarcore.geometry import RADAR_AZIMUTH_GRID_DEG
    from radarsim.radar.dsp import azimuth_fft, radarhd_radar_image, range_fft

    samples = np.arange(512)
    channels = np.zeros((8, 512), complex)
    channels[:elements] = np.exp(2j * np.pi * 95.0 * samples / 512)  # range bin 95 (4 m), boresight
    heatmap = np.abs(azimuth_fft(range_fft(channels)))
    heatmap[:, 40:45] = np.maximum(heatmap[:, 40:45], 0.0501 * heatmap.max())  # the image's 0 level
    radar = radarhd_radar_image(heatmap)
    width = strongest_return(radar, np.zeros((256, 512), np.uint8))["peak_lobe_columns"]
    u = np.sin(np.radians(RADAR_AZIMUTH_GRID_DEG))
    with np.errstate(invalid="ignore", divide="ignore"):
        factor = np.abs(np.sin(elements * np.pi * u / 2) / (elements * np.sin(np.pi * u / 2)))
    factor[np.isnan(factor)] = 1.0
    span = 10 * np.log10(heatmap.max() / (0.0501 * heatmap.max()))  # log10 units between the peak and the cut
    level_db = -(1 - PEAK_LOBE_LEVEL) * span  # 10·log10 of the magnitude, below the peak
    expected = int(np.sum(10 * np.log10(factor) >= level_db))
    assert abs(width - expected) <= 2
    assert width == pytest.approx({8: 7, 4: 13}[elements], abs=2)
