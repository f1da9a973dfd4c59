"""The RadarHD DSP chain against closed forms: TDM split, range / azimuth / Doppler heatmaps, the
RadarHD radar image (conventions doc §7) and CFAR on heatmaps."""

import numpy as np
import pytest

from radarsim.constants import SPEED_OF_LIGHT_M_PER_S
from radarsim.propagation.paths import point_target_paths
from radarsim.radar.dsp import (
    doppler_velocities_m_per_s,
    frame_to_radarhd_image,
    heatmap_cfar_points,
    range_azimuth_heatmap,
    range_doppler_heatmap,
    range_fft,
    split_tdm,
)
from radarsim.radar.synthesis import ReceiverOptions, Synthesizer
from tests.radarsim.radar.point_targets import CONFIG, clean, expected_pixel, polar, target

PIXEL_TOL = 1  # rows / columns
DB_TOL = 0.5


@pytest.mark.parametrize("xy", [polar(4.0, 20.0), (6.0, -2.0), polar(2.5, -45.0), polar(9.0, 60.0), (3.0, 0.2)])
def test_point_target_lands_at_its_range_row_and_azimuth_column(xy):
    image = frame_to_radarhd_image(clean().frame(target(*xy)))
    row, col = np.unravel_index(np.argmax(image), image.shape)
    exp_row, exp_col = expected_pixel(*xy)
    assert abs(row - exp_row) <= PIXEL_TOL and abs(col - exp_col) <= PIXEL_TOL


def test_conventions_examples():
    """The conventions doc: 4 m at +20° → row 95, column 39 (range bin 95); (6, −2) m → row 150, column 25."""
    synth = clean()
    frame = synth.frame(target(*polar(4.0, 20.0)))
    image = frame_to_radarhd_image(frame)
    assert np.unravel_index(np.argmax(image), image.shape) == (95, 39)
    assert np.argmax(np.abs(range_fft(frame[0, 0]))) == 95
    image = frame_to_radarhd_image(synth.frame(target(6.0, -2.0)))
    assert np.unravel_index(np.argmax(image), image.shape) == (150, 25)


def test_azimuth_cut_is_the_unwindowed_8_element_response():
    heatmap = range_azimuth_heatmap(clean().frame(target(5 * 1.0, 0.0)))
    rbin = np.argmax(heatmap.max(axis=0))
    cut_db = 20 * np.log10(np.maximum(heatmap[:, rbin] / heatmap[:, rbin].max(), 1e-12))
    # closed form: |Σ_n exp(−j·2π·k·n/64)| for 8 elements, fftshift-ed, boresight at bin 32
    k = np.arange(64) - 32
    with np.errstate(invalid="ignore", divide="ignore"):
        dirichlet = np.abs(np.sin(np.pi * k * 8 / 64) / np.sin(np.pi * k / 64))
    dirichlet[32] = 8
    expected_db = 20 * np.log10(np.maximum(dirichlet, 1e-12) / 8)
    main = slice(26, 39)  # main lobe and first sidelobes
    assert np.allclose(cut_db[main], expected_db[main], atol=0.1)
    first_sidelobe = cut_db[32 + 12]  # first sidelobe peak of N = 8 at 1.5 · 64/8 bins
    assert first_sidelobe == pytest.approx(-13.0, abs=DB_TOL)


def test_doppler_peak_and_tx_to_tx_phase_steps():
    v = 1.3  # closing speed [m/s]
    synth = clean()
    r = 150 * CONFIG.range_bin_m
    frame = synth.frame(target(r, 0.0, velocity=[-v, 0.0, 0.0]), chirps="all")
    rd = range_doppler_heatmap(frame)
    velocities = doppler_velocities_m_per_s(CONFIG.loops_per_frame, CONFIG.loop_time_s, CONFIG.wavelength_m)
    peak = np.unravel_index(np.argmax(rd), rd.shape)
    assert abs(peak[1] - 150) <= 1
    bin_width = velocities[1] - velocities[0]
    assert abs(velocities[peak[0]] - (-v)) <= bin_width  # negative = closing
    # phase of the range peak steps by −4π·v·Δt/λ from one chirp (TX) to the next, λ at the centre
    # of the sampled band (f0 + S·(t_adc + T_s/2) = 79.16 GHz: the start-frequency λ is 2.8 % off)
    spectra = range_fft(frame[:, 0])[:, 150]
    steps = np.angle(spectra[1:6] / spectra[:5])
    wavelength = SPEED_OF_LIGHT_M_PER_S / CONFIG.centre_frequency_hz
    expected = -4 * np.pi * v * CONFIG.chirp_repetition_s / wavelength
    assert np.allclose(steps, expected, atol=1e-3)


def test_tdm_split_orders_tx():
    cube = np.arange(6 * 4 * 2).reshape(6, 4, 2)
    loops = split_tdm(cube, (2, 0, 1))
    assert loops.shape == (2, 3, 4, 2)
    assert np.array_equal(loops[0, 2], cube[0]) and np.array_equal(loops[1, 0], cube[4])


def test_cfar_point_cloud_from_a_heatmap_finds_the_targets():
    """radarhd's CFAR on a simulated heatmap (thermal noise on): both targets, nothing far from them."""
    synth = Synthesizer(CONFIG, options=ReceiverOptions(seed=2))
    targets = np.array([[3.0, 1.0, 0.0], [7.0, -2.5, 0.0]])
    frame = synth.frame(point_target_paths(targets, 10.0, CONFIG.wavelength_m))
    points = heatmap_cfar_points(range_azimuth_heatmap(frame), threshold_db=20.0)
    distances = np.linalg.norm(points[:, None, :] - targets[None, :, :2], axis=-1)
    assert (distances.min(axis=0) < 0.1).all()  # every target detected within 0.1 m
    assert len(points) < 0.005 * 64 * 512  # unwindowed range sidelobes aside, the rest stays quiet
