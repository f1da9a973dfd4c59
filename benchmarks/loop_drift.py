"""Odometry drift of the real walks where they revisit a place facing the same way:
KISS-ICP poses from each trajectory's lidar images, then ``radarapps.experiments.twin.loop_drift``
(the same check ``radarsim twin`` records), for every trajectory of the given splits.

    .venv/bin/python benchmarks/loop_drift.py [--splits train,test] [--out runs/loop_drift]

The test split's geometry comes from its lidar only, as the twins' does; no score of it is read.
Writes ``OUT.json`` and ``OUT.md``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import environment  # noqa: E402

from radarapps.experiments.odometry import kiss_icp_poses, lidar_clouds
from radarapps.experiments.twin import TwinSettings, loop_drift, loop_text
from radarcore.data import RadarHDDataset


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--real", type=Path, default=Path("../shared/data/radarhd_dataset5"))
    parser.add_argument("--splits", default="train,test")
    parser.add_argument("--trajs", help="comma-separated trajectories (default: all of each split)")
    parser.add_argument("--out", type=Path, default=Path("runs/loop_drift"))
    args = parser.parse_args()
    settings = TwinSettings()
    rows = []
    for split in args.splits.split(","):
        dataset = RadarHDDataset.open(args.real / split)
        wanted = set(args.trajs.split(",")) if args.trajs else None
        for traj in dataset.trajectories:
            if wanted is not None and traj not in wanted:
                continue
            clouds = lidar_clouds(dataset, traj)
            poses = kiss_icp_poses(clouds, settings.kiss)
            loop = loop_drift(clouds, poses, settings.loop_radius_m, settings.kiss)
            rows.append({"split": split, "trajectory": traj, "frames": len(clouds), **loop})
            print(f"{split} {traj}: {loop_text(loop)}", flush=True)
    measured = [r for r in rows if r["drift_m"] is not None]
    lines = ["| split | trajectory | frames | loop and drift |", "| --- | --- | --- | --- |"]
    lines += [f"| {r['split']} | {r['trajectory']} | {r['frames']} | {loop_text(r)} |" for r in rows]
    lines += ["", f"Drift measured on {len(measured)} of {len(rows)} walks."]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.with_suffix(".json").write_text(json.dumps({"benchmark": "loop_drift", "environment": environment(),
                                                         "rows": rows}, indent=1))
    args.out.with_suffix(".md").write_text("\n".join(lines) + "\n")
    print(f"drift measured on {len(measured)} of {len(rows)} walks → {args.out}.md")


if __name__ == "__main__":
    main()
