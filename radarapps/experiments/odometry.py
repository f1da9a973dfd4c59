"""Odometry and mapping from RadarHD-style point clouds (downstream use).

Sources per trajectory: the lidar images (ground truth clouds), a trained network's predictions,
and CFAR on the radar images at its best threshold. Each becomes 2-D points (z = 0) in the sensor
frame through the published metric's own conversion (``radarcore.geometry``), KISS-ICP estimates the
poses, evo computes the absolute trajectory error (after SE(3) alignment) and the relative pose
error, and the scans accumulated at the estimated poses give an occupancy map compared with the
map from ground-truth poses and lidar.

KISS-ICP and evo are optional: ``pip install 'radarsim-radarhd[odometry]'``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from radarcore.cfar import DEFAULT_THRESHOLDS_DB, CfarWindow, cfar_radar_image, detections_to_lidar_image
from radarcore.data import DEFAULT_HISTORY, RadarHDDataset
from radarcore.geometry import polar_image_to_points
from radarcore.metrics import label_image, point_cloud_distances
from radarcore.poses import write_tum_rows
from radarhd.predict import PROBABILITY_CUTS, cut_image, trajectory_images

MAP_CELL_M = 0.05  #: occupancy map resolution [m]


def _require(module: str):
    try:
        return __import__(module)
    except ImportError as exc:
        raise ImportError(f"odometry needs {module}: pip install 'radarsim-radarhd[odometry]' "
                          "(kiss-icp and evo)") from exc


def image_to_cloud(polar_image: np.ndarray) -> np.ndarray:
    """``[256, 512]`` polar image → ``[n, 3]`` sensor-frame points (z = 0) [m]; the empty image's
    single origin point is dropped."""
    points = polar_image_to_points(polar_image)
    points = points[np.any(points != 0, axis=1)]
    return np.column_stack([points, np.zeros(len(points))])


@dataclass(frozen=True)
class KissSettings:
    """KISS-ICP set up for RadarHD's short indoor range."""

    max_range_m: float = 10.8
    min_range_m: float = 0.3
    voxel_size_m: float = 0.1
    initial_threshold_m: float = 0.5
    min_motion_m: float = 0.02


def kiss_icp_poses(clouds: Sequence[np.ndarray], settings: KissSettings = KissSettings()) -> np.ndarray:
    """Poses ``[n, 4, 4]`` of each cloud relative to the first, estimated by KISS-ICP."""
    _require("kiss_icp")
    from kiss_icp.config import KISSConfig
    from kiss_icp.kiss_icp import KissICP

    config = KISSConfig()
    config.data.max_range = settings.max_range_m
    config.data.min_range = settings.min_range_m
    config.data.deskew = False
    config.mapping.voxel_size = settings.voxel_size_m
    config.adaptive_threshold.initial_threshold = settings.initial_threshold_m
    config.adaptive_threshold.min_motion_th = settings.min_motion_m
    odometry = KissICP(config)
    poses = []
    for cloud in clouds:
        if len(cloud) < 3:  # nothing to register: keep the motion prediction
            odometry.last_pose = odometry.last_pose @ odometry.last_delta
        else:
            odometry.register_frame(np.ascontiguousarray(cloud, dtype=np.float64), np.zeros(len(cloud)))
        poses.append(odometry.last_pose.copy())
    return np.array(poses)


def lidar_clouds(dataset: RadarHDDataset, traj: str, frames: Sequence[int] | None = None) -> list[np.ndarray]:
    """The lidar images of ``frames`` (default: all) of ``traj`` as sensor-frame points ``[n, 3]`` [m]."""
    return [image_to_cloud(label_image(dataset.lidar(traj, f))) for f in
            (dataset.frames[traj] if frames is None else frames)]


def poses_from_tum(rows: np.ndarray) -> np.ndarray:
    """TUM rows ``[n, 8]`` (t x y z qx qy qz qw) → ``[n, 4, 4]``."""
    from scipy.spatial.transform import Rotation

    poses = np.tile(np.eye(4), (len(rows), 1, 1))
    poses[:, :3, :3] = Rotation.from_quat(rows[:, 4:8]).as_matrix()
    poses[:, :3, 3] = rows[:, 1:4]
    return poses


def write_tum(path: Path, times_s: np.ndarray, poses: np.ndarray) -> None:
    """Poses ``[n, 4, 4]`` at ``times_s`` [s] ``[n]`` as a TUM file."""
    from scipy.spatial.transform import Rotation

    quat = Rotation.from_matrix(poses[:, :3, :3]).as_quat()  # x y z w
    write_tum_rows(path, np.column_stack([times_s, poses[:, :3, 3], quat]))


@dataclass
class TrajectoryErrors:
    ate_rmse_m: float
    ate_median_m: float
    rpe_rmse_m: float  #: translation error over 1 m of travel
    alignment: np.ndarray  #: 4 × 4 that maps the estimate onto the reference


def trajectory_errors(times_s: np.ndarray, reference: np.ndarray, estimate: np.ndarray,
                      rpe_delta_m: float = 1.0) -> TrajectoryErrors:
    """ATE (translation, after Umeyama SE(3) alignment) and RPE (translation per ``rpe_delta_m``)
    with evo."""
    _require("evo")
    from evo.core import metrics
    from evo.core.trajectory import PoseTrajectory3D
    from evo.core.units import Unit

    ref = PoseTrajectory3D(poses_se3=list(reference), timestamps=np.asarray(times_s, float))
    est = PoseTrajectory3D(poses_se3=list(estimate), timestamps=np.asarray(times_s, float))
    from evo.core.geometry import GeometryException

    try:
        rotation, translation, _ = est.align(ref, correct_scale=False)
    except GeometryException:  # an estimate that never moved: compare in the common start frame
        rotation, translation = np.eye(3), np.zeros(3)
    ape = metrics.APE(metrics.PoseRelation.translation_part)
    ape.process_data((ref, est))
    rpe = metrics.RPE(metrics.PoseRelation.translation_part, delta=rpe_delta_m, delta_unit=Unit.meters,
                      all_pairs=True, pairs_from_reference=True)  # pairs 1 m apart along the true path
    try:
        rpe.process_data((ref, est))
        rpe_rmse = float(rpe.get_statistic(metrics.StatisticsType.rmse))
    except Exception:  # noqa: BLE001 - evo raises when the path is shorter than the delta
        rpe_rmse = float("nan")
    alignment = np.eye(4)
    alignment[:3, :3], alignment[:3, 3] = rotation, translation
    return TrajectoryErrors(float(ape.get_statistic(metrics.StatisticsType.rmse)),
                            float(ape.get_statistic(metrics.StatisticsType.median)), rpe_rmse, alignment)


def accumulate_map(clouds: Sequence[np.ndarray], poses: np.ndarray, alignment: np.ndarray | None = None) -> np.ndarray:
    """Occupied cells (centres, ``[m, 2]`` [m]) of the scans placed at ``poses`` (then ``alignment``)."""
    alignment = np.eye(4) if alignment is None else alignment
    world = [((alignment @ pose)[:3, :3] @ cloud.T).T + (alignment @ pose)[:3, 3] for cloud, pose in
             zip(clouds, poses, strict=True) if len(cloud)]
    if not world:
        return np.zeros((0, 2))
    cells = np.unique(np.floor(np.concatenate(world)[:, :2] / MAP_CELL_M).astype(np.int64), axis=0)
    return (cells + 0.5) * MAP_CELL_M


def map_error_m(source_map: np.ndarray, reference_map: np.ndarray) -> float:
    """Chamfer distance [m] between the occupied cells of two maps."""
    if len(source_map) == 0 or len(reference_map) == 0:
        return float("nan")
    return point_cloud_distances(reference_map, source_map).chamfer_m


def best_cfar_threshold(dataset: RadarHDDataset, traj: str, frames: Sequence[int],
                        thresholds: Sequence[float] = DEFAULT_THRESHOLDS_DB,
                        window: CfarWindow | None = None) -> float:
    """The CFAR threshold with the lowest median Chamfer distance to lidar on these frames."""

    def images(frame: int) -> np.ndarray:
        detections = cfar_radar_image(dataset.radar(traj, frame), np.array(thresholds), window or CfarWindow())
        return detections_to_lidar_image(detections)

    return _best_by_chamfer(dataset, traj, frames, thresholds, images)


def _best_by_chamfer(dataset: RadarHDDataset, traj: str, frames: Sequence[int], candidates: Sequence[float],
                     images: Callable[[int], Sequence[np.ndarray]]) -> float:
    """The candidate whose image (``images(frame)[k]`` for candidate k) has the lowest median
    Chamfer distance to lidar over every 5th frame."""
    scores: list[list[float]] = [[] for _ in candidates]
    for frame in frames[::5]:
        label_points = polar_image_to_points(label_image(dataset.lidar(traj, frame)))
        for k, image in enumerate(images(frame)):
            scores[k].append(point_cloud_distances(label_points, polar_image_to_points(image)).chamfer_m)
    return candidates[int(np.argmin([np.median(s) for s in scores]))]


def best_probability_cut(dataset: RadarHDDataset, traj: str, frames: Sequence[int],
                         images: dict[int, np.ndarray], cuts: Sequence[float] = PROBABILITY_CUTS) -> float:
    """The probability cut of a network's images with the lowest median Chamfer distance to lidar."""
    return _best_by_chamfer(dataset, traj, frames, cuts,
                            lambda frame: [cut_image(images[frame], c) for c in cuts])


REAL_FRAME_PERIOD_S = 0.05  #: RadarHD's real captures: radar frames at 20 Hz (conventions doc)


def lidar_reference_tum(dataset: RadarHDDataset, traj: str, settings: KissSettings = KissSettings()) -> np.ndarray:
    """TUM rows of KISS-ICP on the lidar images of every frame of ``traj``, for captures without
    ground-truth poses (the real RadarHD data): lidar odometry is the reference, as in the paper.
    Times are frame index × 50 ms (evo pairs poses by time; RPE is per metre, so only order counts)."""
    from scipy.spatial.transform import Rotation

    frames = dataset.frames[traj]
    poses = kiss_icp_poses(lidar_clouds(dataset, traj, frames), settings)
    quat = Rotation.from_matrix(poses[:, :3, :3]).as_quat()  # x y z w
    times = np.asarray(frames, dtype=float) * REAL_FRAME_PERIOD_S
    rows = np.zeros((max(frames) + 1, 8))
    rows[frames] = np.column_stack([times, poses[:, :3, 3], quat])
    return rows


def run_odometry(dataset: RadarHDDataset, traj: str, reference_tum: np.ndarray, model=None,
                 cfar_threshold_db: float | None = None, cfar_sweep_db: Sequence[float] = (),
                 network_probability: float | None = None,
                 start: int = DEFAULT_HISTORY,
                 out: Path | None = None, progress: Callable[[str], None] | None = None,
                 reference_is_lidar: bool = False) -> dict:
    """Odometry and maps of one trajectory for every source; writes TUM files and a picture to
    ``out`` when given. ``reference_tum``: the trajectory's ground-truth TUM rows (all frames), or
    with ``reference_is_lidar`` the lidar's own odometry (``lidar_reference_tum``; the lidar source
    is then the reference itself and is not scored).
    ``network_probability``: a network pixel is a point when sigmoid > this; None picks, like the
    CFAR threshold, the cut with the lowest median Chamfer distance to lidar on these frames (the
    published metric's 1/255 turns a still-uncertain network's output into a blob)."""
    frames = dataset.frames[traj][start:]
    times = reference_tum[frames, 0]
    reference = poses_from_tum(reference_tum[frames])
    lidar_scans = lidar_clouds(dataset, traj, frames)
    sources: dict[str, list[np.ndarray]] = {} if reference_is_lidar else {"lidar": lidar_scans}
    if model is not None:

        images = trajectory_images(model, dataset, traj, frames)
        probability = network_probability if network_probability is not None else best_probability_cut(
            dataset, traj, frames, images)
        sources[f"network_p>{probability:.3g}"] = [image_to_cloud(cut_image(images[f], probability)) for f in frames]
    threshold = cfar_threshold_db if cfar_threshold_db is not None else best_cfar_threshold(dataset, traj, frames)
    for t in sorted({threshold, *cfar_sweep_db}):
        sources[f"cfar_{t:g}dB" + (" (best)" if t == threshold else "")] = [image_to_cloud(detections_to_lidar_image(
            cfar_radar_image(dataset.radar(traj, f), t))) for f in frames]
    # the ground-truth map: lidar scans at the reference poses, in the first pose's frame
    first_inv = np.linalg.inv(reference[0])
    reference_rel = np.einsum("ij,njk->nik", first_inv, reference)
    truth_map = accumulate_map(lidar_scans, reference_rel)
    label = "reference (lidar at lidar-odometry poses)" if reference_is_lidar else "ground truth (lidar, true poses)"
    results, maps = {}, {label: truth_map}
    for name, clouds in sources.items():
        if progress:
            progress(name)
        estimate = kiss_icp_poses(clouds)
        errors = trajectory_errors(times, reference_rel, estimate)
        # maps live in the first pose's frame, where both the estimate and the truth start: no
        # alignment (a nearly straight walk leaves Umeyama's roll about the path undetermined)
        source_map = accumulate_map(clouds, estimate)
        maps[name] = source_map
        results[name] = {"ate_rmse_m": errors.ate_rmse_m, "ate_median_m": errors.ate_median_m,
                         "rpe_rmse_m_per_m": errors.rpe_rmse_m, "map_chamfer_m": map_error_m(source_map, truth_map),
                         "points_per_scan": float(np.mean([len(c) for c in clouds]))}
        if out is not None:
            write_tum(out / f"{traj}_{name.split()[0].replace('>', '_gt_')}.tum", times, estimate)
    if out is not None:
        write_tum(out / f"{traj}_ground_truth.tum", times, reference_rel)
        plot_maps(maps, out / f"{traj}_maps.png", title=f"trajectory {traj}")
    path_length = float(np.sum(np.linalg.norm(np.diff(reference_rel[:, :3, 3], axis=0), axis=1)))
    return {"trajectory": traj, "frames": len(frames), "path_length_m": path_length, "cfar_threshold_db": threshold,
            "reference": "lidar odometry" if reference_is_lidar else "ground truth", "sources": results}


def plot_maps(maps: dict[str, np.ndarray], path: Path, title: str = "") -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(maps), figsize=(3.2 * len(maps), 3.2), dpi=80, squeeze=False)
    truth = next(iter(maps.values()))
    lo = truth.min(axis=0) - 1 if len(truth) else np.array([-5, -5])
    hi = truth.max(axis=0) + 1 if len(truth) else np.array([5, 5])
    for ax, (name, cells) in zip(axes[0], maps.items(), strict=True):
        if len(cells):
            ax.scatter(cells[:, 0], cells[:, 1], s=0.3, c="k")
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_aspect("equal")
        ax.set_title(name, fontsize=8)
        ax.tick_params(labelsize=6)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
