"""Which office objects make the strongest return of a generated dataset's frames
(``radarsim peak-sources``, a diagnostic).

For every ``every``-th frame of each walk, the frame's paths are traced again exactly as
``radarsim generate`` traced them (same office, pose and tracer seed), and the received power of
the paths within ``window_m`` of the range of the frame's brightest pixel (``strongest_return``;
power with both element gains) is shared out over the office box that holds each path's last
interaction (``desk``, ``room_front``, …; ``?`` where none does) and direct (one bounce) or
multipath. Frames whose peak lies within 1.5 m ("near") and beyond it ("far") are summed apart.

Procedural-office datasets only (``generate`` without ``--mesh`` or ``--poses``).
"""

from __future__ import annotations

import json
import re
from collections import defaultdict
from pathlib import Path

import numpy as np

from radarapps.analysis.statistics import PEAK_NEAR_M, strongest_return
from radarcore.data import RadarHDDataset
from radarcore.layout import GENERATE_FILE
from radarsim.dataset.config import GenerateConfig
from radarsim.dataset.pipeline import set_up, tracer_settings
from radarsim.dataset.world import procedural_office
from radarsim.propagation.tracing import RadarPose, trace

#: the two groups of frames, by where their brightest pixel lies
GROUPS = ("near", "far")


def peak_sources(dataset_path: Path, every: int = 6, window_m: float = 0.06) -> dict:
    """Per group (``near``: peak within ``PEAK_NEAR_M``, ``far``: beyond): ``frames``, the frames
    counted, and ``shares``, ``"<object> (direct|multipath)"`` → the peak power's share summed over
    those frames (divide by ``frames`` for the mean share per frame)."""
    dataset_path = Path(dataset_path)
    record = dataset_path / GENERATE_FILE
    if not record.is_file():
        raise ValueError(f"{dataset_path}: no {GENERATE_FILE}; give a folder written by radarsim generate")
    config = GenerateConfig.model_validate(json.loads(record.read_text()))
    if config.mesh or config.poses:
        raise ValueError(f"{dataset_path}: made from a mesh or pose files; this diagnostic needs procedural offices")
    dataset = RadarHDDataset.open(dataset_path)
    shares = {group: defaultdict(float) for group in GROUPS}
    frames = dict.fromkeys(GROUPS, 0)
    for k, traj in enumerate(config.trajectory_names()):
        setup = set_up(config, k)
        boxes = [(re.sub(r"_\d+$", "", name), lo - 0.01, hi + 0.01)
                 for name, lo, hi, _ in procedural_office(config, k).boxes]
        array = setup.synthesizer.array
        walk = setup.trajectory
        for i in range(0, config.frames, every):
            peak = strongest_return(dataset.radar(traj, i), dataset.lidar(traj, i))
            if not np.isfinite(peak["peak_range_m"]):
                continue
            traced = trace(setup.world.scene, RadarPose(walk.positions_m[i], walk.rotation(i), walk.velocity(i)),
                           setup.radar.wavelength_m,
                           tracer_settings(setup, config, k, i))
            paths = traced.paths
            power = np.abs(paths.amplitude) ** 2 * array.tx_pattern(paths.departure) * array.rx_pattern(paths.arrival)
            picked = np.flatnonzero(np.abs(paths.length_m / 2 - peak["peak_range_m"]) < window_m)
            total = power[picked].sum()
            if total <= 0:
                continue
            group = "near" if peak["peak_range_m"] < PEAK_NEAR_M else "far"
            frames[group] += 1
            for j in picked:
                hit = traced.last_hit_m[j]
                name = next((n for n, lo, hi in boxes if np.all(hit >= lo) and np.all(hit <= hi)), "?")
                kind = "direct" if paths.bounces[j] == 1 else "multipath"
                shares[group][f"{name} ({kind})"] += power[j] / total
    return {group: {"frames": frames[group], "shares": dict(shares[group])} for group in GROUPS}


def peak_sources_lines(result: dict, top: int = 8) -> list[str]:
    """One line per group: its frames and its ``top`` sources with their mean share per frame."""
    lines = []
    for group in GROUPS:
        summed, n = result[group]["shares"], result[group]["frames"]
        ranked = sorted(summed.items(), key=lambda item: -item[1])[:top]
        lines.append(f"peak {'within' if group == 'near' else 'beyond'} {PEAK_NEAR_M:g} m, {n} frames: "
                     + ", ".join(f"{name} {value / max(n, 1):.2f}" for name, value in ranked))
    return lines
