"""Radar ray tracer on Mitsuba 3 / Dr.Jit (wavefront style, seeded): propagation paths for
``radarsim.radar.synthesis``.

Rays leave the radar over its field of view (uniform in azimuth and in sin(elevation), so each
carries the solid angle dΩ = Ω_fov / n; the element pattern is applied by the FMCW synthesis from
each path's departure and arrival directions). At every hit a shadow ray towards the radar adds
the backscatter through the BRDF (next-event estimation); the ray then continues by sampling the
BRDF, or passes through a thin layer, up to ``max_depth`` interactions.

Transmission (materials with ``thickness_m > 0``, see ``radarsim.scene.materials``): at a hit the
ray goes on straight through with probability T/(R + T) (slab power transmittance and reflectance
at the incidence angle), weighted so that the estimate stays unbiased; shadow rays pass through up
to ``_SHADOW_LAYERS`` thin layers, each multiplying the return by T at its own incidence angle,
and stop at an opaque face. A path's ``bounces`` are its reflections, transmissions not counted: a
return from behind a glass pane is a direct return (it images where its scatterer is), a
reflection off the pane and a wall is multipath.

Polarisation (``TracerSettings.polarisation_deg``; default unpolarised): unpolarised, every
reflection and transmission takes the mean of its TE and TM powers. A linearly polarised antenna
launches its E-field, and every wave carries it as a complex vector (phases included) through each
reflection and layer (``_interact``: TE along d × n, TM in the plane of incidence, with the slab's
complex coefficients); the antenna receives its co-polar part (``_receive``). Off vertical walls a
vertical E-field is TE and off a level floor TM, so a vertical dihedral of plasterboard returns
|R_TE(45°)|⁴ = 0.029 of a mirror for a vertical field and |R_TM(45°)|⁴ = 5·10⁻⁴ for a horizontal
one (unpolarised 0.0093). Depolarisation by rough or diffuse scattering is not modelled (the field
keeps its specular transformation).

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

import os
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from radarsim.backend import mitsuba
from radarsim.constants import SPEED_OF_LIGHT_M_PER_S
from radarsim.propagation.paths import Paths
from radarsim.scene.meshes import Scene

_FRESNEL_TABLE = 256  # cos θ samples of each material's Fresnel table
_OFFSET_M = 1e-4  # ray origin offset along the normal [m]
_SHADOW_LAYERS = 4  # thin layers a shadow ray may cross (a glass front and a stud wall: 2 boxes, 4 faces)


@dataclass(frozen=True)
class TracerSettings:
    """Accuracy against speed: more rays and depth give smoother, more complete returns."""

    rays: int = 200_000
    max_depth: int = 3
    azimuth_fov_deg: float = 90.0  #: rays leave within ± this azimuth (sensor frame)
    elevation_fov_deg: float = 45.0  #: and within ± this elevation
    seed: int = 0
    min_amplitude: float = 0.0  #: drop contributions with |a| below this (0 keeps all)
    #: mirror planes (``Scene.mirror_planes``: the largest smooth planar surfaces, e.g. a floor)
    #: every hit is connected to the radar's image in (0 = none): the last reflection off such a
    #: plane is computed by the image method instead of sampled by the glossy next-event term
    mirror_planes: int = 0
    #: path regularisation (Kaplanyan & Dachsbacher 2013): after a sampled bounce, the next-event
    #: glossy lobe is at least this wide [deg half-width] (0 = off). A sharp lobe that happens to
    #: point at the radar after a random bounce is a rare, huge contribution (a 1° metal lobe peaks
    #: 2,000× above the diffuse term): widening it spreads that power over neighbouring paths at the
    #: cost of blurring multi-bounce glints by this angle. First-bounce glints keep their own lobe.
    regularize_deg: float = 0.0
    #: the antenna's linear polarisation [deg]: its E-field at this angle from the sensor's y axis
    #: towards its z axis (90 = vertical, 0 = horizontal), the same for every element and both ways;
    #: None = unpolarised (every reflection and transmission the mean of its TE and TM powers). A
    #: polarised wave carries its field through every interaction (``_interact``): off a vertical
    #: wall a vertical E-field is TE, off the floor TM
    polarisation_deg: float | None = None

    def __post_init__(self) -> None:
        if self.polarisation_deg is not None and not np.isfinite(self.polarisation_deg):
            raise ValueError("polarisation_deg must be finite (None = unpolarised)")
        if self.rays < 1 or self.max_depth < 1:
            raise ValueError("rays and max_depth must be >= 1")
        if self.mirror_planes < 0:
            raise ValueError("mirror_planes must be >= 0")
        if not 0 <= self.regularize_deg < 90:
            raise ValueError("regularize_deg must be in [0, 90)")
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
    rays_cast: int  #: rays handed to the BVH (primary, continuation, shadow and layer rays), for throughput figures


def slab_tables(scene: Scene, frequency_hz: float) -> np.ndarray:
    """Each material's slab coefficients R_TE, R_TM, T_TE, T_TM (``RadarMaterial.slab``; its convention:
    R_TM = −R_TE at normal incidence) over cos θ = 0…1, complex ``[4, m, 256]``."""
    cos = np.linspace(0.0, 1.0, _FRESNEL_TABLE)
    return np.array([material.slab(cos, frequency_hz) for material in scene.materials]).reshape(
        len(scene.materials), 4, _FRESNEL_TABLE).transpose(1, 0, 2)


def fresnel_tables(scene: Scene, frequency_hz: float,
                   slabs: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Power reflectance, reflection phase, power transmittance and transmission phase of each
    material over cos θ = 0…1, ``[m, 256]`` each (slab coefficients for thin layers; ``slabs``: the
    scene's ``slab_tables`` when already computed)."""
    r_te, r_tm, t_te, t_tm = slab_tables(scene, frequency_hz) if slabs is None else slabs
    return (0.5 * (np.abs(r_te) ** 2 + np.abs(r_tm) ** 2), np.angle(r_te + r_tm),
            0.5 * (np.abs(t_te) ** 2 + np.abs(t_tm) ** 2), np.angle(t_te + t_tm))


def coefficient_tables(scene: Scene, frequency_hz: float, slabs: np.ndarray | None = None) -> tuple[np.ndarray, ...]:
    """Real and imaginary parts of R_TE, R_TM, T_TE, T_TM (``slab_tables``), ``[m, 256]`` each, for
    the co-polar coefficients of a polarised antenna."""
    return tuple(part for c in (slab_tables(scene, frequency_hz) if slabs is None else slabs)
                 for part in (c.real, c.imag))


def trace(scene: Scene, pose: RadarPose, wavelength_m: float, settings: TracerSettings = TracerSettings(),
          frequency_hz: float | None = None) -> TracedPaths:
    """Trace one frame: rays from the radar at ``pose`` → backscatter paths in the sensor frame.

    Stages: ``_launch`` the wavefront over the field of view; per bounce ``_intersect``, ``_shade``
    (a shadow ray towards the radar) and ``_continue`` (BRDF sampling); ``_collect`` the returns.
    """
    mi = mitsuba()
    frequency_hz = frequency_hz or SPEED_OF_LIGHT_M_PER_S / wavelength_m
    world_polarisation = None
    if settings.polarisation_deg is not None:
        angle = np.radians(settings.polarisation_deg)
        world_polarisation = np.asarray(pose.rotation, dtype=np.float64) @ [0.0, np.cos(angle), np.sin(angle)]
    tables = _SceneTables.build(mi, scene, frequency_hz, settings.mirror_planes, pose.position_m, world_polarisation)
    dr = tables.dr
    # per-frame values enter the kernels as opaque variables, not as constants: a new pose or seed
    # reuses the compiled kernels (and the recording of the frozen bounces) instead of recompiling
    initstate = dr.opaque(mi.UInt64, (0x853C49E6748FEA9B + 0x9E3779B97F4A7C15 * settings.seed) % 2**64)
    radar = dr.opaque(mi.Point3f, [float(v) for v in pose.position_m])
    rotation = [[dr.opaque(mi.Float, float(v)) for v in row] for row in np.asarray(pose.rotation, dtype=np.float64)]
    bounces = _frozen_bounces() if FREEZE else _bounces
    frame = bounces(tables, radar, rotation, initstate, replace(settings, seed=0), float(wavelength_m))
    # read only now: a count waits for its bounce
    rays_cast = sum(int(dr.count(active)[0]) * rays for active, rays in frame.queries)
    return _collect(tables, frame.returns, frame.material_history, frame.d_sensor, pose, settings.max_depth,
                    rays_cast)


#: run the bounces as a frozen function (``dr.freeze``): the first frame of a given scene layout and
#: settings records its kernel launches, later frames replay them without running the Python of
#: ``_bounces`` again; set to False (or ``RADARSIM_NO_FREEZE=1``) to trace every frame in Python
FREEZE = os.environ.get("RADARSIM_NO_FREEZE", "") in ("", "0")
_FROZEN = None


def _frozen_bounces():
    global _FROZEN
    if _FROZEN is None:
        import drjit as dr

        # recordings are kept per input layout (scene sizes, settings, mirror planes); an LRU bound
        # keeps a long test session or many scenes from piling them up
        _FROZEN = dr.freeze(_bounces, limit=32, warn_after=64)
    return _FROZEN


@dataclass(frozen=True)
class _Frame:
    """What the bounces hand to ``_collect``, plus the masks of every query (for ``rays_cast``)."""

    returns: list
    material_history: list
    d_sensor: Any
    queries: list  #: (active mask, rays per mask element) of every query, evaluated


def _bounces(tables: _SceneTables, radar, rotation, initstate, settings: TracerSettings, wavelength_m: float) -> _Frame:
    """Launch the wavefront and run every bounce, one evaluation (one kernel) per bounce. Every input
    that changes from frame to frame is a Dr.Jit value (opaque), so a frozen replay fits any frame."""
    mi, dr = tables.mi, tables.dr
    rng = mi.PCG32(size=settings.rays, initstate=initstate)
    d_sensor, wave = _launch(mi, dr, rng, settings, radar, rotation)
    if tables.polarisation is not None:
        wave = replace(wave, field=_launch_field(tables, wave.ray.d))
    d_omega = settings.solid_angle_sr / settings.rays
    scale = d_omega * wavelength_m**2 / (4 * np.pi) ** 2

    # the Phong exponent whose lobe has the regularisation's half-width (inf: no regularisation)
    regularized_exponent = (float(np.log(0.5) / np.log(np.cos(np.radians(settings.regularize_deg))))
                            if settings.regularize_deg > 0 else None)
    material_history, returns, queries = [], [], []
    for depth in range(1, settings.max_depth + 1):
        hit = _intersect(tables, wave)
        material_history.append(hit.material_or_none)
        back = _shade(tables, wave, hit, radar, scale, depth, settings.min_amplitude, regularized_exponent)
        returns.append(back)
        # the masks of the rays cast are evaluated with the bounce and counted after it: a reduction
        # before that evaluation is a kernel of its own that traces the bounce a second time
        if depth == settings.max_depth:
            dr.eval(material_history[-1], *back.arrays(), *(a for a, _ in tables.queries))  # one kernel, last bounce
            queries += tables.take_queries()
            break
        # a connection through a mirror adds one reflection, so the last bounce has none
        mirrored = [_mirror_return(tables, wave, hit, radar, scale, depth, j, settings.min_amplitude)
                    for j in range(len(tables.planes))]
        returns.extend(mirrored)
        wave = _continue(tables, rng, wave, hit)
        # evaluate the wavefront once per bounce, so later reads never recompute earlier bounces
        dr.eval(wave.ray.o, wave.ray.d, wave.throughput, wave.length_m, wave.phase, wave.active,
                wave.transmissions, wave.transmitted, *(wave.field or ()), material_history[-1], *back.arrays(),
                *(a for m in mirrored for a in m.arrays()), *(a for a, _ in tables.queries))
        queries += tables.take_queries()
    return _Frame(returns, material_history, d_sensor, queries)


# --- the stages; Dr.Jit arrays are [n] per ray (vectors [n] × 3), in the world frame -------------

@dataclass(frozen=True)
class _SceneTables:
    """The Mitsuba scene and the per-face / per-material tables the shading kernels gather from."""

    mi: Any
    dr: Any
    mi_scene: Any
    reflectance: Any  #: [m · 256] Fresnel power reflectance over cos θ
    reflection_phase: Any  #: [m · 256] reflection phase [rad]
    transmittance: Any  #: [m · 256] slab power transmittance (0 for opaque materials)
    transmission_phase: Any  #: [m · 256] transmission phase [rad]
    transmissive: bool  #: some material in use transmits (else shadow rays stop at the first face)
    lobe_exponent: Any  #: [m] n of the cos^n glossy lobe
    diffuse_fraction: Any  #: [m] k_d
    face_material: Any  #: [faces] material index
    face_normals: Any  #: [faces · 3]
    #: this frame's mirror planes: (id Int32, normal Vector3f, offset Float, material UInt32, k_d Float) each
    planes: tuple = ()
    face_plane: Any = None  #: [faces] Int32 candidate mirror plane of each face, −1 for none (None without planes)
    #: the antenna's E-field direction in the world (opaque Vector3f; None: unpolarised)
    polarisation: Any = None
    #: [m · 256] real and imaginary parts of R_TE, R_TM, T_TE, T_TM (``coefficient_tables``; polarised only)
    coefficients: tuple = ()
    #: (active mask, rays per mask element) of each query not yet taken: what ``rays_cast`` counts
    queries: list = field(default_factory=list)

    @classmethod
    def build(cls, mi, scene: Scene, frequency_hz: float, mirror_planes: int = 0,
              radar_m: np.ndarray | None = None, polarisation_m: np.ndarray | None = None) -> _SceneTables:
        import drjit as dr

        mi_scene = scene.mitsuba_scene()
        # the arrays that depend on the scene alone are made once per scene and materials: new
        # arrays every frame (NumPy buffers of varying alignment) made the frozen bounces record again
        key = (float(frequency_hz), tuple(scene.materials), bool(mirror_planes))
        arrays = scene._tracer_arrays.get(key)
        if arrays is None:
            arrays = cls._scene_arrays(mi, scene, frequency_hz, mirror_planes)
            scene._tracer_arrays.clear()  # materials changed: the old arrays are stale
            scene._tracer_arrays[key] = arrays
        *arrays, face_plane, coefficients = arrays
        planes = ()
        candidates = scene.mirror_planes() if mirror_planes else None
        if candidates is not None and len(candidates):
            # the planes nearest the radar that it stands in front of, padded with planes no face
            # lies in (id −2, in front of nothing); every value opaque, so a new frame or scene
            # reuses the compiled kernels
            chosen = list(candidates.nearest(np.zeros(3) if radar_m is None else radar_m, mirror_planes))
            rows = [(int(k), candidates.normals[k], float(candidates.offsets_m[k]), int(candidates.material[k]))
                    for k in chosen] + [(-2, np.array([0.0, 0.0, 1.0]), 1e9, 0)] * (mirror_planes - len(chosen))
            planes = tuple((dr.opaque(mi.Int32, k), dr.opaque(mi.Vector3f, [float(c) for c in n]),
                            dr.opaque(mi.Float, d), dr.opaque(mi.UInt32, m),
                            dr.opaque(mi.Float, float(scene.materials[m].diffuse_fraction)))
                           for k, n, d, m in rows)
        polarised = polarisation_m is not None
        return cls(mi, dr, mi_scene, *arrays, planes, face_plane if planes else None,
                   dr.opaque(mi.Vector3f, [float(v) for v in polarisation_m]) if polarised else None,
                   coefficients if polarised else ())

    @staticmethod
    def _scene_arrays(mi, scene: Scene, frequency_hz: float, mirror_planes: int) -> tuple:
        """The Fresnel tables, whether any used material transmits, the lobe exponents, diffuse
        fractions, face materials and normals, each face's candidate mirror plane (None
        without mirror planes): ``_SceneTables``' fields in order; then the complex coefficient
        tables of a polarised antenna."""
        slabs = slab_tables(scene, frequency_hz)
        tables = [mi.Float(t.ravel().astype(np.float32)) for t in fresnel_tables(scene, frequency_hz, slabs)]
        used = np.zeros(len(scene.materials), bool)
        used[np.unique(scene.face_material)] = True
        transmissive = any(m.transmits and u for m, u in zip(scene.materials, used, strict=True))
        candidates = scene.mirror_planes() if mirror_planes else None
        face_plane = (mi.Int32(candidates.face_plane.astype(np.int32))
                      if candidates is not None and len(candidates) else None)
        return (*tables, transmissive,
                mi.Float(np.array([m.lobe_exponent() for m in scene.materials], dtype=np.float32)),
                mi.Float(np.array([m.diffuse_fraction for m in scene.materials], dtype=np.float32)),
                mi.UInt32(scene.face_material.astype(np.uint32)),
                mi.Float(scene.face_normals().astype(np.float32).ravel()), face_plane,
                tuple(mi.Float(t.ravel().astype(np.float32)) for t in coefficient_tables(scene, frequency_hz, slabs)))

    def nearest(self, ray, active):
        """The nearest hit of each active ray: distance ``t``, ``prim_index``, ``is_valid()``.
        ``ray_intersect`` with minimal ray flags (no UVs or shading frames), not
        ``ray_intersect_preliminary``: on the LLVM backend the preliminary query costs 2.5× as much
        per ray here and its inactive lanes cost as much as active ones (``bench_tracer.py``)."""
        self._record(ray, active)
        return self.mi_scene.ray_intersect(ray, self.mi.RayFlags.Minimal, False, active)

    def occluded(self, ray, active):
        """Whether each active ray hits anything before ``ray.maxt`` (an any-hit test)."""
        self._record(ray, active)
        return self.mi_scene.ray_test(ray, active)

    def _record(self, ray, active) -> None:
        """Keep the query's mask; a width-1 mask (all rays alike) stands for every ray of the query."""
        dr = self.dr
        rays = max(dr.width(ray.o), dr.width(ray.d)) if dr.width(active) == 1 else 1
        self.queries.append((active, rays))

    def take_queries(self) -> list[tuple[Any, int]]:
        """The queries since the last call as (active mask, rays per mask element), and forget them."""
        taken = list(self.queries)
        self.queries.clear()
        return taken

    def _interpolated(self, tables, material, cos_theta) -> list:
        """Each of ``tables`` (``[m · 256]`` over cos θ = 0…1) at ``material`` and ``cos_theta``, linearly
        interpolated. The index is valid by construction on every lane: a lane whose ray missed
        carries a NaN cos θ (read as 0 here), and the table row is clamped after the conversion to an
        integer, so no lane, active or not, reads outside the table (``material`` comes from masked
        gathers of face materials: 0 on inactive lanes)."""
        mi, dr = self.mi, self.dr
        x = dr.select(dr.isfinite(cos_theta), dr.clip(cos_theta, 0.0, 1.0), 0.0) * (_FRESNEL_TABLE - 1)
        i0 = dr.minimum(mi.UInt32(dr.floor(x)), _FRESNEL_TABLE - 2)
        w = x - mi.Float(i0)
        base = material * _FRESNEL_TABLE + i0
        return [dr.lerp(dr.gather(mi.Float, t, base), dr.gather(mi.Float, t, base + 1), w) for t in tables]

    def _lookup(self, power_table, phase_table, material, cos_theta):
        power, phase = self._interpolated((power_table, phase_table), material, cos_theta)
        return power, phase

    def fresnel(self, material, cos_theta):
        """Power reflectance and phase [rad] of ``material`` at ``cos_theta``, interpolated."""
        return self._lookup(self.reflectance, self.reflection_phase, material, cos_theta)

    def transmission(self, material, cos_theta):
        """Power transmittance and phase [rad] of one layer of ``material`` at ``cos_theta``."""
        return self._lookup(self.transmittance, self.transmission_phase, material, cos_theta)

    def coefficients_at(self, material, cos_theta, transmit: bool):
        """The complex TE and TM coefficients ((re, im), (re, im)) of a reflection off (or, with
        ``transmit``, a pass through) ``material`` at ``cos_theta``, interpolated (polarised only)."""
        first = 4 if transmit else 0  # R_TE re, im, R_TM re, im, then T_TE, T_TM
        te_re, te_im, tm_re, tm_im = self._interpolated(self.coefficients[first:first + 4], material, cos_theta)
        return (te_re, te_im), (tm_re, tm_im)


# --- polarisation (``TracerSettings.polarisation_deg``): the wave's E-field as a complex unit vector
# (re, im) of Vector3f, transverse to its direction; its phase is the interactions' phase so far ---

def _transverse(dr, vector, d):
    """``vector`` without its part along the unit ``d``, normalised (0 where nothing is left)."""
    e = vector - dr.dot(vector, d) * d
    return e / dr.maximum(dr.norm(e), 1e-12)


def _launch_field(tables: _SceneTables, d):
    """The antenna's field leaving along ``d``: its polarisation transverse to ``d``, phase 0."""
    return _transverse(tables.dr, tables.polarisation, d), tables.mi.Vector3f(0.0)


def _interact(tables: _SceneTables, field, material, cos_theta, d_in, normal, d_out, transmit: bool = False):
    """One reflection (off a facet of ``normal``) or pass through a layer of the wave ``field``
    travelling along ``d_in``, leaving along ``d_out``: E' = c_TE·(E·s)·s + c_TM·(E·p)·p', s = d_in × n
    the TE direction, p = s × d_in and p' = s × d_r (d_r the facet's mirror direction, or d_in
    through a layer) the TM directions of ``RadarMaterial.slab``'s convention, then E' transverse to
    ``d_out`` (a glossy or diffuse sample leaves off the mirror direction). Returns the power
    coefficient |E'|² and E' normalised."""
    mi, dr = tables.mi, tables.dr
    s = dr.cross(d_in, normal)
    length = dr.norm(s)
    # at normal incidence TE and TM are one wave: any s transverse to d_in will do
    other = dr.cross(d_in, dr.select(dr.abs(d_in.z) < 0.9, mi.Vector3f(0, 0, 1), mi.Vector3f(1, 0, 0)))
    s = dr.select(length > 1e-6, s / dr.maximum(length, 1e-12), other / dr.maximum(dr.norm(other), 1e-12))
    d_r = d_in if transmit else d_in - 2 * dr.dot(d_in, normal) * normal
    p_in, p_out = dr.cross(s, d_in), dr.cross(s, d_r)
    (te_re, te_im), (tm_re, tm_im) = tables.coefficients_at(material, cos_theta, transmit)
    re, im = field
    s_re, s_im = dr.dot(re, s), dr.dot(im, s)
    p_re, p_im = dr.dot(re, p_in), dr.dot(im, p_in)
    # complex products c·a of the TE and TM parts
    out_re = (te_re * s_re - te_im * s_im) * s + (tm_re * p_re - tm_im * p_im) * p_out
    out_im = (te_re * s_im + te_im * s_re) * s + (tm_re * p_im + tm_im * p_re) * p_out
    out_re, out_im = out_re - dr.dot(out_re, d_out) * d_out, out_im - dr.dot(out_im, d_out) * d_out
    power = dr.squared_norm(out_re) + dr.squared_norm(out_im)
    norm = dr.sqrt(dr.maximum(power, 1e-30))
    return power, (out_re / norm, out_im / norm)


def _receive(tables: _SceneTables, field, towards_radar):
    """The antenna's co-polar share of a wave arriving along ``towards_radar``: power |E·e|² and
    phase arg(E·e), e the antenna's polarisation transverse to the arrival direction."""
    dr = tables.dr
    e = _transverse(dr, tables.polarisation, towards_radar)
    re, im = dr.dot(field[0], e), dr.dot(field[1], e)
    return re * re + im * im, dr.atan2(im, re)


@dataclass(frozen=True)
class _Wavefront:
    """The rays still travelling and what they carry from earlier bounces."""

    ray: Any
    throughput: Any  #: β, product of f_r·cos/pdf of earlier bounces
    length_m: Any  #: path length so far [m]
    phase: Any  #: sum of reflection and transmission phases so far [rad]
    active: Any  #: still travelling
    transmissions: Any  #: UInt32, thin layers passed so far
    transmitted: Any = None  #: Bool, the last interaction was a pass through a thin layer
    #: the E-field (re, im) Vector3f of a polarised antenna's wave, phases included (None: unpolarised)
    field: Any = None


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
    plane: Any = None  #: Int32 mirror plane of the face hit, −1 for none (None without mirror planes)


@dataclass(frozen=True)
class _Return:
    """One bounce's next-event contributions: the backscatter that reaches the radar."""

    visible: Any  #: the shadow ray reached the radar and the power is above the floor
    length_m: Any  #: total path length [m]
    power: Any  #: |a|²
    phase: Any  #: reflection phases [rad]
    towards_radar: Any  #: unit vector from the hit to the radar
    depth: int  #: interactions of these paths (reflections and transmissions)
    position: Any  #: the last hit [m]
    reflections: Any  #: UInt32, interactions that were reflections (the path's ``bounces``)

    def arrays(self) -> tuple:
        return self.visible, self.length_m, self.power, self.phase, self.towards_radar, self.position, self.reflections


def _glossy_lobe(dr, direction, mirror, exponent):
    """D(α) = (n+1)/(2π)·cos^n α, the unit-mass lobe around the mirror direction."""
    cos_alpha = dr.maximum(dr.dot(direction, mirror), 0.0)
    return (exponent + 1) / (2 * np.pi) * dr.power(cos_alpha, exponent)


def _brdf(dr, reflectance, diffuse_fraction, lobe, cos_out):
    """f_r = R·((1 − k_d)·D/cos θ_o + k_d/π); cos θ_o floored so grazing lobes stay finite."""
    return reflectance * ((1 - diffuse_fraction) * lobe / dr.maximum(cos_out, 1e-3) + diffuse_fraction / np.pi)


def _launch(mi, dr, rng, settings: TracerSettings, radar, rot) -> tuple[Any, _Wavefront]:
    """Primary rays uniform in azimuth and sin(elevation): their sensor-frame directions, and the
    wavefront leaving the radar (``rot``: the sensor → world rotation, rows of opaque floats)."""
    az = (2 * rng.next_float32() - 1) * np.radians(settings.azimuth_fov_deg)
    sin_el = (2 * rng.next_float32() - 1) * np.sin(np.radians(settings.elevation_fov_deg))
    cos_el = dr.safe_sqrt(1 - sin_el * sin_el)
    s_az, c_az = dr.sincos(az)
    d_sensor = mi.Vector3f(cos_el * c_az, cos_el * s_az, sin_el)
    direction = mi.Vector3f(rot[0][0] * d_sensor.x + rot[0][1] * d_sensor.y + rot[0][2] * d_sensor.z,
                            rot[1][0] * d_sensor.x + rot[1][1] * d_sensor.y + rot[1][2] * d_sensor.z,
                            rot[2][0] * d_sensor.x + rot[2][1] * d_sensor.y + rot[2][2] * d_sensor.z)
    return d_sensor, _Wavefront(mi.Ray3f(radar, direction), mi.Float(1.0), mi.Float(0.0), mi.Float(0.0), mi.Bool(True),
                                mi.UInt32(0), mi.Bool(False))


def _intersect(tables: _SceneTables, wave: _Wavefront) -> _Hit:
    """Nearest hits with minimal ray flags: position from t, normal from the face table (Mitsuba's
    full surface interaction, with UVs and shading frames, is not needed)."""
    mi, dr, ray = tables.mi, tables.dr, wave.ray
    hit = tables.nearest(ray, wave.active)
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
                ray.d + 2 * cos_i * normal,
                None if tables.face_plane is None else dr.select(active, dr.gather(mi.Int32, tables.face_plane, prim,
                                                                                   active), -1))


def _on_frame_plane(tables: _SceneTables, hit: _Hit):
    """Whether each hit lies on one of this frame's mirror planes."""
    on = tables.mi.Bool(False)
    for plane_id, *_ in tables.planes:
        on = on | (hit.plane == plane_id)
    return on


def _shade(tables: _SceneTables, wave: _Wavefront, hit: _Hit, radar, scale: float, depth: int,
           min_amplitude: float, regularized_exponent: float | None = None) -> _Return:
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
    through, through_phase = mi.Float(1.0), mi.Float(0.0)
    half = dr.normalize(w_o - wave.ray.d)
    field = None
    if wave.field is not None:  # the facet's reflection is a field step, the antenna reads its co-polar part
        r_back, field = _interact(tables, wave.field, hit.material, dr.dot(half, w_o), wave.ray.d, half, w_o)
    if depth > 1:  # a first hit's shadow ray retraces the primary ray, which reached it unobstructed
        through, through_phase, visible, field = _clear_towards_radar(tables, shadow, visible, field)
    if field is None:
        r_back, phi_back = tables.fresnel(hit.material, dr.dot(half, w_o))
    else:
        received, phi_back = _receive(tables, field, w_o)
        r_back = r_back * received
    exponent = hit.lobe_exponent
    if regularized_exponent is not None and depth > 1:
        exponent = dr.minimum(exponent, dr.opaque(mi.Float, regularized_exponent))
    lobe = _glossy_lobe(dr, w_o, hit.mirror, exponent)
    if hit.plane is not None and depth > 1:
        # the glossy return off a mirror plane after an earlier reflection is that reflection's
        # mirror connection (``_mirror_return``), computed there instead of sampled here
        lobe = dr.select(_on_frame_plane(tables, hit) & ~wave.transmitted, 0.0, lobe)
    f_r = _brdf(dr, r_back, hit.diffuse_fraction, lobe, cos_o)
    power = wave.throughput * through * scale * f_r * cos_o / (distance * distance)
    visible = visible & (power > min_amplitude**2)
    return _Return(visible, hit.length_m + distance, power, wave.phase + phi_back + through_phase, w_o, depth,
                   hit.position, depth - wave.transmissions)


def _mirror_return(tables: _SceneTables, wave: _Wavefront, hit: _Hit, radar, scale: float, depth: int, j: int,
                   min_amplitude: float) -> _Return:
    """The image method through mirror plane ``j``: from the hit towards the radar's image in the
    plane, off the plane's specular point q and back to the radar. |a|² = β·dΩ·λ²·f_r·cos θ_o·
    (1 − k_d,q)·R_q/((4π)²·D²), D the distance from the hit to the image (the unfolded path), f_r
    the hit's BRDF towards q; both legs must be clear (thin layers pass on the way back, as for
    shadow rays) and q must lie on a face of the plane."""
    mi, dr = tables.mi, tables.dr
    plane_id, normal, offset, material, k_d = tables.planes[j]
    side_radar = dr.dot(normal, radar) - offset
    image = radar - 2 * side_radar * normal
    to_image = image - hit.origin
    distance = dr.norm(to_image)
    w_o = to_image / distance
    cos_o = dr.dot(w_o, hit.normal)
    cos_q = -dr.dot(w_o, normal)
    side_hit = dr.dot(normal, hit.origin) - offset
    active = hit.active & (side_radar > 1e-3) & (side_hit > 0) & (cos_o > 0) & (cos_q > 1e-4) & (hit.plane != plane_id)
    t_plane = side_hit / dr.maximum(cos_q, 1e-4)
    leg = tables.nearest(mi.Ray3f(hit.origin, w_o), active)
    landed = dr.gather(mi.Int32, tables.face_plane, dr.select(active & leg.is_valid(), leg.prim_index, 0), active)
    active = active & leg.is_valid() & (landed == plane_id) & (dr.abs(leg.t - t_plane) < 1e-3 + 1e-4 * t_plane)
    q = hit.origin + w_o * t_plane
    back_origin = q + normal * _OFFSET_M
    to_radar = radar - back_origin
    back_distance = dr.norm(to_radar)
    shadow = mi.Ray3f(back_origin, to_radar / back_distance)
    shadow.maxt = back_distance * (1 - 1e-5)
    half = dr.normalize(w_o - wave.ray.d)
    if wave.field is None:
        through, through_phase, active, _ = _clear_towards_radar(tables, shadow, active)
        r_hit, phi_hit = tables.fresnel(hit.material, dr.dot(half, w_o))
        r_q, phi_q = tables.fresnel(material, cos_q)
    else:  # the hit's and the plane's reflections are field steps, then the layers on the way back
        r_hit, field = _interact(tables, wave.field, hit.material, dr.dot(half, w_o), wave.ray.d, half, w_o)
        r_q, field = _interact(tables, field, material, cos_q, w_o, normal, shadow.d)
        through, through_phase, active, field = _clear_towards_radar(tables, shadow, active, field)
        received, phi_hit = _receive(tables, field, shadow.d)
        r_q, phi_q = r_q * received, mi.Float(0.0)
    f_r = _brdf(dr, r_hit, hit.diffuse_fraction, _glossy_lobe(dr, w_o, hit.mirror, hit.lobe_exponent), cos_o)
    power = wave.throughput * through * scale * f_r * cos_o * (1 - k_d) * r_q / (distance * distance)
    active = active & (power > min_amplitude**2)
    return _Return(active, hit.length_m + distance, power, wave.phase + phi_hit + phi_q + through_phase,
                   shadow.d, depth, q, depth - wave.transmissions + 1)


def _clear_towards_radar(tables: _SceneTables, shadow, visible, field=None):
    """A shadow ray's power transmittance, phase, visibility and (polarised) field: through thin
    layers when the scene has any (``_shadow_through_layers``), else a plain any-hit test."""
    if tables.transmissive:
        return _shadow_through_layers(tables, shadow, visible, field)
    return tables.mi.Float(1.0), tables.mi.Float(0.0), visible & ~tables.occluded(shadow, visible), field


def _shadow_through_layers(tables: _SceneTables, shadow, visible, field=None):
    """Follow shadow rays through up to ``_SHADOW_LAYERS`` thin layers: the product of their power
    transmittances, the sum of their phases (with a polarised ``field``: the field after the layers,
    which carries their phases), and which rays still reach the radar (not stopped by an opaque face
    or by more layers)."""
    mi, dr = tables.mi, tables.dr
    through, phase = mi.Float(1.0), mi.Float(0.0)
    # the first nearest-hit query is also the visibility test (an any-hit test before it cost one
    # more traversal per shadow ray: a clear ray traverses the whole BVH either way)
    pending = visible
    origin, remaining = mi.Point3f(shadow.o), mi.Float(shadow.maxt)
    for _ in range(_SHADOW_LAYERS):
        ray = mi.Ray3f(origin, shadow.d)
        ray.maxt = remaining
        hit = tables.nearest(ray, pending)
        blocked = pending & hit.is_valid()
        prim = dr.select(blocked, hit.prim_index, 0)
        material = dr.gather(mi.UInt32, tables.face_material, prim, blocked)
        normal = dr.gather(mi.Vector3f, tables.face_normals, prim, blocked)
        cos_layer = dr.abs(dr.dot(normal, shadow.d))
        if field is None:
            t_power, t_phase = tables.transmission(material, cos_layer)
        else:
            t_power, after = _interact(tables, field, material, cos_layer, shadow.d, normal, shadow.d, transmit=True)
            t_phase = mi.Float(0.0)
        passes = blocked & (t_power > 0)
        visible = visible & ~(blocked & ~passes)
        if field is not None:
            field = tuple(dr.select(passes, a, b) for a, b in zip(after, field, strict=True))
        through = dr.select(passes, through * t_power, through)
        phase = dr.select(passes, phase + t_phase, phase)
        step = dr.select(blocked, hit.t, 0.0) + _OFFSET_M
        origin = dr.select(passes, origin + shadow.d * step, origin)
        remaining = dr.select(passes, remaining - step, remaining)
        pending = passes & (remaining > 0)
    ray = mi.Ray3f(origin, shadow.d)  # still more faces beyond the last layer allowed: blocked
    ray.maxt = remaining
    return through, phase, visible & ~(pending & tables.occluded(ray, pending)), field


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
    field = None  # the reflected wave's (polarised only)
    if wave.field is None:
        r_i, phi_i = tables.fresnel(hit.material, hit.cos_i)
    else:
        (r_i, field), phi_i = _interact(tables, wave.field, hit.material, hit.cos_i, wave.ray.d, hit.normal,
                                        new_d), mi.Float(0.0)
    lobe = _glossy_lobe(dr, new_d, hit.mirror, n_lobe)
    pdf = k_d * cos_new / np.pi + (1 - k_d) * lobe
    f_new = _brdf(dr, r_i, k_d, lobe, cos_new)
    weight = dr.select(active & (pdf > 0), f_new * cos_new / pdf, 0.0)
    origin, phase, transmissions, transmitted = hit.origin, wave.phase + phi_i, wave.transmissions, mi.Bool(False)
    if tables.transmissive:  # pass a thin layer with probability T/(R + T), weights keep it unbiased
        if wave.field is None:
            t_i, t_phase = tables.transmission(hit.material, hit.cos_i)
        else:
            (t_i, field_through), t_phase = _interact(tables, wave.field, hit.material, hit.cos_i, wave.ray.d,
                                                      hit.normal, wave.ray.d, transmit=True), mi.Float(0.0)
        p_through = dr.select(t_i > 0, t_i / (t_i + r_i), 0.0)
        through = hit.active & (rng.next_float32() < p_through)
        weight = dr.select(through, t_i / p_through, weight / (1 - p_through))
        active = dr.select(through, hit.active, active)
        new_d = dr.select(through, wave.ray.d, new_d)
        origin = dr.select(through, hit.position - hit.normal * _OFFSET_M, origin)
        phase = dr.select(through, wave.phase + t_phase, phase)
        transmissions = dr.select(through, transmissions + 1, transmissions)
        transmitted = through
        if wave.field is not None:
            field = tuple(dr.select(through, a, b) for a, b in zip(field_through, field, strict=True))
    throughput = wave.throughput * weight
    return _Wavefront(mi.Ray3f(origin, new_d), throughput, hit.length_m, phase, active, transmissions, transmitted,
                      field)


def _collect(tables: _SceneTables, returns: list[_Return], material_history: list, d_sensor, pose: RadarPose,
             max_depth: int, rays_cast: int) -> TracedPaths:
    """The visible returns of every bounce, compacted by Dr.Jit (only they reach NumPy, each
    straight into its slice of the frame's arrays), in the sensor frame; the single-bounce paths
    first."""
    mi, dr = tables.mi, tables.dr
    inverse = np.asarray(pose.rotation, dtype=np.float64).T  # world → sensor
    # the arrival direction in the sensor frame and dL/dt are computed in the gather kernel: the
    # rotation and velocity enter as opaque values (a new pose compiles nothing)
    rows_inverse = [[dr.opaque(mi.Float, float(v)) for v in row] for row in inverse]
    moving = pose.velocity_m_per_s is not None
    if moving:
        velocity = np.asarray(pose.velocity_m_per_s, dtype=np.float64)
        v_world = [dr.opaque(mi.Float, float(v)) for v in velocity]
        v_sensor = [dr.opaque(mi.Float, float(v)) for v in inverse @ velocity]
    # single-bounce returns first, then multi-bounce ones: the multipath split takes two slices
    single_bounce = [mi.UInt32(back.reflections) <= 1 for back in returns]
    kept = [(back, dr.compress(back.visible & (single if first else ~single)))
            for first in (True, False) for back, single in zip(returns, single_bounce, strict=True)]
    counts = [dr.width(idx) for _, idx in kept]
    n = sum(counts)
    length, amplitude, reflections = np.empty(n), np.empty(n, np.complex128), np.empty(n, np.int32)
    rate = np.empty(n) if moving else None
    # [n, 3] views of [3, n] arrays: each axis is written (and later read, e.g. by the synthesis's
    # ``departure.T``) contiguously
    arrival, departure, last_hits = (np.empty((3, n)).T for _ in range(3))
    materials = np.full((n, max_depth), -1, dtype=np.int32)
    # every set's columns are gathered in one evaluation (one kernel launch per set, no wait
    # between them), then copied into the frame's arrays
    sets = []
    for (back, idx), count in zip(kept, counts, strict=True):
        if count == 0:
            continue

        def take(value, kind=mi.Float, idx=idx):
            if dr.width(value) == 1:  # a per-frame constant (e.g. no transmission yet)
                return dr.gather(kind, value, dr.zeros(mi.UInt32, dr.width(idx)))
            return dr.gather(kind, value, idx)

        magnitude = dr.sqrt(take(back.power))
        sin, cos = dr.sincos(take(back.phase))
        towards, leaving = [take(c) for c in back.towards_radar], [take(c) for c in d_sensor]
        # from the radar towards the last hit, in the sensor frame
        arriving = [-sum(r * t for r, t in zip(row, towards, strict=True)) for row in rows_inverse]
        columns = [take(back.length_m), magnitude * cos, magnitude * sin, take(mi.UInt32(back.reflections), mi.UInt32),
                   *arriving, *leaving, *(take(c) for c in back.position)]
        if moving:  # dL/dt = −(u_dep + u_arr)·v, as towards·v_world − u_dep·v_sensor
            columns.append(sum(t * v for t, v in zip(towards, v_world, strict=True))
                           - sum(d * v for d, v in zip(leaving, v_sensor, strict=True)))
        sets.append((count, columns, [take(m, mi.Int32) for m in material_history[:back.depth]]))
    dr.eval(*(c for _, columns, history in sets for c in (*columns, *history)))
    start = 0
    for count, columns, history in sets:
        rows = slice(start, start + count)
        length[rows], amplitude[rows].real, amplitude[rows].imag, reflections[rows] = (c.numpy() for c in columns[:4])
        for k, target in enumerate((arrival, departure, last_hits)):
            for axis in range(3):
                target[rows, axis] = columns[4 + 3 * k + axis].numpy()
        if moving:
            rate[rows] = columns[13].numpy()
        for depth, materials_at in enumerate(history):
            materials[rows, depth] = materials_at.numpy()
        start += count
    return TracedPaths(Paths(length, amplitude, departure, arrival, rate, reflections), materials, last_hits,
                       rays_cast)


def first_hits(scene: Scene, origins_m: np.ndarray, directions: np.ndarray,
               max_distance_m: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Nearest hit of each ray: distance [m] (inf for a miss) and face index (−1), ``[n]`` each.

    The same Mitsuba scene and ``ray_intersect`` as the radar tracer; the lidar uses it too.
    """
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
