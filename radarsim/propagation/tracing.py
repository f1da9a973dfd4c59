"""Radar ray tracer on Mitsuba 3 / Dr.Jit (wavefront style, seeded): propagation paths for
``radarsim.radar.synthesis``.

Rays leave the radar over its field of view (uniform in azimuth and in sin(elevation), so each
carries the solid angle dΩ = Ω_fov / n; the element pattern is applied by the FMCW synthesis from
each path's departure and arrival directions). At every hit a shadow ray towards the radar adds
the backscatter through the BRDF (next-event estimation); the ray then continues by sampling the
BRDF, up to ``max_depth`` interactions.

BRDF of a material: Fresnel power reflectance R (ITU-R P.2040 permittivity) split into a glossy
lobe (1 − k_d)·R·D(α)/cos θ_o around the mirror direction, D(α) = (n+1)/(2π)·cos^n α a unit-mass
lobe with n set by the roughness (so that the lobe tends to the mirror's R·δ(ω − ω_r)/cos θ_r and
conserves energy at any incidence), and a Lambertian part k_d·R/π. For the backscatter towards
the radar R is taken at the half vector (the facets that send energy back), for the continuing
ray at the macroscopic normal.

Radar equation of one contribution (monostatic, antenna gains excluded):
|a|² = β · dΩ · λ² · f_r · cos θ_o / ((4π)² · d²), β the throughput of earlier bounces and d the
distance from the last hit back to the radar, so that P_rx = P_tx·G_tx·G_rx·|a|². Contributions
from a small sphere then scale as R⁻⁴ and the specular return of a large plate as R⁻².
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from radarsim.propagation.paths import Paths
from radarsim.scene.meshes import Scene

_FRESNEL_TABLE = 256  # cos θ samples of each material's Fresnel table
_OFFSET_M = 1e-4  # ray origin offset along the normal [m]


@dataclass(frozen=True)
class TracerSettings:
    """Accuracy against speed: more rays and depth give smoother, more complete returns."""

    rays: int = 200_000
    max_depth: int = 3
    azimuth_fov_deg: float = 90.0  #: rays leave within ± this azimuth (sensor frame)
    elevation_fov_deg: float = 45.0  #: and within ± this elevation
    seed: int = 0
    min_amplitude: float = 0.0  #: drop contributions with |a| below this (0 keeps all)

    def __post_init__(self) -> None:
        if self.rays < 1 or self.max_depth < 1:
            raise ValueError("rays and max_depth must be >= 1")
        if not 0 < self.azimuth_fov_deg <= 180 or not 0 < self.elevation_fov_deg <= 90:
            raise ValueError("azimuth_fov_deg must be in (0, 180] and elevation_fov_deg in (0, 90]")

    @property
    def solid_angle_sr(self) -> float:
        return 2 * np.radians(self.azimuth_fov_deg) * 2 * np.sin(np.radians(self.elevation_fov_deg))


@dataclass
class RadarPose:
    """Radar position [m], orientation (sensor → world rotation, columns = sensor x, y, z in the
    world) and velocity [m/s] in the world frame."""

    position_m: np.ndarray
    rotation: np.ndarray
    velocity_m_per_s: np.ndarray | None = None

    @classmethod
    def looking(cls, position_m, yaw_deg: float = 0.0, velocity_m_per_s=None) -> RadarPose:
        """A level radar at ``position_m`` whose boresight (x) points at ``yaw_deg`` about world z."""
        c, s = np.cos(np.radians(yaw_deg)), np.sin(np.radians(yaw_deg))
        rotation = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        return cls(np.asarray(position_m, dtype=np.float64), rotation,
                   None if velocity_m_per_s is None else np.asarray(velocity_m_per_s, dtype=np.float64))


@dataclass
class TracedPaths:
    """Paths of one frame plus what the labels and the tests need."""

    paths: Paths
    materials: np.ndarray  #: [p, max_depth] material index of each interaction, −1 beyond the last
    last_hit_m: np.ndarray  #: [p, 3] world position of the last interaction
    rays_cast: int  #: primary + continuation + shadow rays, for throughput figures


def fresnel_tables(scene: Scene, frequency_hz: float) -> tuple[np.ndarray, np.ndarray]:
    """Power reflectance and reflection phase of each material over cos θ = 0…1, ``[m, 256]``."""
    cos = np.linspace(0.0, 1.0, _FRESNEL_TABLE)
    power, phase = [], []
    for material in scene.materials:
        te, tm = material.fresnel(cos, frequency_hz)
        power.append(0.5 * (np.abs(te) ** 2 + np.abs(tm) ** 2))
        phase.append(np.angle(te + tm))
    return np.array(power), np.array(phase)


def trace(scene: Scene, pose: RadarPose, wavelength_m: float, settings: TracerSettings = TracerSettings(),
          frequency_hz: float | None = None) -> TracedPaths:
    """Trace one frame: rays from the radar at ``pose`` → backscatter paths in the sensor frame."""
    from radarsim.backend import mitsuba

    mi = mitsuba()
    import drjit as dr

    frequency_hz = frequency_hz or 299_792_458.0 / wavelength_m
    mi_scene = scene.mitsuba_scene()
    n = settings.rays
    rng = mi.PCG32(size=n, initstate=mi.UInt64((0x853C49E6748FEA9B + 0x9E3779B97F4A7C15 * settings.seed) % 2**64))

    # materials as flat tables
    power_table, phase_table = fresnel_tables(scene, frequency_hz)
    table_r = mi.Float(power_table.ravel().astype(np.float32))
    table_phi = mi.Float(phase_table.ravel().astype(np.float32))
    lobe_n = mi.Float(np.array([m.lobe_exponent() for m in scene.materials], dtype=np.float32))
    diffuse = mi.Float(np.array([m.diffuse_fraction for m in scene.materials], dtype=np.float32))
    face_material = mi.UInt32(scene.face_material.astype(np.uint32))
    face_normals = mi.Float(scene.face_normals().astype(np.float32).ravel())

    def fresnel(material, cos_theta):
        x = dr.clip(cos_theta, 0.0, 1.0) * (_FRESNEL_TABLE - 1)
        i0 = mi.UInt32(dr.minimum(dr.floor(x), _FRESNEL_TABLE - 2))
        w = x - mi.Float(i0)
        base = material * _FRESNEL_TABLE + i0
        r = dr.lerp(dr.gather(mi.Float, table_r, base), dr.gather(mi.Float, table_r, base + 1), w)
        phi = dr.lerp(dr.gather(mi.Float, table_phi, base), dr.gather(mi.Float, table_phi, base + 1), w)
        return r, phi

    rotation = np.asarray(pose.rotation, dtype=np.float64)
    radar = mi.Point3f(*(float(v) for v in pose.position_m))

    # primary directions in the sensor frame, then world
    az = (2 * rng.next_float32() - 1) * np.radians(settings.azimuth_fov_deg)
    sin_el = (2 * rng.next_float32() - 1) * np.sin(np.radians(settings.elevation_fov_deg))
    cos_el = dr.safe_sqrt(1 - sin_el * sin_el)
    s_az, c_az = dr.sincos(az)
    d_sensor = mi.Vector3f(cos_el * c_az, cos_el * s_az, sin_el)
    rot = [[float(rotation[i, j]) for j in range(3)] for i in range(3)]

    def to_world(v):
        return mi.Vector3f(rot[0][0] * v.x + rot[0][1] * v.y + rot[0][2] * v.z,
                           rot[1][0] * v.x + rot[1][1] * v.y + rot[1][2] * v.z,
                           rot[2][0] * v.x + rot[2][1] * v.y + rot[2][2] * v.z)

    direction = to_world(d_sensor)
    ray = mi.Ray3f(radar, direction)
    d_omega = settings.solid_angle_sr / n
    scale = d_omega * wavelength_m**2 / (4 * np.pi) ** 2
    throughput = mi.Float(1.0)
    length = mi.Float(0.0)
    phase = mi.Float(0.0)
    active = mi.Bool(True)
    material_history = []
    contributions = []
    counts = []  # rays cast per bounce: continuing / primary, then shadow
    for depth in range(1, settings.max_depth + 1):
        # preliminary intersection only: position from t, normal from the face table (Mitsuba's
        # full surface interaction — UVs, shading frames — is not needed here)
        hit = mi_scene.ray_intersect_preliminary(ray, active)
        cast = active
        active &= hit.is_valid()
        prim = dr.select(active, hit.prim_index, 0)
        material = dr.gather(mi.UInt32, face_material, prim, active)
        material_history.append(dr.select(active, mi.Int32(material), -1))
        length += dr.select(active, hit.t, 0.0)
        position = ray.o + ray.d * dr.select(active, hit.t, 0.0)
        normal = dr.gather(mi.Vector3f, face_normals, prim, active)
        facing = dr.dot(normal, ray.d) < 0
        normal = dr.select(facing, normal, -normal)
        cos_i = -dr.dot(ray.d, normal)
        origin = position + normal * _OFFSET_M
        n_lobe = dr.gather(mi.Float, lobe_n, material, active)
        k_d = dr.gather(mi.Float, diffuse, material, active)
        mirror = ray.d + 2 * cos_i * normal

        # next-event estimation towards the radar
        to_radar = radar - origin
        distance = dr.norm(to_radar)
        w_o = to_radar / distance
        cos_o = dr.dot(w_o, normal)
        visible = active & (cos_o > 0)
        shadow = mi.Ray3f(origin, w_o)
        shadow.maxt = distance * (1 - 1e-5)
        shadow_cast = visible
        visible &= ~mi_scene.ray_test(shadow, visible)
        half = dr.normalize(w_o - ray.d)
        r_back, phi_back = fresnel(material, dr.dot(half, w_o))
        cos_alpha = dr.maximum(dr.dot(w_o, mirror), 0.0)
        lobe = (n_lobe + 1) / (2 * np.pi) * dr.power(cos_alpha, n_lobe)
        f_r = r_back * ((1 - k_d) * lobe / dr.maximum(cos_o, 1e-3) + k_d / np.pi)
        power = throughput * scale * f_r * cos_o / (distance * distance)
        visible &= power > settings.min_amplitude**2
        contribution = (visible, length + distance, power, phase + phi_back, w_o, depth, position)
        contributions.append(contribution)
        counts.extend((dr.count(cast), dr.count(shadow_cast)))

        if depth == settings.max_depth:
            # one kernel for the whole last bounce
            dr.eval(material_history[-1], *contribution[:5], contribution[6], *counts[-2:])
            break
        # continue by sampling the BRDF: lobe with probability 1 − k_d, else cosine hemisphere
        u_choice, u1, u2 = rng.next_float32(), rng.next_float32(), rng.next_float32()
        cos_a = dr.power(u1, 1 / (n_lobe + 1))
        sin_a = dr.safe_sqrt(1 - cos_a * cos_a)
        s_p, c_p = dr.sincos(2 * np.pi * u2)
        lobe_dir = mi.Frame3f(mirror).to_world(mi.Vector3f(sin_a * c_p, sin_a * s_p, cos_a))
        diffuse_dir = mi.Frame3f(normal).to_world(mi.warp.square_to_cosine_hemisphere(mi.Point2f(u1, u2)))
        new_d = dr.select(u_choice < k_d, diffuse_dir, lobe_dir)
        cos_new = dr.dot(new_d, normal)
        active &= cos_new > 0
        r_i, phi_i = fresnel(material, cos_i)
        cos_alpha_new = dr.maximum(dr.dot(new_d, mirror), 0.0)
        lobe_new = (n_lobe + 1) / (2 * np.pi) * dr.power(cos_alpha_new, n_lobe)
        pdf = k_d * cos_new / np.pi + (1 - k_d) * lobe_new
        f_new = r_i * ((1 - k_d) * lobe_new / dr.maximum(cos_new, 1e-3) + k_d / np.pi)
        throughput *= dr.select(active & (pdf > 0), f_new * cos_new / pdf, 0.0)
        phase += phi_i
        ray = mi.Ray3f(origin, new_d)
        # evaluate the wavefront once per bounce, so later reads never recompute earlier bounces
        dr.eval(ray.o, ray.d, throughput, length, phase, active, material_history[-1], *contribution[:5],
                contribution[6], *counts[-2:])

    rays_cast = sum(int(c[0] if hasattr(c, "__len__") else c) for c in counts)
    # gather the contributions into NumPy
    inverse = rotation.T  # world → sensor
    departure_sensor = np.array(d_sensor).T  # (n, 3)
    velocity = pose.velocity_m_per_s
    history = np.stack([np.array(h) for h in material_history], axis=1)  # (n, depth)
    parts = []
    for visible, total, power, phi, w_o, depth, hit in contributions:
        idx = np.nonzero(np.array(visible))[0]
        if len(idx) == 0:
            continue
        arrival = np.array(w_o).T[idx] @ inverse.T  # world → sensor, from radar towards the hit
        arrival = -arrival
        departure = departure_sensor[idx]
        rate = None
        if velocity is not None:
            v_sensor = inverse @ velocity
            rate = -(departure @ v_sensor + arrival @ v_sensor)
        amplitude = np.sqrt(np.array(power)[idx]) * np.exp(1j * np.array(phi)[idx])
        materials = np.full((len(idx), settings.max_depth), -1, dtype=np.int32)
        materials[:, :depth] = history[idx, :depth]
        parts.append((np.array(total)[idx], amplitude, departure, arrival, rate, depth, materials,
                      np.array(hit).T[idx]))
    if not parts:
        empty = Paths(np.zeros(0), np.zeros(0), np.zeros((0, 3)), np.zeros((0, 3)))
        return TracedPaths(empty, np.zeros((0, settings.max_depth), np.int32), np.zeros((0, 3)), rays_cast)
    paths = Paths(
        np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts]),
        np.concatenate([p[2] for p in parts]), np.concatenate([p[3] for p in parts]),
        None if velocity is None else np.concatenate([p[4] for p in parts]),
        np.concatenate([np.full(len(p[0]), p[5], np.int32) for p in parts]))
    return TracedPaths(paths, np.concatenate([p[6] for p in parts]), np.concatenate([p[7] for p in parts]), rays_cast)


def first_hits(scene: Scene, origins_m: np.ndarray, directions: np.ndarray,
               max_distance_m: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Nearest hit of each ray: distance [m] (inf for a miss) and face index (−1), ``[n]`` each.

    The same Mitsuba scene and ``ray_intersect`` as the radar tracer; the lidar uses it too.
    """
    from radarsim.backend import mitsuba

    mi = mitsuba()
    origins = np.ascontiguousarray(np.broadcast_to(origins_m, np.shape(directions)), dtype=np.float32)
    dirs = np.asarray(directions, dtype=np.float64)
    dirs = (dirs / np.linalg.norm(dirs, axis=1, keepdims=True)).astype(np.float32)
    ray = mi.Ray3f(mi.Point3f(*origins.T), mi.Vector3f(*dirs.T))
    if max_distance_m is not None:
        ray.maxt = float(max_distance_m)
    si = scene.mitsuba_scene().ray_intersect(ray)
    valid = np.array(si.is_valid())
    distance = np.where(valid, np.array(si.t), np.inf)
    face = np.where(valid, np.array(si.prim_index).astype(np.int64), -1)
    return distance, face
