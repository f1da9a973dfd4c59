import numpy as np
import pytest

from radarsim.radar.antenna import awr1843boost, cosine_pattern
from radarsim.radar.config import CfgError, RadarConfig

# conventions doc §6, derived values
TABLE = {
    "sampling_time_s": (56.13e-6, 0.01e-6),
    "sampled_bandwidth_hz": (3.555e9, 0.001e9),
    "range_resolution_m": (0.04216, 0.00001),
    "max_range_m": (21.59, 0.01),
    "chirp_repetition_s": (73.14e-6, 0.001e-6),
    "loop_time_s": (219.42e-6, 0.001e-6),
    "max_velocity_m_per_s": (4.44, 0.005),
    "velocity_resolution_m_per_s": (0.139, 0.0005),
    "wavelength_m": (3.893e-3, 0.0005e-3),
}


@pytest.mark.parametrize("name", list(TABLE))
def test_derived_values_equal_the_conventions_table(name):
    value, tol = TABLE[name]
    assert getattr(RadarConfig(), name) == pytest.approx(value, abs=tol)


def test_chirp_schedule():
    c = RadarConfig()
    assert c.chirps_per_frame == 192
    assert np.array_equal(c.chirp_tx()[:6], [0, 1, 2, 0, 1, 2])
    starts = c.chirp_start_times_s()
    assert starts[0] == pytest.approx(10e-6) and np.allclose(np.diff(starts), 73.14e-6)
    assert c.sample_times_s()[0] == pytest.approx(6e-6)


TI_CFG = """% AWR1843 RadarHD-like profile
sensorStop
flushCfg
dfeDataOutputMode 1
channelCfg 15 7 0
adcCfg 2 1
adcbufCfg -1 0 1 1 1
profileCfg 0 77 10 6 63.14 0 0 63.343 1 512 9121 0 0 30
chirpCfg 0 0 0 0 0 0 0 1
chirpCfg 1 1 0 0 0 0 0 2
chirpCfg 2 2 0 0 0 0 0 4
frameCfg 0 2 64 0 50 1 0
sensorStart
"""


def _assert_same(a: RadarConfig, b: RadarConfig) -> None:
    for key, value in a.model_dump().items():
        other = b.model_dump()[key]
        if isinstance(value, float):
            assert other == pytest.approx(value, rel=1e-12), key
        else:
            assert other == value, key


def test_ti_cfg_import_matches_the_preset():
    _assert_same(RadarConfig.parse_ti_cfg(TI_CFG), RadarConfig())


def test_ti_cfg_round_trip(tmp_path):
    config = RadarConfig(tx_order=(2, 0), loops_per_frame=32, slope_hz_per_s=29.982e12, adc_samples=256,
                         sample_rate_hz=5e6, ramp_end_time_s=60e-6, rx_gain_db=36, adc_bits=14, rx_channels=3)
    path = tmp_path / "radar.cfg"
    path.write_text(config.to_ti_cfg())
    back = RadarConfig.from_ti_cfg(path)
    _assert_same(config, back)
    assert back.to_ti_cfg() == config.to_ti_cfg()


@pytest.mark.parametrize("bad, message", [
    ("profileCfg 0 77 10 6\n", r"<cfg>:1: profileCfg needs 14 values"),
    ("channelCfg 15 x 0\n", r"<cfg>:1: channelCfg: non-numeric"),
    ("chirpCfg 0 0 0 0 0 0 0 3\n", r"<cfg>:1: chirpCfg: TX mask 3"),
    ("channelCfg 5 7 0\n", r"RX mask 5"),
])
def test_malformed_cfg_names_the_line(bad, message):
    with pytest.raises(CfgError, match=message):
        RadarConfig.parse_ti_cfg(bad + TI_CFG)


def test_cfg_missing_pieces():
    with pytest.raises(CfgError, match="no frameCfg"):
        RadarConfig.parse_ti_cfg(TI_CFG.replace("frameCfg 0 2 64 0 50 1 0", ""))
    with pytest.raises(CfgError, match="defines none for"):
        RadarConfig.parse_ti_cfg(TI_CFG.replace("chirpCfg 1 1 0 0 0 0 0 2", ""))


def test_invalid_profile_is_rejected():
    with pytest.raises(ValueError, match="runs past the ramp end"):
        RadarConfig(ramp_end_time_s=40e-6)


def test_awr1843boost_virtual_array():
    d = RadarConfig().wavelength_m / 2
    array = awr1843boost()
    row = array.azimuth_row_m()
    assert np.allclose(row[:, 1], np.arange(8) * d) and np.allclose(row[:, 2], 0)
    elevation_row = array.virtual_positions_m()[1]
    assert np.allclose(elevation_row[:, 1], np.arange(2, 6) * d) and np.allclose(elevation_row[:, 2], d)


def test_cosine_pattern():
    gain = cosine_pattern(peak_gain_dbi=10.0, azimuth_exponent=2.0, elevation_exponent=1.0)
    directions = np.array([[1, 0, 0], [np.cos(np.pi / 3), np.sin(np.pi / 3), 0], [-1, 0, 0]], dtype=float)
    assert np.allclose(gain(directions), [10.0, 10.0 * 0.25, 0.0])


@pytest.mark.parametrize("qa, qe", [(1.3, 8.1), (3.0, 8.1), (2.0, 1.0)])
def test_cosine_pattern_radiation_efficiency_is_its_integral_over_the_sphere(qa, qe):
    """The closed form ∫G dΩ / 4π against a brute-force midpoint sum of the pattern over the front
    hemisphere (1,000 × 1,000 cells, dΩ = cos(el) d(el) d(az); relative error of the sum below 1e-4)."""
    pattern = cosine_pattern(peak_gain_dbi=10.5, azimuth_exponent=qa, elevation_exponent=qe)
    n = 1000
    az = (np.arange(n) + 0.5) / n * np.pi - np.pi / 2
    el = (np.arange(n) + 0.5) / n * np.pi - np.pi / 2
    a, e = np.meshgrid(az, el, indexing="ij")
    directions = np.stack([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)], axis=-1)
    total = (pattern(directions) * np.cos(e)).sum() * (np.pi / n) ** 2
    assert pattern.radiation_efficiency == pytest.approx(total / (4 * np.pi), rel=1e-4)


def test_realism_default_element_pattern_radiates_no_more_than_it_accepts():
    """A 10.5 dBi peak (AWR1843BOOST) with the realism defaults' beam widths: efficiency ≤ 1 (a
    passive element cannot radiate more than it is fed) and above 0.8 (a patch loses little).
    The twin calibration's fit (2026-12-15), cos^1.3 in azimuth, gave 1.33: beams too wide for the
    peak gain."""
    from radarsim.dataset.knobs import REALISM_DEFAULTS

    pattern = cosine_pattern(azimuth_exponent=REALISM_DEFAULTS["receiver.element_azimuth_exponent"],
                             elevation_exponent=REALISM_DEFAULTS["receiver.element_elevation_exponent"])
    assert 0.8 < pattern.radiation_efficiency <= 1.0


@pytest.mark.parametrize("bad, message", [
    ("channelcfg 15 7 0\n", r"<cfg>:\d+: channelcfg: unknown command; did you mean channelCfg\?"),
    ("profileCfg 0 77 10 6 63.14 0 0 63.343 1 512.5 9121 0 0 30\n", r"numAdcSamples must be a whole number, got 512.5"),
    ("frameCfg 0 2 64 0 inf 1 0\n", r"<cfg>:\d+: frameCfg: non-finite value 'inf'"),
    ("dfeDataOutputMode 3\n", r"only frame mode"),
    ("bpmCfg -1 1 0 1\n", r"BPM-MIMO is not supported"),
])
def test_cfg_typos_and_impossible_values_name_the_line(bad, message):
    """Each of these was silently ignored, truncated or accepted before."""
    with pytest.raises(CfgError, match=message):
        RadarConfig.parse_ti_cfg(TI_CFG + bad)


def test_unknown_cfg_command_is_a_warning_naming_the_line():
    from radarsim.radar.config import CfgWarning

    with pytest.warns(CfgWarning, match=r"<cfg>:\d+: fancyNewCmd: unknown command, ignored"):
        config = RadarConfig.parse_ti_cfg(TI_CFG + "fancyNewCmd 1 2\n")
    _assert_same(config, RadarConfig())
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the SDK's own processing commands pass silently
        RadarConfig.parse_ti_cfg(TI_CFG + "guiMonitor -1 1 1 0 0 0 1\ncfarCfg -1 0 2 8 4 3 0 15 1\nsensorStart\n")


def test_non_utf8_cfg_names_the_file_and_line(tmp_path):
    path = tmp_path / "capture.cfg"
    path.write_bytes(TI_CFG.encode() + b"\xff\xfe binary\n")
    with pytest.raises(CfgError, match=r"capture.cfg:\d+: not a text file \(byte 0xff is not UTF-8\)"):
        RadarConfig.from_ti_cfg(path)
