"""Realism sweep (``radarsim realism-sweep``): small matched synthetic datasets (same offices, walks
and seeds) for candidate simulator settings, each scored against real radar images with
``radarsim inspect``'s statistics (``radarapps.analysis.realism.realism_distance``; 0 = identical).
The winner set the simulator's defaults (``radarsim.dataset.knobs.REALISM_DEFAULTS``). Candidates
are relative to the datasheet physics (``realism_defaults=False``); the shipped defaults are scored
as one more candidate. Resumable: finished candidate datasets are reused.

Calibration with a maintained optimiser instead of hand rounds (``calibrate``): Optuna's TPE sampler
proposes settings of the knobs in ``SEARCH_SPACE`` (the ``SEARCH_KNOBS``, each over its range in the
knob registry ``radarsim.dataset.knobs.KNOBS``; relative to the datasheet physics), each scored
against the *fit* half of the real training trajectories (every other one, sorted), and the best is
then scored against the other half and the real test set, which never steered it. The study is a
journal file in the output folder, so an interrupted calibration goes on where it stopped.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np

from radarapps.analysis.realism import realism_distance
from radarapps.analysis.statistics import compare_statistics, frame_statistics
from radarcore.data import RadarHDDataset
from radarsim.dataset.config import GenerateConfig
from radarsim.dataset.generate import generate
from radarsim.dataset.knobs import REALISM_DEFAULTS, search_space

#: the candidates tried for the shipped defaults (overrides relative to the code's defaults)
CANDIDATES: dict[str, dict[str, float]] = {
    "untuned": {},
    "diffuse x2": {"office.diffuse_scale": 2.0},
    "roughness x2": {"office.roughness_scale": 2.0},
    "noise figure 35 dB": {"radar.noise_figure_db": 35.0},
    "rx gain 42 dB (ADC clipping)": {"radar.rx_gain_db": 42.0},
    "channel 20 deg / 1 dB": {"receiver.channel_phase_rms_deg": 20.0, "receiver.channel_gain_rms_db": 1.0},
    "channel 40 deg / 2 dB": {"receiver.channel_phase_rms_deg": 40.0, "receiver.channel_gain_rms_db": 2.0},
    "channel 60 deg / 3 dB": {"receiver.channel_phase_rms_deg": 60.0, "receiver.channel_gain_rms_db": 3.0},
    "channel 40/2 + roughness x2": {"receiver.channel_phase_rms_deg": 40.0, "receiver.channel_gain_rms_db": 2.0,
                                    "office.roughness_scale": 2.0},
    "channel 40/2 + roughness x2 + diffuse x2": {"receiver.channel_phase_rms_deg": 40.0,
                                                 "receiver.channel_gain_rms_db": 2.0,
                                                 "office.roughness_scale": 2.0, "office.diffuse_scale": 2.0},
}


#: the knobs ``calibrate`` searches
SEARCH_KNOBS = ("office.roughness_scale", "office.diffuse_scale", "office.details", "office.clutter",
                "receiver.channel_phase_rms_deg", "receiver.channel_gain_rms_db", "radar.noise_figure_db")
#: what ``calibrate`` searches: knob → (low, high, log scale), the registry's ranges
SEARCH_SPACE: dict[str, tuple[float, float, bool]] = search_space(SEARCH_KNOBS)
#: ``real_halves``' halves: which steers the search
HALVES = ("even", "odd")


def load_candidates(path: Path | None) -> dict[str, dict[str, float]]:
    """The candidates of a JSON file ``{"name": {"knob": value, …}, …}``, or ``CANDIDATES`` without one."""
    if path is None:
        return dict(CANDIDATES)
    try:
        candidates = json.loads(Path(path).read_text())
    except json.JSONDecodeError as exc:
        raise ValueError(f"--candidates {path}: not valid JSON ({exc})") from None
    if not isinstance(candidates, dict) or not all(isinstance(v, dict) for v in candidates.values()):
        raise ValueError(f"--candidates {path}: expected {{\"name\": {{\"knob\": value, …}}, …}}")
    return candidates


def real_halves(real: str | Path) -> tuple[list[Path], list[Path]]:
    """The real training trajectories' files, sorted, dealt into (fit, held-out) halves."""
    files = sorted(Path(real).glob("*.tar.gz")) or sorted(p for p in Path(real).iterdir() if p.is_dir())
    if len(files) < 2:
        raise ValueError(f"{real}: need at least two trajectory tars to split into halves")
    return files[0::2], files[1::2]


def score(folder: Path, real_stats: dict) -> dict:
    """Realism distance and its terms of a generated dataset against real statistics."""
    stats = frame_statistics(RadarHDDataset.open(folder), 1)
    distances = compare_statistics(stats, real_stats)
    return {"distance": realism_distance(distances), "radar_nonzero_median": float(np.median(stats["radar_nonzero"])),
            "blobs_median": float(np.median(stats["structure"]["blobs"])),
            "range_bands_median": float(np.median(stats["structure"]["range_bands"])), **distances}


def run_sweep(real: str | Path, out: Path, candidates: dict[str, dict[str, float]] | None = None, *,
              trajectories: int = 6, frames: int = 6, rays: int = 100_000, seed: int = 0, real_every: int = 10,
              progress: Callable[[str], None] | None = None) -> dict:
    """Generate a matched dataset ``OUT/c<k>`` per candidate (``CANDIDATES`` by default, plus the
    shipped defaults), score each against every ``real_every``-th real frame and write
    ``OUT/sweep.json``; returns its report (``best``: the candidate of the smallest distance)."""
    candidates = dict(CANDIDATES if candidates is None else candidates)
    if REALISM_DEFAULTS and REALISM_DEFAULTS not in candidates.values():
        candidates = {**candidates, "shipped defaults": dict(REALISM_DEFAULTS)}
    real_stats = frame_statistics(RadarHDDataset.open(real), real_every)
    out = Path(out)
    rows = []
    for k, (name, overrides) in enumerate(candidates.items()):
        folder = out / f"c{k}"
        config = GenerateConfig(out=str(folder), trajectories=trajectories, frames=frames, rays=rays,
                                seed=seed, realism_defaults=False, overrides=overrides or None)
        generate(config, progress=False)
        stats = frame_statistics(RadarHDDataset.open(folder), 1)
        distances = compare_statistics(stats, real_stats)
        rows.append({"name": name, "overrides": overrides, "dataset": str(folder),
                     "radar_nonzero_mean": float(stats["radar_nonzero"].mean()),
                     "distance": realism_distance(distances), **distances})
        r = rows[-1]
        r["radar_nonzero_p10_median_p90"] = np.percentile(stats["radar_nonzero"], [10, 50, 90]).tolist()
        p10, p50, p90 = r["radar_nonzero_p10_median_p90"]
        if progress:
            progress(f"{name:32s} distance {r['distance']:.3f}  nonzero p10/50/90 {p10:5.0f}/{p50:5.0f}/{p90:5.0f} "
                     f"(mean ratio {r['radar_nonzero_mean_ratio']:.2f})  range EMD {r['radar_range_emd_m']:.2f} m  "
                     f"hist TV {r['radar_histogram_total_variation']:.3f}  azimuth EMD "
                     f"{r['radar_azimuth_emd_deg']:.1f} deg")
    best = min(rows, key=lambda r: r["distance"])
    real_nz = np.percentile(real_stats["radar_nonzero"], [10, 50, 90]).tolist()
    if progress:
        progress(f"real: nonzero p10/50/90 {real_nz[0]:.0f}/{real_nz[1]:.0f}/{real_nz[2]:.0f}")
    report = {"real": str(real), "real_radar_nonzero_p10_median_p90": real_nz,
              "frames_per_candidate": trajectories * frames, "candidates": rows, "best": best["name"]}
    out.mkdir(parents=True, exist_ok=True)
    (out / "sweep.json").write_text(json.dumps(report, indent=1) + "\n")
    return report


def calibrate(real: str | Path, real_test: str | Path, out: Path, trials: int, *, real_half: str = "even",
              trajectories: int = 6, frames: int = 6, rays: int = 100_000, seed: int = 0, real_every: int = 10,
              progress: Callable[[str], None] | None = None) -> dict:
    """Optuna (TPE) over ``SEARCH_SPACE``: ``trials`` settings (a rerun adds the missing ones), each a
    dataset ``OUT/trial<n>`` scored on the ``real_half`` half of ``real_halves(real)``; the best is
    then scored on the other half and on ``real_test``. Writes ``OUT/calibration.json`` and returns it."""
    import optuna
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend

    if real_half not in HALVES:
        raise ValueError(f"--real-half {real_half!r}: choose {' or '.join(HALVES)}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    fit, held_out = real_halves(real)
    if real_half == "odd":
        fit, held_out = held_out, fit
    fit_stats = frame_statistics(RadarHDDataset.open(fit), real_every)

    def objective(trial) -> float:
        overrides = {knob: trial.suggest_float(knob, low, high, log=log)
                     for knob, (low, high, log) in SEARCH_SPACE.items()}
        folder = out / f"trial{trial.number}"
        generate(GenerateConfig(out=str(folder), trajectories=trajectories, frames=frames, rays=rays,
                                seed=seed, realism_defaults=False, overrides=overrides), progress=False)
        result = score(folder, fit_stats)
        for key in ("radar_nonzero_median", "blobs_median", "range_bands_median", "structure_log10_emd"):
            trial.set_user_attr(key, result[key])
        if progress:
            progress(f"trial {trial.number}: distance {result['distance']:.3f}  nonzero "
                     f"{result['radar_nonzero_median']:.0f}  blobs {result['blobs_median']:.0f}  bands "
                     f"{result['range_bands_median']:.0f}  "
                     + " ".join(f"{k.split('.')[-1]}={v:.3g}" for k, v in overrides.items()))
        return result["distance"]

    study = optuna.create_study(study_name="realism", direction="minimize", load_if_exists=True,
                                storage=JournalStorage(JournalFileBackend(str(out / "study.journal"))),
                                sampler=optuna.samplers.TPESampler(seed=seed))
    done = len([t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE])
    if done < trials:
        study.optimize(objective, n_trials=trials - done)
    best = study.best_trial
    held_stats = frame_statistics(RadarHDDataset.open(held_out), real_every)
    test_stats = frame_statistics(RadarHDDataset.open(real_test), real_every)
    folder = out / f"trial{best.number}"
    report = {"fit_trajectories": [p.name for p in fit], "held_out_trajectories": [p.name for p in held_out],
              "trials": len(study.trials),
              "best_trial": best.number, "best_overrides": best.params, "fit_distance": best.value,
              "held_out": score(folder, held_stats), "test": score(folder, test_stats),
              "trials_table": [{"number": t.number, "distance": t.value, **t.params, **t.user_attrs}
                               for t in study.trials if t.value is not None]}
    (out / "calibration.json").write_text(json.dumps(report, indent=1) + "\n")
    return report
