"""77 GHz radar materials: ITU-R P.2040-3 permittivity models, Fresnel reflection, thin-slab
reflection and transmission, a glossy lobe width from roughness, a diffuse fraction, and the lidar
behaviour of the same surface.

A material with ``thickness_m > 0`` is a thin layer (a plasterboard sheet, a glass pane): every
face of a mesh made of it reflects and transmits as one slab of that thickness, with the multiple
internal reflections in closed form (ITU-R P.2040-3 §3.4, the form Sionna RT uses). A box of such a
material is two layers with an air gap between them (a stud wall, a double pane). ``thickness_m =
0`` is a half-space: the face reflects with the plain Fresnel coefficients and transmits nothing
(concrete, metal, brick, floors: at 77 GHz 10 cm of concrete costs ~100 dB).

ITU-R P.2040-3 Table 3: ε' = a·f^b, σ = c·f^d [S/m], f in GHz; ε = ε' − j·σ/(ε0·ω).
Fabric and carpet are approximations (no ITU entry): low-loss textiles ε' ≈ 1.5–2.5.
Users add or override materials with TOML::

    [materials.my_panel]
    itu = "wood"            # start from an entry (optional)
    roughness_deg = 6.0     # width of the specular lobe
    diffuse_fraction = 0.2  # share of the scattered power that is Lambertian
    thickness_m = 0.018     # a thin layer that transmits (0 = opaque half-space)
    lidar_reflectivity = 0.4
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

EPSILON_0 = 8.8541878128e-12  #: vacuum permittivity [F/m]

#: ITU-R P.2040-3 Table 3 (a, b, c, d) and its frequency range [GHz]
ITU_P2040 = {
    "concrete": (5.24, 0.0, 0.0462, 0.7822),
    "brick": (3.91, 0.0, 0.0238, 0.16),
    "plasterboard": (2.73, 0.0, 0.0085, 0.9395),
    "wood": (1.99, 0.0, 0.0047, 1.0718),
    "glass": (6.31, 0.0, 0.0036, 1.3394),
    "ceiling_board": (1.48, 0.0, 0.0011, 1.0750),
    "chipboard": (2.58, 0.0, 0.0217, 0.7800),
    "plywood": (2.71, 0.0, 0.33, 0.0),
    "marble": (7.074, 0.0, 0.0055, 0.9262),
    "floorboard": (3.66, 0.0, 0.0044, 1.3515),
    "metal": (1.0, 0.0, 1e7, 0.0),
}


@dataclass(frozen=True)
class RadarMaterial:
    """A surface at radar and lidar wavelengths."""

    name: str
    relative_permittivity: float  #: ε' (real part)
    conductivity_s_per_m: float  #: σ [S/m] at the radar frequency
    roughness_deg: float = 2.0  #: angular half-width of the specular lobe [deg]; smaller = more mirror-like
    diffuse_fraction: float = 0.1  #: share of scattered power going to the Lambertian part
    lidar_reflectivity: float = 0.5  #: lidar return probability scale (0 = never returns)
    lidar_transparent: bool = False  #: lidar passes through (glass)
    thickness_m: float = 0.0  #: thin-layer thickness [m]; 0 = opaque half-space (see the module doc)

    def __post_init__(self) -> None:
        if self.relative_permittivity < 1:
            raise ValueError(f"material {self.name}: relative_permittivity must be >= 1")
        if not 0 <= self.diffuse_fraction <= 1:
            raise ValueError(f"material {self.name}: diffuse_fraction must be in [0, 1]")
        if not 0.05 <= self.roughness_deg <= 60:
            raise ValueError(f"material {self.name}: roughness_deg must be in [0.05, 60]")
        if not 0 <= self.lidar_reflectivity <= 1:
            raise ValueError(f"material {self.name}: lidar_reflectivity must be in [0, 1]")
        if not 0 <= self.thickness_m <= 1:
            raise ValueError(f"material {self.name}: thickness_m must be in [0, 1] m (0 = opaque half-space)")

    def permittivity(self, frequency_hz: float) -> complex:
        """Complex relative permittivity ε' − j·σ/(ε0·ω)."""
        return complex(self.relative_permittivity,
                       -self.conductivity_s_per_m / (EPSILON_0 * 2 * np.pi * frequency_hz))

    def fresnel(self, cos_incidence: np.ndarray, frequency_hz: float) -> tuple[np.ndarray, np.ndarray]:
        """Fresnel reflection coefficients (TE, TM) of a half-space at incidence cos θ, ``[n]`` complex."""
        eps = self.permittivity(frequency_hz)
        cos_i = np.clip(np.asarray(cos_incidence, dtype=np.float64), 0.0, 1.0)
        sin2 = 1 - cos_i**2
        root = np.sqrt(eps - sin2 + 0j)
        te = (cos_i - root) / (cos_i + root)
        tm = (eps * cos_i - root) / (eps * cos_i + root)
        return te, tm

    def slab(self, cos_incidence: np.ndarray, frequency_hz: float) -> tuple[np.ndarray, ...]:
        """Reflection and transmission coefficients (R_TE, R_TM, T_TE, T_TM) of one layer of
        ``thickness_m`` in vacuum, ``[n]`` complex each (ITU-R P.2040-3 eqs. 37–38 with
        q = 2π·d/λ·√(ε − sin²θ)):  R = Γ′(1 − e^{−j2q})/(1 − Γ′²e^{−j2q}),
        T = (1 − Γ′²)e^{−jq}/(1 − Γ′²e^{−j2q}), Γ′ the half-space ``fresnel`` coefficient. The
        transmitted ray keeps its direction and the phase is referred to the face, as in Sionna RT.
        A half-space (thickness 0) gives the Fresnel coefficients and T = 0."""
        te, tm = self.fresnel(cos_incidence, frequency_hz)
        if self.thickness_m == 0:
            zero = np.zeros_like(te)
            return te, tm, zero, zero
        cos_i = np.clip(np.asarray(cos_incidence, dtype=np.float64), 0.0, 1.0)
        wavelength = 299_792_458.0 / frequency_hz
        q = 2 * np.pi * self.thickness_m / wavelength * np.sqrt(self.permittivity(frequency_hz) - (1 - cos_i**2) + 0j)
        one_way, round_trip = np.exp(-1j * q), np.exp(-2j * q)
        out = []
        for gamma in (te, tm):
            denominator = 1 - gamma**2 * round_trip
            out.append((gamma * (1 - round_trip) / denominator, (1 - gamma**2) * one_way / denominator))
        (r_te, t_te), (r_tm, t_tm) = out
        return r_te, r_tm, t_te, t_tm

    def reflectance(self, cos_incidence: np.ndarray, frequency_hz: float) -> np.ndarray:
        """Unpolarised power reflectance (|R_TE|² + |R_TM|²)/2 (the slab's for a thin layer)."""
        r_te, r_tm, _, _ = self.slab(cos_incidence, frequency_hz)
        return 0.5 * (np.abs(r_te) ** 2 + np.abs(r_tm) ** 2)

    def transmittance(self, cos_incidence: np.ndarray, frequency_hz: float) -> np.ndarray:
        """Unpolarised power transmittance (|T_TE|² + |T_TM|²)/2 of one layer (0 for a half-space)."""
        _, _, t_te, t_tm = self.slab(cos_incidence, frequency_hz)
        return 0.5 * (np.abs(t_te) ** 2 + np.abs(t_tm) ** 2)

    @property
    def transmits(self) -> bool:
        return self.thickness_m > 0

    def lobe_exponent(self) -> float:
        """Phong exponent n of cos^n(α) whose power falls to 1/2 at α = roughness_deg."""
        return float(np.log(0.5) / np.log(np.cos(np.radians(self.roughness_deg))))


def itu_material(itu_name: str, frequency_hz: float = 77e9, **kw) -> RadarMaterial:
    """A material from ITU-R P.2040-3 Table 3 at ``frequency_hz``."""
    if itu_name not in ITU_P2040:
        raise KeyError(f"no ITU-R P.2040 material {itu_name!r}; known: {', '.join(ITU_P2040)}")
    a, b, c, d = ITU_P2040[itu_name]
    f_ghz = frequency_hz / 1e9
    return RadarMaterial(kw.pop("name", itu_name), a * f_ghz**b, c * f_ghz**d, **kw)


def rayleigh_diffuse_fraction(rms_height_m: float, wavelength_m: float = 299_792_458.0 / 77e9) -> float:
    """Share of the scattered power that leaves the specular direction from a surface of RMS height
    ``rms_height_m``: 1 − ρ², ρ² = exp(−(4π·h·cos θ/λ)²) the Kirchhoff (Beckmann) specular
    reduction at normal incidence. Below the Rayleigh criterion h < λ/8 (0.49 mm at 77 GHz) a surface
    is smooth: at 3.9 mm wavelength painted plaster (h ≈ 0.1 mm) keeps 95 % of its power specular."""
    return float(1 - np.exp(-(4 * np.pi * rms_height_m / wavelength_m) ** 2))


#: the physics behind the built-in library: RMS surface height [mm] (sets the diffuse share through
#: ``rayleigh_diffuse_fraction``), specular lobe half-width [deg] (facet slopes), one-layer thickness
#: [mm] (0 = opaque half-space) and lidar reflectivity. Heights are typical finishes (painted plaster
#: and laminate 0.05–0.1 mm, painted concrete 0.2 mm, mineral-fibre ceiling tiles 0.5 mm, textiles
#: ≥ 1 mm); thicknesses are common sheets (12.5 mm plasterboard, 6 mm glass, 18 mm chipboard).
SURFACES = {
    #                rms [mm]  lobe [deg]  thickness [mm]  lidar
    "concrete": (0.2, 4.0, 0.0, 0.6),
    "brick": (1.0, 6.0, 0.0, 0.5),
    "plasterboard": (0.1, 2.0, 12.5, 0.8),
    "wood": (0.05, 2.0, 20.0, 0.5),
    "glass": (0.001, 0.5, 6.0, 0.05),
    "ceiling_board": (0.5, 6.0, 15.0, 0.7),
    "chipboard": (0.05, 2.0, 18.0, 0.5),
    "floorboard": (0.1, 3.0, 0.0, 0.4),
    "metal": (0.02, 1.0, 0.0, 0.3),
    #: a hard floor (polished concrete, terrazzo, vinyl on screed): concrete's permittivity, smooth
    "polished_concrete": (0.02, 1.0, 0.0, 0.5),
}


#: library materials whose permittivity is another ITU-R P.2040 row's
_ITU_BASE = {"polished_concrete": "concrete"}


def itu_row(name: str) -> str | None:
    """The ``ITU_P2040`` row whose ε' and σ the built-in material ``name`` (or its ``itu_`` alias)
    takes, None for one with values of its own (fabric, carpet) or unknown."""
    base = name.removeprefix("itu_")
    return _ITU_BASE.get(base, base) if base in SURFACES else None


def default_library(frequency_hz: float = 77e9) -> dict[str, RadarMaterial]:
    """The built-in library at ``frequency_hz``, from ``SURFACES`` and ITU-R P.2040-3; keys are the
    names meshes refer to. Fabric (a cubicle partition's cover, a chair) and carpet have no ITU entry:
    low-loss textiles, ε' ≈ 2–2.5, rough (diffuse), fabric a 5 mm layer, carpet opaque (on a slab)."""
    wavelength = 299_792_458.0 / frequency_hz
    lib = {}
    for name, (rms_mm, lobe_deg, thickness_mm, lidar) in SURFACES.items():
        lib[name] = itu_material(_ITU_BASE.get(name, name), frequency_hz, name=name, roughness_deg=lobe_deg,
                                 diffuse_fraction=round(rayleigh_diffuse_fraction(rms_mm * 1e-3, wavelength), 4),
                                 lidar_reflectivity=lidar, thickness_m=thickness_mm * 1e-3,
                                 lidar_transparent=name == "glass")
    lib["fabric"] = RadarMaterial("fabric", 2.0, 0.05, roughness_deg=20.0, diffuse_fraction=0.8,
                                  lidar_reflectivity=0.4, thickness_m=0.005)
    lib["carpet"] = RadarMaterial("carpet", 2.5, 0.1, roughness_deg=20.0, diffuse_fraction=0.9,
                                  lidar_reflectivity=0.3)
    # Sionna RT scene files name materials after ITU types: itu_concrete, itu_metal, …
    lib.update({f"itu_{name}": replace(m, name=f"itu_{name}") for name, m in list(lib.items())})
    return lib


def load_library(path: str | Path | None = None, frequency_hz: float = 77e9) -> dict[str, RadarMaterial]:
    """The default library updated by a TOML file's ``[materials.<name>]`` tables."""
    lib = default_library(frequency_hz)
    if path is None:
        return lib
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise ValueError(f"{path}: cannot read materials TOML ({exc})") from exc
    allowed = {"itu", "base", "relative_permittivity", "conductivity_s_per_m", "roughness_deg", "diffuse_fraction",
               "lidar_reflectivity", "lidar_transparent", "thickness_m"}
    for name, table in data.get("materials", {}).items():
        if not isinstance(table, dict):
            continue  # a name → material mapping (handled by the scene loader)
        unknown = set(table) - allowed
        if unknown:
            raise ValueError(f"{path}: [materials.{name}] has unknown keys {sorted(unknown)}; "
                             f"allowed: {sorted(allowed)}")
        fields = dict(table)
        base_name = fields.pop("base", None)
        itu = fields.pop("itu", None)
        if itu is not None:
            base = itu_material(itu, frequency_hz)
        elif base_name is not None:
            if base_name not in lib:
                raise ValueError(f"{path}: [materials.{name}] base {base_name!r} is not a known material")
            base = lib[base_name]
        else:
            base = lib.get(name)
        try:
            lib[name] = replace(base, name=name, **fields) if base else RadarMaterial(name=name, **fields)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{path}: [materials.{name}]: {exc}") from exc
    return lib


def scaled_material(material: RadarMaterial, roughness_scale: float = 1.0, diffuse_scale: float = 1.0,
                    transmission: bool = True, permittivity_scale: float = 1.0) -> RadarMaterial:
    """``material`` with its lobe width × ``roughness_scale`` (kept in 0.05–60°), its diffuse
    fraction × ``diffuse_scale`` (capped at 1), its complex permittivity × ``permittivity_scale``
    (ε' and σ alike, so the loss tangent stays; ε' kept ≥ 1) and, without ``transmission``, as an
    opaque half-space: the realism knobs ``office.roughness_scale``, ``office.diffuse_scale``,
    ``office.permittivity_scale``, ``office.transmission``."""
    return replace(material, roughness_deg=float(np.clip(material.roughness_deg * roughness_scale, 0.05, 60)),
                   diffuse_fraction=float(min(material.diffuse_fraction * diffuse_scale, 1.0)),
                   relative_permittivity=float(max(material.relative_permittivity * permittivity_scale, 1.0)),
                   conductivity_s_per_m=material.conductivity_s_per_m * permittivity_scale,
                   thickness_m=material.thickness_m if transmission else 0.0)
