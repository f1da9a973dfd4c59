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
from typing import Any

import numpy as np

from radarsim.constants import SPEED_OF_LIGHT_M_PER_S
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
    """Trace one frame: rays from the radar at ``pose`` → backscatter paths in the sensor frame.

    Stages: ``_launch`` the wavefront over the field of view; per bounce ``_intersect``, ``_shade``
    (a shadow ray towards the radar) and ``_continue`` (BRDF sampling); ``_collect`` the returns.
    """
    from radarsim.backend import mitsuba

    mi = mitsuba()
    frequency_hz = frequency_hz or SPEED_OF_LIGHT_M_PER_S / wavelength_m
    tables = _SceneTables.build(mi, scene, frequency_hz)
    dr = tables.dr
    rng = mi.PCG32(size=settings.rays,
                   initstate=mi.UInt64((0x853C49E6748FEA9B + 0x9E3779B97F4A7C15 * settings.seed) % 2**64))
    radar = mi.Point3f(*(float(v) for v in pose.position_m))
    d_sensor, wave = _launch(mi, dr, rng, settings, radar, pose.rotation)
    d_omega = settings.solid_angle_sr / settings.rays
    scale = d_omega * wavelength_m**2 / (4 * np.pi) ** 2

    material_history, returns, counts = [], [], []
    for depth in range(1, settings.max_depth + 1):
        hit = _intersect(tables, wave)
        material_history.append(hit.material_or_none)
        back = _shade(tables, wave, hit, radar, scale, depth, settings.min_amplitude)
        returns.append(back)
        # quirk kept for identical figures: an aliased in-place `&=` made these count the rays that
        # hit and the shadow rays that returned, not every ray cast
        counts.extend((dr.count(hit.active), dr.count(back.visible)))
        if depth == settings.max_depth:
            dr.eval(material_history[-1], *back.arrays(), *counts[-2:])  # one kernel for the last bounce
            break
        wave = _continue(tables, rng, wave, hit)
        # evaluate the wavefront once per bounce, so later reads never recompute earlier bounces
        dr.eval(wave.ray.o, wave.ray.d, wave.throughput, wave.length_m, wave.phase, wave.active,
                material_history[-1], *back.arrays(), *counts[-2:])
    rays_cast = sum(int(c[0] if hasattr(c, "__len__") else c) for c in counts)
    return _collect(returns, material_history, d_sensor, pose, settings.max_depth, rays_cast)


# --- the stages; Dr.Jit arrays are [n] per ray (vectors [n] × 3), in the world frame -------------

@dataclass(frozen=True)
class _SceneTables:
    """The Mitsuba scene and the per-face / per-material tables the shading kernels gather from."""

    mi: Any
    dr: Any
    mi_scene: Any
    reflectance: Any  #: [m · 256] Fresnel power reflectance over cos θ
    reflection_phase: Any  #: [m · 256] reflection phase [rad]
    lobe_exponent: Any  #: [m] n of the cos^n glossy lobe
    diffuse_fraction: Any  #: [m] k_d
    face_material: Any  #: [faces] material index
    face_normals: Any  #: [faces · 3]

    @classmethod
    def build(cls, mi, scene: Scene, frequency_hz: float) -> _SceneTables:
        import drjit as dr

        mi_scene = scene.mitsuba_scene()
        power_table, phase_table = fresnel_tables(scene, frequency_hz)
        return cls(mi, dr, mi_scene,
                   mi.Float(power_table.ravel().astype(np.float32)),
                   mi.Float(phase_table.ravel().astype(np.float32)),
                   mi.Float(np.array([m.lobe_exponent() for m in scene.materials], dtype=np.float32)),
                   mi.Float(np.array([m.diffuse_fraction for m in scene.materials], dtype=np.float32)),
                   mi.UInt32(scene.face_material.astype(np.uint32)),
                   mi.Float(scene.face_normals().astype(np.float32).ravel()))

    def fresnel(self, material, cos_theta):
        """Power reflectance and phase [rad] of ``material`` at ``cos_theta``, interpolated."""
        mi, dr = self.mi, self.dr
        x = dr.clip(cos_theta, 0.0, 1.0) * (_FRESNEL_TABLE - 1)
        i0 = mi.UInt32(dr.minimum(dr.floor(x), _FRESNEL_TABLE - 2))
        w = x - mi.Float(i0)
        base = material * _FRESNEL_TABLE + i0
        r = dr.lerp(dr.gather(mi.Float, self.reflectance, base), dr.gather(mi.Float, self.reflectance, base + 1), w)
        phi = dr.lerp(dr.gather(mi.Float, self.reflection_phase, base),
                      dr.gather(mi.Float, self.reflection_phase, base + 1), w)
        return r, phi


@dataclass(frozen=True)
class _Wavefront:
    """The rays still travelling and what they carry from earlier bounces."""

    ray: Any
    throughput: Any  #: β, product of f_r·cos/pdf of earlier bounces
    length_m: Any  #: path length so far [m]
    phase: Any  #: sum of reflection phases so far [rad]
    active: Any  #: still travelling


@dataclass(frozen=True)
class _Hit:
    """One bounce's interactions."""

    active: Any  #: the ray hit something
    length_m: Any  #: path length from the radar to this hit [m]
    material: Any  #: UInt32 material index (gathered where active)
    material_or_none: Any  #: Int32 material index, −1 where the ray missed
    position: Any  #: hit point [m]
    normal: Any  #: face normal turned towards the incoming ray
    cos_i: Any  #: cos of the incidence angle
    origin: Any  #: the hit point offset along the normal, where the next rays start
    lobe_exponent: Any
    diffuse_fraction: Any
    mirror: Any  #: mirror direction of the incoming ray


@dataclass(frozen=True)
class _Return:
    """One bounce's next-event contributions: the backscatter that reaches the radar."""

    visible: Any  #: the shadow ray reached the radar and the power is above the floor
    length_m: Any  #: total path length [m]
    power: Any  #: |a|²
    phase: Any  #: reflection phases [rad]
    towards_radar: Any  #: unit vector from the hit to the radar
    depth: int  #: bounces of these paths
    position: Any  #: the last hit [m]

    def arrays(self) -> tuple:
        return self.visible, self.length_m, self.power, self.phase, self.towards_radar, self.position


def _glossy_lobe(dr, direction, mirror, exponent):
    """D(α) = (n+1)/(2π)·cos^n α, the unit-mass lobe around the mirror direction."""
    cos_alpha = dr.maximum(dr.dot(direction, mirror), 0.0)
    return (exponent + 1) / (2 * np.pi) * dr.power(cos_alpha, exponent)


def _brdf(dr, reflectance, diffuse_fraction, lobe, cos_out):
    """f_r = R·((1 − k_d)·D/cos θ_o + k_d/π); cos θ_o floored so grazing lobes stay finite."""
    return reflectance * ((1 - diffuse_fraction) * lobe / dr.maximum(cos_out, 1e-3) + diffuse_fraction / np.pi)


def _launch(mi, dr, rng, settings: TracerSettings, radar, rotation) -> tuple[Any, _Wavefront]:
    """Primary rays uniform in azimuth and sin(elevation): their sensor-frame directions, and the
    wavefront leaving the radar."""
    az = (2 * rng.next_float32() - 1) * np.radians(settings.azimuth_fov_deg)
    sin_el = (2 * rng.next_float32() - 1) * np.sin(np.radians(settings.elevation_fov_deg))
    cos_el = dr.safe_sqrt(1 - sin_el * sin_el)
    s_az, c_az = dr.sincos(az)
    d_sensor = mi.Vector3f(cos_el * c_az, cos_el * s_az, sin_el)
    rot = [[float(v) for v in row] for row in np.asarray(rotation, dtype=np.float64)]
    direction = mi.Vector3f(rot[0][0] * d_sensor.x + rot[0][1] * d_sensor.y + rot[0][2] * d_sensor.z,
                            rot[1][0] * d_sensor.x + rot[1][1] * d_sensor.y + rot[1][2] * d_sensor.z,
                            rot[2][0] * d_sensor.x + rot[2][1] * d_sensor.y + rot[2][2] * d_sensor.z)
    return d_sensor, _Wavefront(mi.Ray3f(radar, direction), mi.Float(1.0), mi.Float(0.0), mi.Float(0.0), mi.Bool(True))


def _intersect(tables: _SceneTables, wave: _Wavefront) -> _Hit:
    """Preliminary intersections only: position from t, normal from the face table (Mitsuba's full
    surface interaction, with UVs and shading frames, is not needed)."""
    mi, dr, ray = tables.mi, tables.dr, wave.ray
    hit = tables.mi_scene.ray_intersect_preliminary(ray, wave.active)
    active = wave.active & hit.is_valid()
    prim = dr.select(active, hit.prim_index, 0)
    material = dr.gather(mi.UInt32, tables.face_material, prim, active)
    t = dr.select(active, hit.t, 0.0)
    position = ray.o + ray.d * t
    normal = dr.gather(mi.Vector3f, tables.face_normals, prim, active)
    facing = dr.dot(normal, ray.d) < 0
    normal = dr.select(facing, normal, -normal)
    cos_i = -dr.dot(ray.d, normal)
    return _Hit(active, wave.length_m + t, material, dr.select(active, mi.Int32(material), -1), position, normal, cos_i,
                position + normal * _OFFSET_M,
                dr.gather(mi.Float, tables.lobe_exponent, material, active),
                dr.gather(mi.Float, tables.diffuse_fraction, material, active),
                ray.d + 2 * cos_i * normal)


def _shade(tables: _SceneTables, wave: _Wavefront, hit: _Hit, radar, scale: float, depth: int,
           min_amplitude: float) -> _Return:
    """Next-event estimation: a shadow ray from the hit to the radar, weighted by the radar
    equation |a|² = β·dΩ·λ²·f_r·cos θ_o/((4π)²·d²), R taken at the half vector."""
    mi, dr = tables.mi, tables.dr
    to_radar = radar - hit.origin
    distance = dr.norm(to_radar)
    w_o = to_radar / distance
    cos_o = dr.dot(w_o, hit.normal)
    visible = hit.active & (cos_o > 0)
    shadow = mi.Ray3f(hit.origin, w_o)
    shadow.maxt = distance * (1 - 1e-5)
    visible = visible & ~tables.mi_scene.ray_test(shadow, visible)
    half = dr.normalize(w_o - wave.ray.d)
    r_back, phi_back = tables.fresnel(hit.material, dr.dot(half, w_o))
    lobe = _glossy_lobe(dr, w_o, hit.mirror, hit.lobe_exponent)
    f_r = _brdf(dr, r_back, hit.diffuse_fraction, lobe, cos_o)
    power = wave.throughput * scale * f_r * cos_o / (distance * distance)
    visible = visible & (power > min_amplitude**2)
    return _Return(visible, hit.length_m + distance, power, wave.phase + phi_back, w_o, depth, hit.position)


def _continue(tables: _SceneTables, rng, wave: _Wavefront, hit: _Hit) -> _Wavefront:
    """Sample the BRDF: the glossy lobe with probability 1 − k_d, else the cosine hemisphere."""
    mi, dr = tables.mi, tables.dr
    n_lobe, k_d = hit.lobe_exponent, hit.diffuse_fraction
    u_choice, u1, u2 = rng.next_float32(), rng.next_float32(), rng.next_float32()
    cos_a = dr.power(u1, 1 / (n_lobe + 1))
    sin_a = dr.safe_sqrt(1 - cos_a * cos_a)
    s_p, c_p = dr.sincos(2 * np.pi * u2)
    lobe_dir = mi.Frame3f(hit.mirror).to_world(mi.Vector3f(sin_a * c_p, sin_a * s_p, cos_a))
    diffuse_dir = mi.Frame3f(hit.normal).to_world(mi.warp.square_to_cosine_hemisphere(mi.Point2f(u1, u2)))
    new_d = dr.select(u_choice < k_d, diffuse_dir, lobe_dir)
    cos_new = dr.dot(new_d, hit.normal)
    active = hit.active & (cos_new > 0)
    r_i, phi_i = tables.fresnel(hit.material, hit.cos_i)
    lobe = _glossy_lobe(dr, new_d, hit.mirror, n_lobe)
    pdf = k_d * cos_new / np.pi + (1 - k_d) * lobe
    f_new = _brdf(dr, r_i, k_d, lobe, cos_new)
    throughput = wave.throughput * dr.select(active & (pdf > 0), f_new * cos_new / pdf, 0.0)
    return _Wavefront(mi.Ray3f(hit.origin, new_d), throughput, hit.length_m, wave.phase + phi_i, active)


def _collect(returns: list[_Return], material_history: list, d_sensor, pose: RadarPose, max_depth: int,
             rays_cast: int) -> TracedPaths:
    """The visible returns of every bounce, into NumPy and the sensor frame."""
    inverse = np.asarray(pose.rotation, dtype=np.float64).T  # world → sensor
    departure_sensor = np.array(d_sensor).T  # (n, 3)
    v_sensor = None if pose.velocity_m_per_s is None else inverse @ pose.velocity_m_per_s
    history = np.stack([np.array(h) for h in material_history], axis=1)  # (n, depth)
    paths, materials, last_hits = [], [], []
    for back in returns:
        idx = np.nonzero(np.array(back.visible))[0]
        if len(idx) == 0:
            continue
        arrival = -(np.array(back.towards_radar).T[idx] @ inverse.T)  # from the radar towards the hit
        departure = departure_sensor[idx]
        rate = None if v_sensor is None else -(departure @ v_sensor + arrival @ v_sensor)
        amplitude = np.sqrt(np.array(back.power)[idx]) * np.exp(1j * np.array(back.phase)[idx])
        paths.append(Paths(np.array(back.length_m)[idx], amplitude, departure, arrival, rate,
                           np.full(len(idx), back.depth, np.int32)))
        part_materials = np.full((len(idx), max_depth), -1, dtype=np.int32)
        part_materials[:, :back.depth] = history[idx, :back.depth]
        materials.append(part_materials)
        last_hits.append(np.array(back.position).T[idx])
    if not paths:
        return TracedPaths(Paths.empty(), np.zeros((0, max_depth), np.int32), np.zeros((0, 3)), rays_cast)
    return TracedPaths(Paths.concatenate(paths), np.concatenate(materials), np.concatenate(last_hits), rays_cast)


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
