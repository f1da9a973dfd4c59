"""FMCW synthesis: from propagation paths to the ADC cube an AWR1843 + DCA1000 records.

Signal model (conventions doc §7, checked against the RadarHD DSP's sign conventions): for a
path of delay τ the complex beat sample is

    a · exp(+j·2π·(f0·τ − S·τ²/2 + (S·τ + f0·L̇/c)·t)),   t = adc_start + n / fs from the ramp start,

with τ = L/c evaluated at each chirp's own ramp start (so motion gives the TX-to-TX phase steps of
TDM-MIMO), L the path length from the transmitting element to the receiving element
(``L − tx·u_dep − rx·u_arr`` in the far field, plus twice the board's ``range_bias_m``), −S·τ²/2
the residual video phase, and f0·L̇/c the intra-chirp Doppler shift. The term S·L̇·t²/c (range
migration within one ramp, below 0.02 rad at 4 m/s) is neglected; ``beat_signal_exact`` keeps it,
for tests.

Amplitudes: a path's ``amplitude`` is the complex field ratio without antenna gains, so that the
received power is P_tx · G_tx(departure) · G_rx(arrival) · |amplitude|² (the tracer applies the
radar equation; ``point_target_paths`` does it for point scatterers). Each beat tone passes the IF
high-pass filters (``if_highpass_response``). The receiver adds thermal
noise k·T0·B·NF (B = fs, complex sampling), the RX gain, then the ADC quantises to ``adc_bits``
with clipping. Every sum over paths is a non-uniform DFT evaluated with finufft (type 1).
"""

from __future__ import annotations

import contextlib
import functools
import os
import sys
import threading
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from functools import partial
from typing import Literal

import numpy as np

from radarsim.backend import aligned_arrays, drjit_llvm
from radarsim.constants import BOLTZMANN_J_PER_K, REFERENCE_TEMPERATURE_K, SPEED_OF_LIGHT_M_PER_S
from radarsim.propagation.paths import Paths
from radarsim.radar.antenna import AntennaArray, CosinePattern, awr1843boost, cosine_pattern
from radarsim.radar.config import RadarConfig

C = SPEED_OF_LIGHT_M_PER_S
#: up to this many paths a channel is summed directly (a transform's set-up costs more)
DIRECT_MAX_PATHS = 16
#: the tolerance asked of finufft in single precision. finufft 2.6 and later refuse a tolerance
#: below the rounding floor of a float32 transform of N modes (about N·4e-8: 2.1e-5 at 512 samples);
#: ``single_nufft_eps`` then takes the smallest one the installed finufft accepts
SINGLE_NUFFT_EPS = 1e-6
#: above this tolerance a "single" transform runs in double precision at ``nufft_eps`` instead
SINGLE_NUFFT_EPS_MAX = 1e-4
_EPS_STEP = 10 ** (1 / 8)  # the steps in which ``single_nufft_eps`` raises the tolerance


@dataclass
class ReceiverOptions:
    """Impairments added by the receiver; each can be turned off for tests."""

    thermal_noise: bool = True
    quantize: bool = True  #: round and clip to the ADC's signed range
    leakage_db: float | None = -60.0  #: TX→RX coupling power relative to P_tx [dB]; None = off
    if_highpass: bool = True  #: the IF chain's two first-order high-pass filters (config corners)
    leakage_length_m: float = 0.04  #: electrical length of the coupling path [m] (range bin 0–1)
    phase_noise_rad_rms: float = 0.0  #: white LO phase jitter per ADC sample, common to all RX [rad]
    #: fixed per-(TX, RX) channel mismatch of an uncalibrated board, drawn once per Synthesizer:
    #: gain error rms [dB] and phase error rms [deg]; it raises the azimuth sidelobes
    channel_gain_rms_db: float = 0.0
    channel_phase_rms_deg: float = 0.0
    #: gain of TX2's chirps relative to TX0's [dB] (a TX output back-off or a weak/disabled TX2):
    #: the eight-element virtual row then tapers to its TX0 half, widening the azimuth beam. The
    #: shipped real captures' azimuth response matches a four-element row (TX2 ≥ 20 dB down).
    tx2_gain_db: float = 0.0
    nufft_eps: float = 1e-9  #: finufft relative tolerance (double precision)
    #: "single": each chirp's delay and phase in float64, each RX channel's offset from it, the
    #: cosine-pattern antenna gains and finufft in float32 at ε = ``single_nufft_eps(N)`` (1e-6 where
    #: finufft accepts it, as up to 2.5; 2.4e-5 at N = 512 on finufft 2.6); its error is below
    #: Σ|a|·``single_error_per_path(N)`` = Σ|a|·(N·π·2⁻²⁴ + 2ε + 2e-5 + 1e-5) (ω rounded to float32,
    #: finufft's tolerance, the float32 channel offsets: a few roundings of terms below 4 cycles, the
    #: gains' exp2 of log2 sums). Where finufft accepts no ε up to ``SINGLE_NUFFT_EPS_MAX`` (very long
    #: chirps) the transform runs in double precision. "double": float64 at ``nufft_eps``
    nufft_precision: Literal["single", "double"] = "single"
    #: the AWR1843BOOST element pattern G0·cos(az)^qa·cos(el)^qe of the default array (``cosine_pattern``;
    #: an explicitly given ``Synthesizer.array`` keeps its own)
    element_azimuth_exponent: float = 1.2
    element_elevation_exponent: float = 6.0
    threads: int = field(default_factory=lambda: os.cpu_count() or 1)  #: channels summed in parallel
    seed: int | None = 0


@dataclass
class Synthesizer:
    """Turns path lists into ADC cubes for one radar (configuration + antenna array)."""

    config: RadarConfig = field(default_factory=RadarConfig)
    array: AntennaArray | None = None
    options: ReceiverOptions = field(default_factory=ReceiverOptions)

    def __post_init__(self) -> None:
        if self.array is None:
            pattern = cosine_pattern(azimuth_exponent=self.options.element_azimuth_exponent,
                                     elevation_exponent=self.options.element_elevation_exponent)
            self.array = awr1843boost(self.config.start_frequency_hz, pattern)
        if self.array.n_rx < self.config.rx_channels:
            raise ValueError(f"array has {self.array.n_rx} RX, config enables {self.config.rx_channels}")
        if max(self.config.tx_order) >= self.array.n_tx:
            raise ValueError(f"tx_order {self.config.tx_order} uses a TX the array lacks ({self.array.n_tx})")
        self._rng = np.random.default_rng(self.options.seed)
        mismatch = np.random.default_rng(None if self.options.seed is None else [self.options.seed, 7])
        shape = (self.array.n_tx, self.array.n_rx)
        gain_db = mismatch.normal(0.0, 1.0, shape) * self.options.channel_gain_rms_db
        phase = np.radians(mismatch.normal(0.0, 1.0, shape) * self.options.channel_phase_rms_deg)
        self.channel_error = 10 ** (gain_db / 20) * np.exp(1j * phase)  #: ``[tx, rx]`` complex gain
        if self.array.n_tx > 2:
            self.channel_error[2] *= 10 ** (self.options.tx2_gain_db / 20)

    @property
    def full_scale_w(self) -> float:
        return 10 ** (self.config.adc_full_scale_dbm / 10) * 1e-3

    @property
    def code_scale(self) -> float:
        """ADC codes per sqrt(W) at the ADC input (a full-scale tone has amplitude 2^(bits−1))."""
        return 2 ** (self.config.adc_bits - 1) / np.sqrt(self.full_scale_w)

    def noise_power_w(self) -> float:
        """Thermal noise power per complex sample at the ADC input: k·T0·fs·NF·G_rx [W]."""
        c = self.config
        return (BOLTZMANN_J_PER_K * REFERENCE_TEMPERATURE_K * c.sample_rate_hz
                * 10 ** (c.noise_figure_db / 10) * 10 ** (c.rx_gain_db / 10))

    def chirp_indices(self, chirps: Literal["first_loop", "all"] | np.ndarray) -> np.ndarray:
        if isinstance(chirps, str):
            if chirps == "first_loop":
                return np.arange(len(self.config.tx_order))
            if chirps == "all":
                return np.arange(self.config.chirps_per_frame)
            raise ValueError(f"chirps must be 'first_loop', 'all' or indices, got {chirps!r}")
        return np.asarray(chirps, dtype=np.int64)

    def power_scale(self) -> float:
        """P_tx [W] × the RX chain's gain: a path's power at the ADC input per unit |a|²·G_tx·G_rx."""
        c = self.config
        return 10 ** (c.tx_power_dbm / 10) * 1e-3 * 10 ** (c.rx_gain_db / 10)

    def path_voltages(self, paths: Paths) -> np.ndarray:
        """Complex amplitude of each path at the ADC input [sqrt(W)], antenna gains included, ``[p]``."""
        assert self.array is not None
        gain = self.array.tx_pattern(paths.departure) * self.array.rx_pattern(paths.arrival)
        return paths.amplitude * np.sqrt(gain * self.power_scale())

    def signal(self, paths: Paths, chirps: Literal["first_loop", "all"] | np.ndarray = "first_loop",
               frame_start_s: float = 0.0, method: Literal["nufft", "direct"] = "nufft",
               range_bias_m: float | None = None) -> np.ndarray:
        """Noise-free beat signal at the ADC input [sqrt(W)], ``[chirp, rx, sample]`` complex128
        (the transform in ``nufft_precision``; up to ``DIRECT_MAX_PATHS`` paths summed directly).

        Every path is ``range_bias_m`` further than its length says (default: the config's; the
        TX→RX leakage takes 0, its ``leakage_length_m`` is already where it appears).

        ``frame_start_s`` is the time of the frame's first chirp after the instant the paths
        describe: each path's length moves by ``length_rate_m_per_s`` × (that time + the chirp's
        start). Paths traced at the frame's own pose take 0; only a path list reused for later
        frames (a static scene seen by a moving radar) takes the time since it was traced.

        ``method="nufft"`` evaluates the phases of a loop's channels in one Dr.Jit kernel
        (``_nufft_inputs``) and sums each channel with one finufft call; ``method="direct"``
        evaluates every channel's phase with NumPy and sums by brute force (the reference of tests
        and benchmarks).
        """
        c = self.config
        bias_m = c.range_bias_m if range_bias_m is None else float(range_bias_m)
        idx = self.chirp_indices(chirps)
        out = np.zeros((len(idx), c.rx_channels, c.adc_samples), dtype=np.complex128)
        if len(paths) == 0 or len(idx) == 0:
            return out
        if method not in ("nufft", "direct"):
            raise ValueError(f"method must be 'nufft' or 'direct', got {method!r}")
        if not np.isfinite(frame_start_s):
            raise ValueError(f"frame start time {frame_start_s} is not finite: check the pose file's timestamps")
        if len(paths) <= DIRECT_MAX_PATHS:  # a transform costs more than the sum (the TX leakage)
            method = "direct"
        if method == "direct":
            _check_finite(paths)
            voltages = self.path_voltages(paths)
        starts = frame_start_s + c.chirp_start_times_s()[idx]
        tx = c.chirp_tx()[idx]
        block = max(1, len(c.tx_order))  # one TDM loop at a time bounds the memory to [loop, rx, p]
        with ThreadPoolExecutor(self.options.threads) as pool:
            for b in range(0, len(idx), block):
                sl = slice(b, b + block)
                jobs = [(ci, r) for ci in range(len(idx[sl])) for r in range(c.rx_channels)]
                if method == "direct":
                    tau = self._channel_delays(paths, starts[sl], tx[sl], bias_m)  # (chirp, rx, p)
                    work = partial(self._direct_sum, voltages=voltages, paths=paths)
                    results = pool.map(lambda job, tau=tau, work=work: work(tau[job]), jobs)
                else:
                    omegas, weights = self._nufft_inputs(paths, starts[sl], tx[sl], bias_m)
                    if len(omegas[0]) == 0:  # every path has zero gain (behind the antennas)
                        continue
                    results = pool.map(self._nufft_sum, omegas, weights)
                for (ci, r), samples in zip(jobs, results, strict=True):
                    out[b + ci, r] = samples
        return out

    def _channel_delays(self, paths: Paths, chirp_start_s: np.ndarray, tx: np.ndarray,
                        range_bias_m: float = 0.0) -> np.ndarray:
        """τ [s] of every (chirp, rx, path) at the chirp's ramp start, ``[chirp, rx, p]``."""
        assert self.array is not None
        tx_offset = paths.departure @ self.array.tx_positions_m.T  # (p, tx)
        rx_offset = paths.arrival @ self.array.rx_positions_m[: self.config.rx_channels].T  # (p, rx)
        moved = paths.length_rate_m_per_s[None, None, :] * chirp_start_s[:, None, None] + 2 * range_bias_m
        length = paths.length_m[None, None, :] + moved - tx_offset.T[tx][:, None, :] - rx_offset.T[None, :, :]
        return length / C

    def _direct_sum(self, tau: np.ndarray, voltages: np.ndarray, paths: Paths) -> np.ndarray:
        """Σ_p of one (chirp, rx) channel from its delays ``tau`` [s], by brute force: ``[sample]``."""
        c = self.config
        f0, slope, fs = c.start_frequency_hz, c.slope_hz_per_s, c.sample_rate_hz
        beat_hz = slope * tau + f0 * paths.length_rate_m_per_s / C
        phase0 = 2 * np.pi * (f0 * tau - 0.5 * slope * tau**2 + beat_hz * c.adc_start_time_s)
        weights = voltages * np.exp(1j * phase0)
        if self.options.if_highpass:
            weights = weights * if_highpass_response(beat_hz, c.hpf1_corner_hz, c.hpf2_corner_hz)
        omega = 2 * np.pi * beat_hz / fs
        out = np.zeros(c.adc_samples, dtype=np.complex128)
        for start in range(0, len(omega), 4096):  # chunks bound the [n, p] matrix
            sl = slice(start, start + 4096)
            out += np.exp(1j * np.outer(np.arange(c.adc_samples), omega[sl])) @ weights[sl]
        return out

    def _nufft_inputs(self, paths: Paths, chirp_start_s: np.ndarray, tx: np.ndarray,
                      range_bias_m: float = 0.0) -> tuple[list[np.ndarray], list[np.ndarray]]:
        """Every (chirp, rx) channel's finufft points ω [rad/sample] and weights (antenna gains, the
        IF high-pass and the N/2 mode shift applied), one ``[p']`` array each in chirp-major order
        (views of Dr.Jit's buffers), float32 / complex64 for a
        "single" ``nufft_precision`` and float64 / complex128 for "double": the phases of all
        channels of a loop in one Dr.Jit kernel (the chirp times, element positions and pattern
        parameters enter as opaque values and the inputs as aligned buffers, so a new frame
        compiles nothing). Paths of zero voltage (behind either antenna, or of zero amplitude) add
        nothing and are left out first, so that p' <= p; a non-finite input raises ``ValueError``.

        Antenna gains: ``CosinePattern`` elements (the default array's) are evaluated in the kernel
        as exp2 of a sum of log2 terms; any other pattern callable runs in NumPy first
        (``path_voltages``).

        Each chirp's delay τ₀ from its TX element, with its phase in cycles reduced to [0, 1), is
        computed once per path in float64; each RX element then moves τ by δτ = −rx·u_arr/c (a few
        mm: at most 2 cycles of phase) and the channel's phase, beat frequency and weights follow
        from τ₀ and δτ in the channel precision (float32 for "single", so the sincos, the
        high-pass and the weights run at twice the vector width). Exact rearrangement:
        φ(τ₀ + δτ) = φ(τ₀) + f0·δτ − S·(τ₀·δτ + δτ²/2) + S·δτ·t_adc."""
        import drjit as dr

        llvm = drjit_llvm()
        f64 = llvm.Float64
        single = self.options.nufft_precision == "single"
        work = llvm.Float32 if single else f64
        c = self.config
        assert self.array is not None
        f0, slope, fs, half = c.start_frequency_hz, c.slope_hz_per_s, c.sample_rate_hz, c.adc_samples // 2
        patterns = (self.array.tx_pattern, self.array.rx_pattern)
        gains_in_kernel = all(isinstance(p, CosinePattern) for p in patterns)
        amplitude = paths.amplitude if gains_in_kernel else self.path_voltages(paths)
        columns = aligned_arrays(f64, paths.length_m, paths.length_rate_m_per_s, *paths.departure.T,
                                 *paths.arrival.T, amplitude.real, amplitude.imag)

        def log2_gain(departure, arrival):  # log2 of G_tx·G_rx, −inf behind either element
            def opaque(value):
                return dr.opaque(work, float(value))
            return (patterns[0].drjit_log2_gain(work(departure[0]), work(departure[1]), opaque)
                    + patterns[1].drjit_log2_gain(work(arrival[0]), work(arrival[1]), opaque))

        def finite(length, rate, directions, v_re, v_im):
            return dr.isfinite(length + rate + sum(directions)) & dr.isfinite(v_re + v_im)

        keep = (columns[8] != 0) | (columns[9] != 0)
        if gains_in_kernel:
            keep &= log2_gain(columns[2:5], columns[5:8]) != -np.inf
        keep |= ~finite(columns[0], columns[1], columns[2:8], columns[8], columns[9])  # to be refused below
        index = dr.compress(keep)
        if len(index) == 0:  # every path behind the antennas
            channels = len(chirp_start_s) * c.rx_channels
            return ([np.empty(0, np.float32 if single else np.float64)] * channels,
                    [np.empty(0, np.complex64 if single else np.complex128)] * channels)
        if len(index) < len(paths):
            columns = [dr.gather(f64, column, index) for column in columns]
        length, rate, *directions, v_re, v_im = columns
        departure, arrival = directions[:3], directions[3:]
        v_re, v_im, arrival_w = work(v_re), work(v_im), [work(a) for a in arrival]
        if gains_in_kernel:  # v = a · sqrt(G_tx · G_rx · P_tx · G_rx_chain)
            scale = dr.exp2(0.5 * (log2_gain(departure, arrival) + dr.opaque(work, np.log2(self.power_scale()))))
            v_re, v_im = v_re * scale, v_im * scale
        corners = (c.hpf1_corner_hz, c.hpf2_corner_hz) if self.options.if_highpass else ()
        rx_delays = [sum(arrival_w[i] * dr.opaque(work, -float(x) / C) for i, x in enumerate(position))
                     for position in self.array.rx_positions_m[: c.rx_channels]]
        kept = len(index)
        pair = llvm.Array2f if single else llvm.Array2f64
        # NumPy views each channel's ω and its weights, scattered as interleaved (re, im) pairs into a
        # buffer of their own (one scatter per target keeps it one kernel), without a copy; a NaN or
        # inf anywhere (it would crash finufft) raises a flag
        outputs = []
        flag = dr.zeros(llvm.UInt32, 1)
        dr.scatter(flag, llvm.UInt32(1), llvm.UInt32(0), active=~finite(length, rate, directions, v_re, v_im))
        path = dr.arange(llvm.UInt32, kept)
        bias = dr.opaque(f64, 2 * range_bias_m)  # the two-way range bias, on every path
        for start, t in zip(chirp_start_s, tx, strict=True):
            moved = length + rate * dr.opaque(f64, float(start)) + bias
            tx_offset = sum(departure[i] * dr.opaque(f64, float(x)) for i, x in enumerate(self.array.tx_positions_m[t]))
            tau0 = (moved - tx_offset) / C
            beat0 = slope * tau0 + (f0 / C) * rate
            omega0 = (2 * np.pi / fs) * beat0
            omega0 = omega0 - (2 * np.pi) * dr.round(omega0 / (2 * np.pi))  # [−π, π]
            # finufft returns modes k = −N/2 … N/2−1; sample n = k + N/2 needs the factor exp(i·N/2·ω):
            # its cycles join the phase's here, in float64, so that the channels add small terms only
            cycles0 = f0 * tau0 - 0.5 * slope * tau0 * tau0 + beat0 * c.adc_start_time_s + (half / (2 * np.pi)) * omega0
            fraction0, tau0_w, omega0, beat0 = work(cycles0 - dr.floor(cycles0)), work(tau0), work(omega0), work(beat0)
            for dtau in rx_delays:
                # δ cycles of the phase, the beat (S·δτ) and the N/2 shift, each at most a few cycles
                cycles = fraction0 + (f0 + slope * c.adc_start_time_s + half * slope / fs) * dtau \
                    - slope * (tau0_w * dtau + 0.5 * dtau * dtau)
                beat = beat0 + slope * dtau
                omega = omega0 + (2 * np.pi * slope / fs) * dtau
                omega = omega - (2 * np.pi) * dr.round(omega / (2 * np.pi))  # [−π, π]
                sin, cos = dr.sincos((2 * np.pi) * (cycles - dr.floor(cycles)))
                w_re, w_im = v_re * cos - v_im * sin, v_re * sin + v_im * cos
                f2 = beat * beat
                for corner in corners:  # (j f/fc) / (1 + j f/fc) = (f² + j f fc) / (f² + fc²)
                    h_re, h_im = f2 / (f2 + corner**2), beat * corner / (f2 + corner**2)
                    w_re, w_im = w_re * h_re - w_im * h_im, w_re * h_im + w_im * h_re
                weights = dr.empty(work, 2 * kept)
                dr.scatter(weights, pair(w_re, w_im), path)
                outputs.append((omega, weights))
        dr.eval(outputs, flag)
        if flag.numpy()[0]:
            _check_finite(paths)
            raise ValueError("non-finite path voltages: check the antenna pattern and the paths' amplitudes")
        complex_type = np.complex64 if single else np.complex128
        omegas = [omega.numpy() for omega, _ in outputs]
        weights = [w.numpy().view(complex_type) for _, w in outputs]
        return omegas, weights

    def _nufft_sum(self, omega: np.ndarray, weights: np.ndarray) -> np.ndarray:
        """Σ_p of one channel with one finufft type-1 transform: ``[sample]``."""
        eps = self.options.nufft_eps
        if omega.dtype != np.float64:
            single = single_nufft_eps(self.config.adc_samples)
            if single is None:  # this finufft refuses float32 at this length: double precision
                omega, weights = omega.astype(np.float64), weights.astype(np.complex128)
            else:
                eps = max(eps, single)
        plan = _finufft_plan(self.config.adc_samples, eps, weights.dtype)
        plan.setpts(omega)
        return plan.execute(weights)

    def leakage_paths(self) -> Paths:
        """The TX→RX coupling as one short path per frame (power leakage_db below P_tx at the RX)."""
        o = self.options
        if o.leakage_db is None:
            return Paths.empty()
        gain_peak = float(self.array.tx_pattern(np.array([[1.0, 0, 0]]))[0] * self.array.rx_pattern(
            np.array([[1.0, 0, 0]]))[0])
        amplitude = np.sqrt(10 ** (o.leakage_db / 10) / gain_peak)
        return Paths([o.leakage_length_m], [amplitude], [[1.0, 0, 0]], [[1.0, 0, 0]], bounces=[0])

    def frame(self, paths: Paths, chirps: Literal["first_loop", "all"] | np.ndarray = "first_loop",
              frame_start_s: float = 0.0) -> np.ndarray:
        """ADC codes of one frame, ``[chirp, rx, sample]`` complex64 (integer-valued when quantised)."""
        return self.receive(self.signal(paths, chirps, frame_start_s), chirps, frame_start_s)

    def receive(self, signal: np.ndarray, chirps: Literal["first_loop", "all"] | np.ndarray = "first_loop",
                frame_start_s: float = 0.0) -> np.ndarray:
        """The receiver on a noise-free beat signal ``[chirp, rx, sample]`` [sqrt(W)]: TX→RX leakage,
        channel mismatch, phase noise, thermal noise, ADC quantisation → codes (complex64). Signals of path subsets
        add linearly, so callers may synthesise subsets separately (the multipath labels do)."""
        o = self.options
        if o.leakage_db is not None:
            signal = signal + self.signal(self.leakage_paths(), chirps, frame_start_s, range_bias_m=0.0)
        if not np.all(self.channel_error == 1):  # mismatch drawn, or TX2's gain set
            tx = self.config.chirp_tx()[self.chirp_indices(chirps)]
            signal = signal * self.channel_error[tx][:, : self.config.rx_channels, None]
        if o.phase_noise_rad_rms > 0:
            jitter = self._rng.normal(0.0, o.phase_noise_rad_rms, (signal.shape[0], 1, signal.shape[2]))
            signal = signal * np.exp(1j * jitter)
        if o.thermal_noise:
            sigma = np.sqrt(self.noise_power_w() / 2)
            signal = signal + sigma * (self._rng.standard_normal(signal.shape)
                                       + 1j * self._rng.standard_normal(signal.shape))
        codes = signal * self.code_scale
        if o.quantize:
            limit = 2 ** (self.config.adc_bits - 1)
            codes = (np.clip(np.round(codes.real), -limit, limit - 1)
                     + 1j * np.clip(np.round(codes.imag), -limit, limit - 1))
        return codes.astype(np.complex64)

    def cube(self, frames: list[Paths], chirps: Literal["first_loop", "all"] | np.ndarray = "first_loop") -> np.ndarray:
        """ADC cube ``[frame, chirp, rx, sample]`` complex64 from one path list per frame, each
        describing its own frame's start (as the tracer's paths of that frame's pose do)."""
        return np.stack([self.frame(p, chirps) for p in frames])


_PLANS = threading.local()
_PROBE_LOCK = threading.Lock()


@functools.cache
def single_nufft_eps(modes: int) -> float | None:
    """The tolerance of a float32 finufft type-1 transform of ``modes`` modes: ``SINGLE_NUFFT_EPS``,
    or where the installed finufft refuses it (finufft 2.6 and later, below float32's rounding floor
    at ``modes``) the smallest tolerance it accepts, raised in steps of 10^(1/8); None when it accepts
    none up to ``SINGLE_NUFFT_EPS_MAX`` (the transform then runs in double precision). finufft checks
    the tolerance when points are set, whatever they are, so one point at 0 probes it."""
    import finufft

    eps = SINGLE_NUFFT_EPS
    with _PROBE_LOCK, _quiet_stderr():  # finufft prints each refusal on stderr itself
        while eps <= SINGLE_NUFFT_EPS_MAX * (1 + 1e-9):
            plan = finufft.Plan(1, (modes,), eps=eps, isign=1, nthreads=1, dtype="complex64")
            try:
                plan.setpts(np.zeros(1, np.float32))
                return float(eps)
            except RuntimeError as exc:
                if "tolerance" not in str(exc):
                    raise
            eps *= _EPS_STEP
    return None


def single_error_per_path(modes: int) -> float:
    """The bound of a "single" synthesis's error per sample, per unit of Σ|a| (``ReceiverOptions``):
    N·π·2⁻²⁴ + 2ε + 2e-5 + 1e-5, ε the tolerance finufft runs at (``single_nufft_eps``; in double
    precision ``ReceiverOptions.nufft_eps``'s default)."""
    eps = single_nufft_eps(modes)
    return modes * np.pi * 2.0**-24 + 2 * (ReceiverOptions.nufft_eps if eps is None else eps) + 2e-5 + 1e-5


@contextlib.contextmanager
def _quiet_stderr():
    """File descriptor 2 to /dev/null for the block (messages printed by C libraries)."""
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        with open(os.devnull, "wb") as null:
            os.dup2(null.fileno(), 2)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)


def _finufft_plan(modes: int, eps: float, dtype: np.dtype):
    """This thread's finufft type-1 plan for ``modes`` modes (made once: a plan's set-up costs
    0.3 ms, a call's transform of 250k points 4.5 ms). spread_sort=0: the fine grid (2N points)
    fits in the L1 cache, so sorting the points first costs more than it saves (26 % of a
    125k-point call here, same result)."""
    import finufft

    plans = _PLANS.__dict__.setdefault("plans", {})
    key = (modes, eps, np.dtype(dtype).str)
    if key not in plans:
        plans[key] = finufft.Plan(1, (modes,), eps=eps, isign=1, nthreads=1, spread_sort=0,
                                    dtype=np.dtype(dtype).name)
    return plans[key]


def _check_finite(paths: Paths) -> None:
    """Non-finite inputs would crash finufft (a segfault, not an exception): name the field."""
    for name in ("length_m", "amplitude", "departure", "arrival", "length_rate_m_per_s"):
        values = getattr(paths, name)
        if not np.all(np.isfinite(values)):
            bad = int(np.count_nonzero(~np.isfinite(values)))
            raise ValueError(f"{bad} non-finite value(s) in the paths' {name} (NaN or inf): check the radar pose "
                             f"(position, velocity, rotation) and the scene that produced them")


def if_highpass_response(frequency_hz: np.ndarray, *corners_hz: float) -> np.ndarray:
    """Complex gain of cascaded first-order high-pass filters, Π (j f/f_c) / (1 + j f/f_c). It
    suppresses the near-DC TX leakage and very near targets, as the AWR1843's IF chain does; each
    path's beat tone is a stationary sinusoid, so the gain applies per path."""
    gain = np.ones_like(np.asarray(frequency_hz, dtype=np.float64), dtype=np.complex128)
    for corner in corners_hz:
        x = 1j * np.asarray(frequency_hz) / corner
        gain = gain * x / (1 + x)
    return gain


def beat_signal_exact(synth: Synthesizer, paths: Paths, chirps: np.ndarray, frame_start_s: float = 0.0) -> np.ndarray:
    """Reference: the beat signal with τ evaluated at every ADC sample (no linearisation),
    a brute-force sum over paths. ``[chirp, rx, sample]`` complex128 [sqrt(W)]."""
    c = synth.config
    assert synth.array is not None
    starts = frame_start_s + c.chirp_start_times_s()[chirps]
    tx = c.chirp_tx()[chirps]
    t = c.sample_times_s()
    voltages = synth.path_voltages(paths)
    tx_off = paths.departure @ synth.array.tx_positions_m.T
    rx_off = paths.arrival @ synth.array.rx_positions_m[: c.rx_channels].T
    out = np.zeros((len(chirps), c.rx_channels, c.adc_samples), dtype=np.complex128)
    for ci, (start, t_idx) in enumerate(zip(starts, tx, strict=True)):
        for r in range(c.rx_channels):
            length = (paths.length_m[:, None] + paths.length_rate_m_per_s[:, None] * (start + t[None, :])
                      + 2 * c.range_bias_m - tx_off[:, t_idx, None] - rx_off[:, r, None])  # (p, n)
            tau = length / C
            phase = 2 * np.pi * (c.start_frequency_hz * tau + c.slope_hz_per_s * tau * t[None, :]
                                 - 0.5 * c.slope_hz_per_s * tau**2)
            out[ci, r] = (voltages[:, None] * np.exp(1j * phase)).sum(axis=0)
    return out
