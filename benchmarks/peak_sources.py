"""Which office objects make the strongest return of a generated dataset's frames (a diagnostic).

For every ``--every``-th frame of each walk, the frame's paths are traced again exactly as
``radarsim generate`` traced them (same office, pose and tracer seed), and the received power of
the paths within ``--window`` of the range of the frame's brightest pixel (``strongest_return``;
power with both element gains) is shared out over the office box that holds each path's last
interaction (``desk``, ``room_front``, …; ``?`` where none does) and direct (one bounce) or multipath.
Frames whose peak lies within 1.5 m ("near") and beyond it ("far") are summed apart.

    .venv/bin/python benchmarks/peak_sources.py data/s10_def77 --every 6

Procedural-office datasets only (``generate`` without ``--mesh`` or ``--poses``).
"""

from __future__ import annotations

import argparse
import json
import re
from collections import defaultdict
from pathlib import Path

import numpy as np


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("dataset", type=Path, help="a folder written by radarsim generate (procedural offices)")
    parser.add_argument("--every", type=int, default=6, help="every n-th frame of each walk")
    parser.add_argument("--window", type=float, default=0.06, help="paths within this of the peak's range [m]")
    parser.add_argument("--top", type=int, default=8, help="sources listed per group")
    args = parser.parse_args()

    from radarapps.analysis.statistics import PEAK_NEAR_M, strongest_return
    from radarcore.data import RadarHDDataset
    from radarsim.dataset.config import GenerateConfig
    from radarsim.dataset.pipeline import set_up, tracer_settings
    from radarsim.dataset.world import procedural_office
    from radarsim.propagation.tracing import RadarPose, trace

    config = GenerateConfig.model_validate(json.loads((args.dataset / "generate.json").read_text()))
    if config.mesh or config.poses:
        parser.error(f"{args.dataset}: made from a mesh or pose files; this diagnostic needs procedural offices")
    dataset = RadarHDDataset.open(args.dataset)
    shares = {"near": defaultdict(float), "far": defaultdict(float)}
    frames = {"near": 0, "far": 0}
    for k, traj in enumerate(config.trajectory_names()):
        setup = set_up(config, k)
        boxes = [(re.sub(r"_\d+$", "", name), lo - 0.01, hi + 0.01)
                 for name, lo, hi, _ in procedural_office(config, k).boxes]
        array = setup.synthesizer.array
        walk = setup.trajectory
        for i in range(0, config.frames, args.every):
            peak = strongest_return(dataset.radar(traj, i), dataset.lidar(traj, i))
            if not np.isfinite(peak["peak_range_m"]):
                continue
            traced = trace(setup.world.scene, RadarPose(walk.positions_m[i], walk.rotation(i), walk.velocity(i)),
                           setup.radar.wavelength_m,
                           tracer_settings(setup, config, k, i))
            paths = traced.paths
            power = np.abs(paths.amplitude) ** 2 * array.tx_pattern(paths.departure) * array.rx_pattern(paths.arrival)
            picked = np.flatnonzero(np.abs(paths.length_m / 2 - peak["peak_range_m"]) < args.window)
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
    for group, summed in shares.items():
        ranked = sorted(summed.items(), key=lambda item: -item[1])[:args.top]
        print(f"peak {'within' if group == 'near' else 'beyond'} {PEAK_NEAR_M:g} m, {frames[group]} frames: "
              + ", ".join(f"{name} {value / max(frames[group], 1):.2f}" for name, value in ranked))


if __name__ == "__main__":
    main()
