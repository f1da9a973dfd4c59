"""77 GHz radar materials: ITU-R P.2040-3 permittivity models, Fresnel reflection, a glossy lobe
width from roughness, a diffuse fraction, and the lidar behaviour of the same surface.

ITU-R P.2040-3 Table 3: ε' = a·f^b, σ = c·f^d [S/m], f in GHz; ε = ε' − j·σ/(ε0·ω).
Fabric and carpet are approximations (no ITU entry): low-loss textiles ε' ≈ 1.5–2.5.
Users add or override materials with TOML::

    [materials.my_panel]
    itu = "wood"            # start from an entry (optional)
    roughness_deg = 6.0     # width of the specular lobe
    diffuse_fraction = 0.2  # share of the scattered power that is Lambertian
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

    def __post_init__(self) -> None:
        if self.relative_permittivity < 1:
            raise ValueError(f"material {self.name}: relative_permittivity must be >= 1")
        if not 0 <= self.diffuse_fraction <= 1:
            raise ValueError(f"material {self.name}: diffuse_fraction must be in [0, 1]")
        if not 0.05 <= self.roughness_deg <= 60:
            raise ValueError(f"material {self.name}: roughness_deg must be in [0.05, 60]")
        if not 0 <= self.lidar_reflectivity <= 1:
            raise ValueError(f"material {self.name}: lidar_reflectivity must be in [0, 1]")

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

    def reflectance(self, cos_incidence: np.ndarray, frequency_hz: float) -> np.ndarray:
        """Unpolarised power reflectance (|Γ_TE|² + |Γ_TM|²)/2."""
        te, tm = self.fresnel(cos_incidence, frequency_hz)
        return 0.5 * (np.abs(te) ** 2 + np.abs(tm) ** 2)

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


def default_library(frequency_hz: float = 77e9) -> dict[str, RadarMaterial]:
    """The built-in 77 GHz library; keys are the names meshes refer to."""
    lib = {
        "concrete": itu_material("concrete", frequency_hz, roughness_deg=4.0, diffuse_fraction=0.25,
                                 lidar_reflectivity=0.6),
        "brick": itu_material("brick", frequency_hz, roughness_deg=6.0, diffuse_fraction=0.3, lidar_reflectivity=0.5),
        "plasterboard": itu_material("plasterboard", frequency_hz, roughness_deg=3.0, diffuse_fraction=0.15,
                                     lidar_reflectivity=0.8),
        "wood": itu_material("wood", frequency_hz, roughness_deg=4.0, diffuse_fraction=0.2, lidar_reflectivity=0.5),
        "glass": itu_material("glass", frequency_hz, roughness_deg=0.5, diffuse_fraction=0.02, lidar_reflectivity=0.05,
                              lidar_transparent=True),
        "ceiling_board": itu_material("ceiling_board", frequency_hz, roughness_deg=8.0, diffuse_fraction=0.4,
                                      lidar_reflectivity=0.7),
        "chipboard": itu_material("chipboard", frequency_hz, roughness_deg=3.0, diffuse_fraction=0.2,
                                  lidar_reflectivity=0.5),
        "floorboard": itu_material("floorboard", frequency_hz, roughness_deg=3.0, diffuse_fraction=0.2,
                                   lidar_reflectivity=0.4),
        "metal": itu_material("metal", frequency_hz, roughness_deg=1.0, diffuse_fraction=0.02, lidar_reflectivity=0.3),
        "fabric": RadarMaterial("fabric", 2.0, 0.05, roughness_deg=25.0, diffuse_fraction=0.8, lidar_reflectivity=0.4),
        "carpet": RadarMaterial("carpet", 2.5, 0.1, roughness_deg=30.0, diffuse_fraction=0.9, lidar_reflectivity=0.3),
    }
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
               "lidar_reflectivity", "lidar_transparent"}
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
