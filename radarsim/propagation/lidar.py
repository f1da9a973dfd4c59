"""An Ouster OS0-64-like lidar traced in the same Mitsuba scene as the radar, and its RadarHD
lidar image (conventions doc §8).

Beams: 64 elevations over ±45°, 1024 azimuth columns, 20 Hz. Each return gets Gaussian range
noise; returns beyond the maximum range are lost; glass is transparent to the lidar except for a
small reflectivity; mirror-like surfaces (roughness below ``mirror_roughness_deg``) drop returns
at grazing incidence (the beam leaves specularly); other surfaces drop a return with probability
1 − reflectivity × ``return_probability_scale`` (clipped at 1).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from radarcore.geometry import LIDAR_AZIMUTH_BINS, MAX_RANGE_M, points_to_polar_image
from radarsim.propagation.tracing import RadarPose, first_hits
from radarsim.scene.meshes import Scene


@dataclass(frozen=True)
class LidarConfig:
    beams: int = 64
    elevation_fov_deg: float = 45.0  #: beams span ± this elevation
    columns: int = 1024  #: over ``azimuth_span_deg``
    azimuth_span_deg: float = 360.0  #: columns from −span/2 to +span/2 (180: the front half only)
    max_range_m: float = 50.0
    range_noise_m: float = 0.015  #: 1-σ range noise [m]
    mirror_roughness_deg: float = 2.0  #: surfaces smoother than this are mirror-like
    grazing_cos: float = 0.5  #: mirror-like surfaces drop returns when cos(incidence) is below this
    return_probability_scale: float = 2.0  #: P(return) = min(1, reflectivity × scale)
    max_pass_through: int = 3  #: transparent surfaces crossed before giving up
    seed: int = 0

    def directions(self) -> np.ndarray:
        """Unit beam directions in the lidar frame, ``[beams · columns, 3]`` (column-major scan)."""
        elevation = np.radians(np.linspace(-self.elevation_fov_deg, self.elevation_fov_deg, self.beams))
        azimuth = np.radians(np.arange(self.columns) * self.azimuth_span_deg / self.columns - self.azimuth_span_deg / 2)
        el, az = np.meshgrid(elevation, azimuth)
        return np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)], axis=-1).reshape(-1, 3)


def scan(scene: Scene, pose: RadarPose, config: LidarConfig = LidarConfig(),
         extrinsic: np.ndarray | None = None, frame_index: int = 0) -> np.ndarray:
    """One lidar scan: points ``[n, 3]`` [m] in the lidar frame.

    Args:
        pose: the radar's pose; the lidar sits at ``pose ∘ extrinsic``.
        extrinsic: 4 × 4 radar → lidar transform (lidar pose in the radar frame); identity = co-located.
    """
    extrinsic = np.eye(4) if extrinsic is None else np.asarray(extrinsic, dtype=np.float64)
    rotation = pose.rotation @ extrinsic[:3, :3]
    origin = pose.position_m + pose.rotation @ extrinsic[:3, 3]
    local = config.directions()
    world = local @ rotation.T
    rng = np.random.default_rng([config.seed, frame_index])
    normals = scene.face_normals()
    reflectivity = np.array([m.lidar_reflectivity for m in scene.materials])
    transparent = np.array([m.lidar_transparent for m in scene.materials])
    mirror = np.array([m.roughness_deg < config.mirror_roughness_deg for m in scene.materials])

    travelled = np.zeros(len(world))
    returned = np.zeros(len(world), dtype=bool)
    pending = np.arange(len(world))
    starts = np.broadcast_to(origin, world.shape).copy()
    for _ in range(config.max_pass_through + 1):
        if len(pending) == 0:
            break
        distance, face = first_hits(scene, starts[pending], world[pending], config.max_range_m)
        hit = np.isfinite(distance)
        material = np.where(hit, scene.face_material[np.maximum(face, 0)], 0)
        cos_i = np.abs(np.sum(normals[np.maximum(face, 0)] * world[pending], axis=1))
        through = hit & transparent[material] & (rng.random(len(pending)) > reflectivity[material])
        keep = hit & ~through
        keep &= ~(mirror[material] & (cos_i < config.grazing_cos))
        keep &= rng.random(len(pending)) < np.minimum(1.0, reflectivity[material] * config.return_probability_scale)
        travelled[pending] += np.where(hit, distance, 0)
        returned[pending[keep]] = True
        # continue through glass from just behind the hit
        nxt = pending[through]
        starts[nxt] = starts[nxt] + world[nxt] * (distance[through][:, None] + 1e-3)
        travelled[nxt] += 1e-3
        pending = nxt
    ranges = travelled[returned] + rng.normal(0.0, config.range_noise_m, returned.sum())
    points = local[returned] * ranges[:, None]
    in_range = (ranges > 0) & (ranges <= config.max_range_m)
    return points[in_range]


#: RadarHD's lidar image keeps points within this height of the sensor [m] (conventions §8)
LIDAR_SLICE_HALF_HEIGHT_M = 0.3


def lidar_image(points_m: np.ndarray, intensities: np.ndarray | None = None) -> np.ndarray:
    """RadarHD lidar image ``[256, 512]`` uint8 of lidar-frame points (conventions §8).

    Without intensities every kept point is written as 255 (the learning stack uses occupancy only).
    """
    x, y, z = points_m[:, 0], points_m[:, 1], points_m[:, 2]
    keep = (x > 0) & (x <= 10) & (np.abs(y) <= 10) & (np.abs(z) <= LIDAR_SLICE_HALF_HEIGHT_M)
    r = np.sqrt(x**2 + y**2 + z**2)
    keep &= (r > 0) & (r <= MAX_RANGE_M)
    if intensities is None:
        values = np.ones(keep.sum())
    else:
        values = np.asarray(intensities, dtype=np.float64)[keep]
        span = values.max() - values.min() if len(values) else 0.0
        values = (values - values.min()) / span if span > 0 else np.zeros_like(values)
    # §8 bins by the 3-D range r and azimuth atan2(y, x): scale (x, y) so that their norm is r
    horizontal = np.maximum(np.hypot(x[keep], y[keep]), 1e-12)
    factor = r[keep] / horizontal
    return points_to_polar_image(x[keep] * factor, y[keep] * factor, values, LIDAR_AZIMUTH_BINS)
