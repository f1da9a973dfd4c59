"""The capture path for any TI profile: DCA1000 captures made with TI's own mmWave SDK 3.5
xwr18xx demo profiles, read back by ``radarsim bin2images``, put a point target at the pixel the
conventions doc gives (4 m, +20° → row 95, column 39), whatever the chirp order and TX count."""

import numpy as np
import pytest
from PIL import Image
from typer.testing import CliRunner

from radarapps.sim_cli import app
from radarsim.propagation.paths import point_target_paths
from radarsim.radar.antenna import awr1843boost, isotropic_pattern
from radarsim.radar.config import RadarConfig
from radarsim.radar.dca1000 import read_capture, write_bin
from radarsim.radar.dsp import check_radarhd_array, frame_to_radarhd_image, range_axis_m, range_fft
from radarsim.radar.synthesis import ReceiverOptions, Synthesizer

runner = CliRunner()
PIXEL_TOL = 1  # rows / columns

# The command lines of TI mmWave SDK 3.5 packages/ti/demo/xwr18xx/mmw/profiles/profile_{3d,2d}.cfg
SDK_COMMON_TAIL = """guiMonitor -1 1 1 1 0 0 1
cfarCfg -1 0 2 8 4 3 0 15.0 0
cfarCfg -1 1 0 4 2 3 1 15.0 0
multiObjBeamForming -1 1 0.5
calibDcRangeSig -1 0 -5 8 256
clutterRemoval -1 0
compRangeBiasAndRxChanPhase 0 1 0 1 0 1 0 1 0 1 0 1 0 1 0 1 0 1 0 1 0 1 0 1 0
measureRangeBiasAndRxChanPhase 0 1. 0.2
aoaFovCfg -1 -90 90 -90 90
cfarFovCfg -1 0 0.25 8.64
cfarFovCfg -1 1 -7.06 7.06
extendedMaxVelocity -1 0
CQRxSatMonitor 0 3 11 121 0
CQSigImgMonitor 0 127 8
analogMonitor 0 0
lvdsStreamCfg -1 0 0 0
calibData 0 0 0
sensorStart
"""
PROFILE_3D = """sensorStop
flushCfg
dfeDataOutputMode 1
channelCfg 15 7 0
adcCfg 2 1
adcbufCfg -1 0 1 1 1
lowPower 0 0
profileCfg 0 77 7 3 39 0 0 100 1 256 7200 0 0 30
chirpCfg 0 0 0 0 0 0 0 1
chirpCfg 1 1 0 0 0 0 0 4
chirpCfg 2 2 0 0 0 0 0 2
frameCfg 0 2 32 0 100 1 0
""" + SDK_COMMON_TAIL
PROFILE_2D = """sensorStop
flushCfg
dfeDataOutputMode 1
channelCfg 15 5 0
adcCfg 2 1
adcbufCfg -1 0 1 1 1
lowPower 0 0
profileCfg 0 77 7 3 39 0 0 100 1 256 7200 0 0 30
chirpCfg 0 0 0 0 0 0 0 1
chirpCfg 1 1 0 0 0 0 0 4
frameCfg 0 1 32 0 100 1 0
""" + SDK_COMMON_TAIL


def _capture(tmp_path, cfg_text: str, targets_xy) -> tuple:
    path = tmp_path / "profile.cfg"
    path.write_text(cfg_text)
    config = RadarConfig.from_ti_cfg(path)
    synth = Synthesizer(config, awr1843boost(pattern=isotropic_pattern()),
                        ReceiverOptions(seed=1, leakage_db=None))
    frames = [point_target_paths([[x, y, 0.0]], 1.0, config.wavelength_m) for x, y in targets_xy]
    cube = synth.cube(frames, chirps="all")
    write_bin(tmp_path / "adc_data.bin", cube)
    return path, config, cube


def _polar(r, az_deg):
    return r * np.cos(np.radians(az_deg)), r * np.sin(np.radians(az_deg))


@pytest.mark.parametrize("cfg_text, tx_order", [(PROFILE_3D, (0, 2, 1)), (PROFILE_2D, (0, 2))],
                         ids=["profile_3d", "profile_2d"])
def test_sdk_profiles_put_the_target_at_row_95_column_39(tmp_path, cfg_text, tx_order):
    cfg, config, _ = _capture(tmp_path, cfg_text, [_polar(4.0, 20.0), (6.0, -2.0)])
    assert config.tx_order == tx_order and config.adc_samples == 256 and config.slope_hz_per_s == 100e12
    result = runner.invoke(app, ["bin2images", str(tmp_path / "adc_data.bin"), "--cfg", str(cfg),
                                 "--out", str(tmp_path / "ds"), "--traj", "3"])
    assert result.exit_code == 0, result.output
    image = np.asarray(Image.open(tmp_path / "ds" / "radar" / "R_3_0.png"))
    row, col = np.unravel_index(np.argmax(image), image.shape)
    assert abs(row - 95) <= PIXEL_TOL and abs(col - 39) <= PIXEL_TOL, (row, col)
    image = np.asarray(Image.open(tmp_path / "ds" / "radar" / "R_3_1.png"))  # (6, -2) m: row 150, column 25
    row, col = np.unravel_index(np.argmax(image), image.shape)
    assert abs(row - 150) <= PIXEL_TOL and abs(col - 25) <= PIXEL_TOL, (row, col)


def test_range_axis_follows_the_profile():
    """Bin n at n·fs·c/(2·S·N); RadarHD's own profile keeps the original's linspace(0, 21.59, 512)."""
    radarhd = RadarConfig()
    assert np.array_equal(range_axis_m(radarhd), np.linspace(0, 21.59, 512))
    sdk = RadarConfig.parse_ti_cfg(PROFILE_3D)
    axis = range_axis_m(sdk)
    assert len(axis) == 256 and axis[1] == pytest.approx(299792458.0 * 7.2e6 / (2 * 100e12 * 256), rel=1e-12)
    synth = Synthesizer(sdk, awr1843boost(pattern=isotropic_pattern()),
                        ReceiverOptions(thermal_noise=False, quantize=False, leakage_db=None, if_highpass=False))
    frame = synth.frame(point_target_paths([[4.0, 0.0, 0.0]], 1.0, sdk.wavelength_m))
    peak = np.argmax(np.abs(range_fft(frame[0, 0])))
    assert abs(axis[peak] - 4.0) <= sdk.range_bin_m / 2 + 1e-9


def test_a_profile_without_the_azimuth_row_is_refused(tmp_path):
    no_tx2 = PROFILE_2D.replace("channelCfg 15 5 0", "channelCfg 15 3 0").replace(
        "chirpCfg 1 1 0 0 0 0 0 4", "chirpCfg 1 1 0 0 0 0 0 2")
    config = RadarConfig.parse_ti_cfg(no_tx2)
    with pytest.raises(ValueError, match=r"transmits on TX \[0, 1\].*8-element azimuth row"):
        check_radarhd_array(config)
    (tmp_path / "no_tx2.cfg").write_text(no_tx2)
    (tmp_path / "adc_data.bin").write_bytes(b"\0" * 16)
    result = runner.invoke(app, ["bin2images", str(tmp_path / "adc_data.bin"), "--cfg", str(tmp_path / "no_tx2.cfg"),
                                 "--out", str(tmp_path / "ds")])
    assert result.exit_code == 2 and "no_tx2.cfg: the profile transmits on TX [0, 1]" in result.output
    three_rx = RadarConfig.parse_ti_cfg(PROFILE_2D.replace("channelCfg 15 5 0", "channelCfg 7 5 0"))
    with pytest.raises(ValueError, match="with 3 RX"):
        check_radarhd_array(three_rx)


def test_frame_count_of_the_profile_is_checked(tmp_path):
    """frameCfg numFrames given: a capture of any other length is refused, not re-cut into frames."""
    text = PROFILE_2D.replace("frameCfg 0 1 32 0 100 1 0", "frameCfg 0 1 32 3 100 1 0")
    cfg, config, cube = _capture(tmp_path, text, [(4.0, 0.0), (5.0, 0.0)])
    assert config.frames_per_capture == 3
    with pytest.raises(ValueError, match="2 frames of 64 chirps, but the profile's frameCfg says 3 frames"):
        read_capture(tmp_path / "adc_data.bin", config)
    assert read_capture(tmp_path / "adc_data.bin", config.model_copy(update={"frames_per_capture": 2})).shape == \
        (2, 64, 4, 256)
    assert np.array_equal(frame_to_radarhd_image(cube[0], config),
                          frame_to_radarhd_image(read_capture(tmp_path / "adc_data.bin",
                                                              config.model_copy(update={"frames_per_capture": 0}))[0],
                                                 config))
