"""Radar configuration: the chirp profile, the TDM-MIMO frame and the RF front end, with derived
quantities, the RadarHD AWR1843 preset (conventions doc §6) and TI mmWave SDK ``.cfg`` import and
export (``channelCfg``, ``profileCfg``, ``chirpCfg``, ``frameCfg``, ``adcCfg``)."""

from __future__ import annotations

import difflib
import math
import warnings
from pathlib import Path

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from radarsim.constants import SPEED_OF_LIGHT_M_PER_S


class CfgError(ValueError):
    """A malformed TI ``.cfg`` file; the message names the file and line."""


class CfgWarning(UserWarning):
    """A TI ``.cfg`` line that is read but does not change the ADC data (an unknown command)."""


#: commands that decide the ADC data → number of values read
_ADC_COMMANDS = {"channelCfg": 3, "profileCfg": 14, "chirpCfg": 8, "frameCfg": 5, "adcCfg": 2,
                 "dfeDataOutputMode": 1, "bpmCfg": 4, "advFrameCfg": 1, "subFrameCfg": 1}
#: TI mmWave SDK 3.x demo commands that only steer the on-chip processing, the UART output or
#: monitoring: read and ignored, since the raw ADC data that the DCA1000 records do not change
_OTHER_SDK_COMMANDS = frozenset((
    "sensorStop", "sensorStart", "flushCfg", "adcbufCfg", "lowPower", "guiMonitor", "cfarCfg",
    "multiObjBeamForming", "calibDcRangeSig", "clutterRemoval", "compRangeBiasAndRxChanPhase",
    "measureRangeBiasAndRxChanPhase", "aoaFovCfg", "cfarFovCfg", "extendedMaxVelocity", "CQRxSatMonitor",
    "CQSigImgMonitor", "analogMonitor", "lvdsStreamCfg", "calibData", "configDataPort", "queryDemoStatus",
    "idlePowerCycle", "nearFieldCfg", "dataFmt", "antGeometry0", "antGeometry1",
    "antPhaseRot", "fovCfg", "compressCfg", "mpdBoundaryBox", "staticBoundaryBox", "boundaryBox",
    "sensorPosition", "gatingParam", "stateParam", "allocationParam", "maxAcceleration", "trackingCfg",
    "presenceBoundaryBox", "clusterCfg", "heatmapGenCfg", "cfarProcCfg", "aoaProcCfg", "runtimeCalibCfg",
    "factoryCalibCfg", "adcDataSource", "adcLogging", "lowPowerCfg", "testFmkCfg",
))
#: profileCfg / chirpCfg / frameCfg values that must be whole numbers (positions in the line)
_WHOLE = {"channelCfg": (0, 1, 2), "adcCfg": (0, 1), "profileCfg": (0, 9, 11, 12), "chirpCfg": (0, 1, 2, 7),
          "frameCfg": (0, 1, 2, 3, 6), "dfeDataOutputMode": (0,)}
_NAMES = {("profileCfg", 9): "numAdcSamples", ("frameCfg", 2): "numLoops", ("frameCfg", 3): "numFrames",
          ("chirpCfg", 7): "txEnable", ("channelCfg", 0): "rxChannelEn", ("channelCfg", 1): "txChannelEn"}


class RadarConfig(BaseModel):
    """One radar: chirp profile, frame and front end. Defaults = RadarHD's AWR1843 profile
    (``create_dataset/radarhd_config.xml``)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    # chirp profile
    start_frequency_hz: float = Field(77.0e9, gt=0, description="ramp start frequency [Hz]")
    slope_hz_per_s: float = Field(63.343e12, gt=0, description="frequency slope [Hz/s]")
    adc_samples: int = Field(512, ge=2, description="complex ADC samples per chirp")
    sample_rate_hz: float = Field(9.121e6, gt=0, description="ADC sample rate [Hz] (complex)")
    idle_time_s: float = Field(10.0e-6, ge=0, description="idle time before each ramp [s]")
    adc_start_time_s: float = Field(6.0e-6, ge=0, description="ADC start after ramp start [s]")
    ramp_end_time_s: float = Field(63.14e-6, gt=0, description="ramp duration [s]")
    tx_start_time_s: float = Field(1.0e-6, description="TX enable relative to ramp start [s]")
    # TDM-MIMO frame
    tx_order: tuple[int, ...] = Field((0, 1, 2), min_length=1, description="TX of each chirp in a loop")
    loops_per_frame: int = Field(64, ge=1, description="repetitions of the TX sequence per frame")
    frame_period_s: float = Field(0.05, gt=0, allow_inf_nan=False, description="frame period [s] (20 Hz)")
    frames_per_capture: int = Field(0, ge=0, description="frames of one capture (frameCfg numFrames; 0 = until "
                                                          "stopped)")
    rx_channels: int = Field(4, ge=1, le=4, description="enabled RX channels (RX0…)")
    # RF front end
    tx_power_dbm: float = Field(12.0, description="output power per TX [dBm]")
    rx_gain_db: float = Field(30.0, description="receiver gain, LNA to ADC [dB]")
    noise_figure_db: float = Field(15.0, ge=0, description="receiver noise figure [dB]")
    adc_bits: int = Field(16, ge=2, le=16, description="ADC resolution [bits]")
    adc_full_scale_dbm: float = Field(10.0, description="power at the ADC (after rx gain) of a full-scale "
                                                          "complex tone [dBm]")
    hpf1_corner_hz: float = Field(175e3, gt=0, description="IF high-pass 1 corner (TI: 175, 235, 350, 700 kHz)")
    hpf2_corner_hz: float = Field(350e3, gt=0, description="IF high-pass 2 corner (TI: 350, 700 kHz)")
    range_bias_m: float = Field(0.0, ge=-1.0, le=1.0,
                                description="range bias [m]: every scene return appears this much further "
                                            "than its path says (RF feed and front-end delays of an uncalibrated "
                                            "board, which TI's SDK removes with compRangeBiasAndRxChanPhase and "
                                            "RadarHD's own processing does not; a radar mounted behind its lidar); "
                                            "not the TX→RX leakage, which sits at leakage_length_m")

    @model_validator(mode="after")
    def _check(self) -> RadarConfig:
        if self.adc_start_time_s + self.sampling_time_s > self.ramp_end_time_s + 1e-12:
            raise ValueError(f"ADC sampling ({self.adc_start_time_s * 1e6:.2f} µs + "
                             f"{self.sampling_time_s * 1e6:.2f} µs) runs past the ramp end "
                             f"({self.ramp_end_time_s * 1e6:.2f} µs)")
        if any(t < 0 or t > 2 for t in self.tx_order):
            raise ValueError(f"tx_order entries must be TX 0, 1 or 2, got {self.tx_order}")
        if self.loops_per_frame * len(self.tx_order) * self.chirp_repetition_s > self.frame_period_s:
            raise ValueError("the chirps of one frame do not fit in frame_period_s")
        return self

    # derived quantities
    @property
    def wavelength_m(self) -> float:
        """λ at the start frequency [m]."""
        return SPEED_OF_LIGHT_M_PER_S / self.start_frequency_hz

    @property
    def centre_frequency_hz(self) -> float:
        """Instantaneous frequency at the middle of the sampled part of the ramp [Hz]; slow-time
        (Doppler, TX-to-TX) phases advance at this frequency."""
        return self.start_frequency_hz + self.slope_hz_per_s * (self.adc_start_time_s + self.sampling_time_s / 2)

    @property
    def sampling_time_s(self) -> float:
        return self.adc_samples / self.sample_rate_hz

    @property
    def sampled_bandwidth_hz(self) -> float:
        return self.slope_hz_per_s * self.sampling_time_s

    @property
    def range_resolution_m(self) -> float:
        return SPEED_OF_LIGHT_M_PER_S / (2 * self.sampled_bandwidth_hz)

    @property
    def max_range_m(self) -> float:
        """fs · c / (2 S): the range of the last complex range bin's edge [m]."""
        return self.sample_rate_hz * SPEED_OF_LIGHT_M_PER_S / (2 * self.slope_hz_per_s)

    @property
    def range_bin_m(self) -> float:
        """Range spacing of the n = adc_samples range FFT [m] (equals range_resolution_m)."""
        return self.max_range_m / self.adc_samples

    @property
    def chirp_repetition_s(self) -> float:
        """Idle + ramp: start-to-start time of consecutive chirps [s]."""
        return self.idle_time_s + self.ramp_end_time_s

    @property
    def chirps_per_frame(self) -> int:
        return self.loops_per_frame * len(self.tx_order)

    @property
    def loop_time_s(self) -> float:
        """One pass over the TX sequence [s]: the Doppler sampling interval of one virtual channel."""
        return len(self.tx_order) * self.chirp_repetition_s

    @property
    def max_velocity_m_per_s(self) -> float:
        """Unambiguous radial velocity ± λ / (4 T_loop) [m/s]."""
        return self.wavelength_m / (4 * self.loop_time_s)

    @property
    def velocity_resolution_m_per_s(self) -> float:
        return self.wavelength_m / (2 * self.loops_per_frame * self.loop_time_s)

    def chirp_start_times_s(self) -> np.ndarray:
        """Ramp start of every chirp of a frame, from the frame start [s], ``[chirps_per_frame]``.
        Each ramp starts after its idle time."""
        return self.idle_time_s + np.arange(self.chirps_per_frame) * self.chirp_repetition_s

    def chirp_tx(self) -> np.ndarray:
        """TX index of every chirp of a frame, ``[chirps_per_frame]``."""
        return np.tile(np.asarray(self.tx_order), self.loops_per_frame)

    def sample_times_s(self) -> np.ndarray:
        """ADC sample instants from the ramp start [s], ``[adc_samples]``."""
        return self.adc_start_time_s + np.arange(self.adc_samples) / self.sample_rate_hz

    def summary(self) -> dict[str, str]:
        return {
            "start frequency": f"{self.start_frequency_hz / 1e9:.3f} GHz",
            "slope": f"{self.slope_hz_per_s / 1e12:.3f} MHz/µs",
            "ADC samples / rate": f"{self.adc_samples} @ {self.sample_rate_hz / 1e3:.0f} ksps",
            "TX order / loops": f"{list(self.tx_order)} × {self.loops_per_frame}",
            "sampled bandwidth": f"{self.sampled_bandwidth_hz / 1e9:.3f} GHz",
            "range resolution": f"{self.range_resolution_m * 100:.3f} cm",
            "maximum range": f"{self.max_range_m:.2f} m",
            "chirp repetition / loop": f"{self.chirp_repetition_s * 1e6:.2f} µs / {self.loop_time_s * 1e6:.2f} µs",
            "maximum velocity": f"±{self.max_velocity_m_per_s:.2f} m/s",
            "velocity resolution": f"{self.velocity_resolution_m_per_s:.3f} m/s",
            "wavelength": f"{self.wavelength_m * 1e3:.3f} mm",
        }

    # TI mmWave SDK CLI configuration
    def to_ti_cfg(self) -> str:
        """The profile as TI mmWave SDK CLI commands (one profile, one chirp per TX)."""
        rx_mask = (1 << self.rx_channels) - 1
        tx_mask = sum(1 << t for t in set(self.tx_order))
        bits = {12: 0, 14: 1, 16: 2}.get(self.adc_bits)
        if bits is None:
            raise ValueError(f"adc_bits {self.adc_bits} has no TI adcCfg code (12, 14 or 16)")
        lines = [
            "% radarsim export",
            "sensorStop", "flushCfg", "dfeDataOutputMode 1",
            f"channelCfg {rx_mask} {tx_mask} 0",
            f"adcCfg {bits} 1",
            f"profileCfg 0 {_num(self.start_frequency_hz / 1e9)} {_num(self.idle_time_s * 1e6)} "
            f"{_num(self.adc_start_time_s * 1e6)} {_num(self.ramp_end_time_s * 1e6)} 0 0 "
            f"{_num(self.slope_hz_per_s / 1e12)} {_num(self.tx_start_time_s * 1e6)} {self.adc_samples} "
            f"{_num(self.sample_rate_hz / 1e3)} {_code(_HPF1, self.hpf1_corner_hz, 'hpf1_corner_hz')} "
            f"{_code(_HPF2, self.hpf2_corner_hz, 'hpf2_corner_hz')} {_num(self.rx_gain_db)}",
        ]
        for i, tx in enumerate(self.tx_order):
            lines.append(f"chirpCfg {i} {i} 0 0 0 0 0 {1 << tx}")
        lines.append(f"frameCfg 0 {len(self.tx_order) - 1} {self.loops_per_frame} {self.frames_per_capture} "
                     f"{_num(self.frame_period_s * 1e3)} 1 0")
        return "\n".join(lines) + "\n"

    @classmethod
    def from_ti_cfg(cls, path: str | Path, **overrides) -> RadarConfig:
        """Read a TI mmWave SDK CLI ``.cfg``; front-end values it does not carry come from the
        defaults or ``overrides``."""
        path = Path(path)
        try:
            text = path.read_bytes().decode("utf-8")
        except OSError as exc:
            raise CfgError(f"{path}: cannot read ({exc})") from exc
        except UnicodeDecodeError as exc:
            line = path.read_bytes()[: exc.start].count(b"\n") + 1
            raise CfgError(f"{path}:{line}: not a text file (byte 0x{exc.object[exc.start]:02x} is not UTF-8); a TI "
                           f".cfg is plain text, one CLI command per line, as mmWave Studio or the SDK visualiser "
                           f"writes it") from None
        return cls.parse_ti_cfg(text, source=str(path), **overrides)

    @classmethod
    def parse_ti_cfg(cls, text: str, source: str = "<cfg>", **overrides) -> RadarConfig:
        fields: dict = {}
        chirps: dict[int, int] = {}
        frame: tuple[int, int, int, int, float] | None = None
        tx_enabled = None
        for number, raw in enumerate(text.splitlines(), start=1):
            line = raw.split("%", 1)[0].strip()
            if not line:
                continue
            command, *args = line.split()
            where = f"{source}:{number}: {command}"
            if command not in _ADC_COMMANDS:
                _unknown_command(command, where)
                continue
            if len(args) < _ADC_COMMANDS[command]:
                raise CfgError(f"{where} needs {_ADC_COMMANDS[command]} values, got {len(args)}: {raw.strip()!r}")
            try:
                values = [float(a) for a in args]
            except ValueError:
                raise CfgError(f"{where}: non-numeric value in {raw.strip()!r}") from None
            bad = [a for a, v in zip(args, values, strict=True) if not math.isfinite(v)]
            if bad:
                raise CfgError(f"{where}: non-finite value {bad[0]!r}; give a number")
            for i in _WHOLE.get(command, ()):
                if i < len(values) and values[i] != int(values[i]):
                    name = _NAMES.get((command, i), f"value {i + 1}")
                    raise CfgError(f"{where}: {name} must be a whole number, got {args[i]}")
            if command == "dfeDataOutputMode":
                if int(values[0]) != 1:
                    raise CfgError(f"{where}: mode {int(values[0])} is not supported; only frame mode "
                                   f"(dfeDataOutputMode 1) with chirpCfg / frameCfg is")
                continue
            if command in ("advFrameCfg", "subFrameCfg"):
                raise CfgError(f"{where}: advanced frames are not supported; use frameCfg")
            if command == "bpmCfg":
                if int(values[1]) != 0:
                    raise CfgError(f"{where}: BPM-MIMO is not supported (TDM-MIMO only); set bpmCfg's enable to 0")
                continue
            if command == "channelCfg":
                rx_mask, tx_enabled = int(values[0]), int(values[1])
                if rx_mask not in (1, 3, 7, 15):
                    raise CfgError(f"{where}: RX mask {rx_mask} must enable RX0…RXn contiguously (1, 3, 7, 15)")
                fields["rx_channels"] = bin(rx_mask).count("1")
            elif command == "adcCfg":
                code = int(values[0])
                if code not in (0, 1, 2):
                    raise CfgError(f"{where}: numADCBits code {code} must be 0, 1 or 2 (12, 14, 16 bits)")
                if int(values[1]) not in (1, 2):
                    raise CfgError(f"{where}: only complex ADC output (1 or 2) is supported")
                fields["adc_bits"] = (12, 14, 16)[code]
            elif command == "profileCfg":
                if int(values[0]) != 0 or "slope_hz_per_s" in fields:
                    raise CfgError(f"{where}: only one chirp profile (profileCfg 0) is supported")
                fields.update(start_frequency_hz=values[1] * 1e9, idle_time_s=values[2] * 1e-6,
                              adc_start_time_s=values[3] * 1e-6, ramp_end_time_s=values[4] * 1e-6,
                              slope_hz_per_s=values[7] * 1e12, tx_start_time_s=values[8] * 1e-6,
                              adc_samples=int(values[9]), sample_rate_hz=values[10] * 1e3,
                              rx_gain_db=values[13])
                for key, table, value in (("hpf1_corner_hz", _HPF1, values[11]), ("hpf2_corner_hz", _HPF2, values[12])):
                    if int(value) not in range(len(table)):
                        raise CfgError(f"{where}: {key} code {int(value)} must be 0…{len(table) - 1}")
                    fields[key] = table[int(value)]
            elif command == "chirpCfg":
                start, end, mask = int(values[0]), int(values[1]), int(values[7])
                if int(values[2]) != 0:
                    raise CfgError(f"{where}: chirps must use profile 0 (the only profile supported)")
                if mask not in (1, 2, 4):
                    raise CfgError(f"{where}: TX mask {mask} must enable exactly one TX (TDM-MIMO: 1, 2 or 4)")
                for index in range(start, end + 1):
                    chirps[index] = mask.bit_length() - 1
            elif command == "frameCfg":
                frame = (int(values[0]), int(values[1]), int(values[2]), int(values[3]), values[4] * 1e-3)
        for command, present in (("profileCfg", "slope_hz_per_s" in fields), ("frameCfg", frame is not None)):
            if not present:
                raise CfgError(f"{source}: no {command} line")
        assert frame is not None
        first, last, loops, frames, period = frame
        missing = [i for i in range(first, last + 1) if i not in chirps]
        if missing:
            raise CfgError(f"{source}: frameCfg uses chirps {first}…{last} but chirpCfg defines none for {missing}")
        tx_order = tuple(chirps[i] for i in range(first, last + 1))
        if tx_enabled is not None and any(not (tx_enabled >> t) & 1 for t in tx_order):
            raise CfgError(f"{source}: chirpCfg uses a TX that channelCfg (mask {tx_enabled}) does not enable")
        fields.update(tx_order=tx_order, loops_per_frame=loops, frame_period_s=period, frames_per_capture=frames)
        fields.update(overrides)
        try:
            return cls(**fields)
        except ValueError as exc:
            raise CfgError(f"{source}: {exc}") from exc


def _unknown_command(command: str, where: str) -> None:
    """Other SDK commands pass; a near miss of an ADC command is an error; the rest a warning."""
    if command in _OTHER_SDK_COMMANDS:
        return
    close = [c for c in _ADC_COMMANDS if c.lower() == command.lower()] or difflib.get_close_matches(
        command, list(_ADC_COMMANDS), n=1, cutoff=0.8)
    if close:
        raise CfgError(f"{where}: unknown command; did you mean {close[0]}? (commands are case-sensitive)")
    warnings.warn(f"{where}: unknown command, ignored (it is not one of the mmWave SDK commands that shape the "
                  f"ADC data: {', '.join(c for c in _ADC_COMMANDS)})", CfgWarning, stacklevel=3)


_HPF1 = (175e3, 235e3, 350e3, 700e3)  #: profileCfg hpfCornerFreq1 codes → corner [Hz]
_HPF2 = (350e3, 700e3)  #: profileCfg hpfCornerFreq2 codes → corner [Hz]


def _code(table: tuple[float, ...], value: float, name: str) -> int:
    for code, corner in enumerate(table):
        if abs(corner - value) < 1.0:
            return code
    raise ValueError(f"{name} {value:g} Hz has no TI code; choose one of {[int(v) for v in table]}")


def _num(value: float) -> str:
    return f"{value:.6g}"


#: The RadarHD AWR1843 + DCA1000 profile (the default).
AWR1843_RADARHD = RadarConfig()
