"""Ghost metrics for predictions on simulated data with multipath labels, and the evaluation of
a stress sweep (``radarsim stress``) for CFAR and a checkpoint.

Per frame, with points at the centres of non-zero polar pixels (x = r·cos a, y = r·sin a):
- ghost rate: share of predicted points farther than 0.3 m from every lidar point;
- ghosts on multipath: share of those ghost points whose radar pixel carries more than half of
  its energy from multi-bounce paths (the multipath label);
- recall: share of lidar points within 0.3 m of a predicted point;
beside the published Chamfer and modified Hausdorff distances (``radarcore.metrics``).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from PIL import Image
from scipy.spatial import cKDTree

from radarcore.cfar import cfar_radar_image, detections_to_lidar_image
from radarcore.data import DEFAULT_HISTORY, RadarHDDataset
from radarcore.geometry import LIDAR_AZIMUTH_GRID_DEG, RANGE_GRID_M
from radarcore.layout import MULTIPATH_DIR, frame_path
from radarcore.metrics import KDTREE, frame_distances
from radarhd.evaluate import cfar_method_name
from radarhd.predict import cut_image, trajectory_images

GHOST_DISTANCE_M = 0.3
MULTIPATH_SHARE = 0.5


def pixel_points(polar_image: np.ndarray, min_value: int = 1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(points ``[n, 2]`` [m], rows, cols) of the pixels of a 256 × 512 polar image above ``min_value``."""
    rows, cols = np.nonzero(polar_image > min_value)
    r, a = RANGE_GRID_M[rows], np.radians(LIDAR_AZIMUTH_GRID_DEG[cols])
    return np.stack([r * np.cos(a), r * np.sin(a)], axis=1), rows, cols


def ghost_metrics(lidar_image: np.ndarray, pred_image: np.ndarray, multipath_label: np.ndarray) -> dict:
    """Ghost rate, share of ghosts on multipath and recall of one frame.

    Args:
        lidar_image: ``[256, 512]`` lidar image; pred_image: ``[256, 512]`` prediction or CFAR image;
        multipath_label: ``[256, 64]`` uint8 share × 255.
    """
    lidar, _, _ = pixel_points(lidar_image, 0)
    pred, rows, cols = pixel_points(pred_image)
    if len(pred) == 0 or len(lidar) == 0:
        return {"ghost_rate": 0.0 if len(pred) == 0 else 1.0, "ghosts_on_multipath": 0.0,
                "recall": 0.0, "pred_points": len(pred)}
    to_lidar, _ = cKDTree(lidar, **KDTREE).query(pred)
    ghosts = to_lidar > GHOST_DISTANCE_M
    share = multipath_label[rows, cols // (pred_image.shape[1] // multipath_label.shape[1])] / 255.0
    to_pred, _ = cKDTree(pred, **KDTREE).query(lidar)
    return {"ghost_rate": float(ghosts.mean()),
            "ghosts_on_multipath": float((share[ghosts] > MULTIPATH_SHARE).mean()) if ghosts.any() else 0.0,
            "recall": float((to_pred <= GHOST_DISTANCE_M).mean()), "pred_points": len(pred)}


def multipath_label(root: Path, traj: str, frame: int) -> np.ndarray:
    path = frame_path(root, MULTIPATH_DIR, traj, frame)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no multipath label (datasets from radarsim generate carry them)")
    return np.asarray(Image.open(path))


def evaluate_dataset(root: Path, cfar_threshold_db: float, model=None, every: int = 2,
                     probability_cut: float | None = None) -> dict:
    """Medians / means of the metrics over frames ≥ history of a labelled dataset, per method; the
    network's pixels at or below ``probability_cut`` are cleared (None: its raw output)."""
    dataset = RadarHDDataset.open(root)
    history = model.config.history if model is not None else DEFAULT_HISTORY
    rows: dict[str, list[dict]] = {}
    for traj, frames in dataset.frames.items():
        picked = frames[history::every]
        images = {}
        if model is not None:

            images = {f: cut_image(image, probability_cut)
                      for f, image in trajectory_images(model, dataset, traj, picked).items()}
        for frame in picked:
            lidar = dataset.lidar(traj, frame)
            label = multipath_label(root, traj, frame)
            methods = {cfar_method_name(cfar_threshold_db): detections_to_lidar_image(
                cfar_radar_image(dataset.radar(traj, frame), cfar_threshold_db))}
            if model is not None:
                methods["network"] = images[frame]
            for name, image in methods.items():
                d = frame_distances(lidar, image)
                rows.setdefault(name, []).append({"chamfer_m": d.chamfer_m, "mhd_m": d.mhd_m,
                                                  **ghost_metrics(lidar, image, label)})
    summary = {}
    for name, values in rows.items():
        summary[name] = {"frames": len(values),
                         "chamfer_median_m": float(np.median([v["chamfer_m"] for v in values])),
                         "mhd_median_m": float(np.median([v["mhd_m"] for v in values])),
                         **{k: float(np.mean([v[k] for v in values])) for k in
                            ("ghost_rate", "ghosts_on_multipath", "recall")}}
    return summary


def evaluate_sweep(sweep_dir: Path, cfar_threshold_db: float = 5.0, model=None, every: int = 2,
                   probability_cut: float | None = None) -> dict:
    manifest = json.loads((Path(sweep_dir) / "sweep.json").read_text())
    results = [{"value": entry["value"], "methods": evaluate_dataset(Path(entry["dataset"]), cfar_threshold_db,
                                                                     model, every, probability_cut)}
               for entry in manifest["datasets"]]
    return {"parameter": manifest["parameter"], "network_probability_cut": probability_cut, "results": results}


METRICS = ("chamfer_median_m", "mhd_median_m", "ghost_rate", "ghosts_on_multipath", "recall")


def plot_sweep(report: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    values = [r["value"] for r in report["results"]]
    methods = list(report["results"][0]["methods"])
    fig, axes = plt.subplots(1, len(METRICS), figsize=(3.0 * len(METRICS), 2.8), dpi=80)
    for ax, metric in zip(axes, METRICS, strict=True):
        for method in methods:
            ax.plot(values, [r["methods"][method][metric] for r in report["results"]], "o-", label=method)
        ax.set_xlabel(report["parameter"], fontsize=8)
        ax.set_title(metric, fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
