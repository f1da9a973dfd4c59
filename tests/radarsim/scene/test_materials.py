"""Thin-slab reflection and transmission (ITU-R P.2040) against an independent transfer-matrix
computation, energy conservation, the Fabry–Pérot limit, and the orientation figures for 77 GHz
plasterboard and glass; physics-derived diffuse shares."""

import numpy as np
import pytest

from radarsim.scene.materials import RadarMaterial, default_library, load_library, rayleigh_diffuse_fraction

FREQUENCY_HZ = 77e9
WAVELENGTH_M = 299_792_458.0 / FREQUENCY_HZ
COS = np.array([1.0, 0.8, 0.5, 0.2])


def transfer_matrix(material: RadarMaterial, cos_theta: float, polarisation: str) -> tuple[complex, complex]:
    """Reflection and transmission of one layer in vacuum by its characteristic matrix (Born & Wolf
    §1.6, e^{jωt} convention), TE admittances cos θ and √(ε − sin²θ), TM 1/cos θ and ε/√(ε − sin²θ)."""
    eta = material.permittivity(FREQUENCY_HZ)
    root = np.sqrt(eta - (1 - cos_theta**2) + 0j)
    delta = 2 * np.pi * material.thickness_m / WAVELENGTH_M * root
    y0, y1 = (cos_theta, root) if polarisation == "te" else (1 / cos_theta, eta / root)
    m11, m12, m21, m22 = np.cos(delta), 1j * np.sin(delta) / y1, 1j * y1 * np.sin(delta), np.cos(delta)
    denominator = y0 * m11 + y0 * y0 * m12 + m21 + y0 * m22
    return (y0 * m11 + y0 * y0 * m12 - m21 - y0 * m22) / denominator, 2 * y0 / denominator


@pytest.mark.parametrize("name", ["plasterboard", "glass", "wood", "chipboard", "fabric"])
def test_slab_coefficients_equal_the_transfer_matrix(name):
    material = default_library()[name]
    r_te, r_tm, t_te, t_tm = material.slab(COS, FREQUENCY_HZ)
    for k, cos in enumerate(COS):
        ref_r_te, ref_t_te = transfer_matrix(material, cos, "te")
        ref_r_tm, ref_t_tm = transfer_matrix(material, cos, "tm")
        assert r_te[k] == pytest.approx(ref_r_te, abs=1e-12) and t_te[k] == pytest.approx(ref_t_te, abs=1e-12)
        # TM reflection: the matrix refers the reflected H field, P.2040 the E field (a sign)
        assert abs(r_tm[k]) == pytest.approx(abs(ref_r_tm), abs=1e-12)
        assert t_tm[k] == pytest.approx(ref_t_tm, abs=1e-12)


def test_lossless_slab_conserves_energy_and_a_half_wave_slab_is_transparent():
    lossless = RadarMaterial("lossless", 4.0, 0.0, thickness_m=0.0071)
    r_te, r_tm, t_te, t_tm = lossless.slab(COS, FREQUENCY_HZ)
    assert np.allclose(np.abs(r_te) ** 2 + np.abs(t_te) ** 2, 1.0, atol=1e-12)
    assert np.allclose(np.abs(r_tm) ** 2 + np.abs(t_tm) ** 2, 1.0, atol=1e-12)
    half_wave = RadarMaterial("half_wave", 4.0, 0.0, thickness_m=WAVELENGTH_M / (2 * np.sqrt(4.0)))
    assert half_wave.reflectance(np.array([1.0]), FREQUENCY_HZ)[0] == pytest.approx(0.0, abs=1e-20)
    assert half_wave.transmittance(np.array([1.0]), FREQUENCY_HZ)[0] == pytest.approx(1.0, abs=1e-12)


def test_lossy_slab_loses_energy_and_half_space_transmits_nothing():
    library = default_library()
    board = library["plasterboard"]
    assert np.all(board.reflectance(COS, FREQUENCY_HZ) + board.transmittance(COS, FREQUENCY_HZ) < 1)
    concrete = library["concrete"]
    assert not concrete.transmits and np.all(concrete.transmittance(COS, FREQUENCY_HZ) == 0)
    te, tm = concrete.fresnel(COS, FREQUENCY_HZ)
    assert np.allclose(concrete.reflectance(COS, FREQUENCY_HZ), 0.5 * (np.abs(te) ** 2 + np.abs(tm) ** 2))
    # a very thick lossy layer reflects like its half-space
    thick = RadarMaterial("thick", board.relative_permittivity, board.conductivity_s_per_m, thickness_m=0.5)
    half_space = 0.5 * sum(np.abs(c) ** 2 for c in board.fresnel(COS, FREQUENCY_HZ))
    assert np.allclose(thick.reflectance(COS, FREQUENCY_HZ), half_space, rtol=1e-6)


@pytest.mark.parametrize(("name", "low_db", "high_db"), [("plasterboard", 6.0, 8.0), ("glass", 5.0, 7.5)])
def test_one_way_losses_at_79_ghz_match_the_orientation_figures(name, low_db, high_db):
    """12.5 mm plasterboard ≈ 7 dB, 6 mm glass ≈ 6.5 dB one way at 77–81 GHz, normal incidence."""
    material = default_library(79e9)[name]
    loss_db = -10 * np.log10(material.transmittance(np.array([1.0]), 79e9)[0])
    assert low_db <= loss_db <= high_db


def test_diffuse_share_follows_the_rayleigh_roughness_of_the_surface():
    assert rayleigh_diffuse_fraction(0.0) == 0.0
    h = WAVELENGTH_M / (4 * np.pi)  # (4π·h/λ)² = 1
    assert rayleigh_diffuse_fraction(h, WAVELENGTH_M) == pytest.approx(1 - np.exp(-1.0), abs=1e-12)
    library = default_library()
    for smooth in ("plasterboard", "glass", "metal", "wood"):
        assert library[smooth].diffuse_fraction <= 0.1  # smooth at 3.9 mm: mostly specular
    assert library["ceiling_board"].diffuse_fraction > 0.5


def test_thickness_is_a_materials_toml_key(tmp_path):
    path = tmp_path / "materials.toml"
    path.write_text('[materials.thin_glass]\nbase = "glass"\nthickness_m = 0.004\n')
    assert load_library(path)["thin_glass"].thickness_m == 0.004
    path.write_text('[materials.bad]\nbase = "glass"\nthickness_m = -1.0\n')
    with pytest.raises(ValueError, match="thickness_m"):
        load_library(path)


def test_one_record_per_material_gives_the_library_and_the_itu_table():
    """``MATERIALS``: one record per material, its ITU-R P.2040-3 row and its surface; the library,
    ``ITU_P2040`` and ``itu_row`` are views of them."""
    from radarsim.scene.materials import ITU_P2040, MATERIALS, itu_material, itu_row

    names = [r.name for r in MATERIALS]
    assert len(names) == len(set(names))
    library = default_library()
    assert [n for n in library if not n.startswith("itu_")] == [r.name for r in MATERIALS if r.library]
    assert ITU_P2040 == {r.name: r.itu for r in MATERIALS if r.itu is not None and r.itu_row == r.name}
    for record in MATERIALS:
        if record.itu is not None:
            a, b, c, d = record.itu
            assert ITU_P2040[record.itu_row] == record.itu
            assert itu_material(record.itu_row).conductivity_s_per_m == pytest.approx(c * 77.0**d)
        if record.library:
            assert library[record.name] == record.material(FREQUENCY_HZ)
            assert library[f"itu_{record.name}"].relative_permittivity == library[record.name].relative_permittivity
            assert itu_row(record.name) == record.itu_row and itu_row(f"itu_{record.name}") == record.itu_row
    assert itu_row("polished_concrete") == "concrete" and itu_row("fabric") is None and itu_row("plywood") is None
    glass = library["glass"]
    assert glass.lidar_transparent and glass.thickness_m == 0.006
    assert glass.diffuse_fraction == round(rayleigh_diffuse_fraction(0.001e-3, WAVELENGTH_M), 4)


def test_the_records_load_from_a_materials_toml(tmp_path):
    """Every built-in record written as a ``[materials.<name>]`` table (its Table 3 coefficients and
    surface) loads back as the same material; a table may give the RMS height instead of the share."""
    from radarsim.scene.materials import MATERIALS, RECORD_KEYS, load_materials

    def value(v):
        return "true" if v is True else "false" if v is False else (f"[{', '.join(map(repr, v))}]"
                                                                    if isinstance(v, tuple) else repr(v))

    lines = []
    for record in MATERIALS:
        if record.library:
            lines.append(f"[materials.copy_{record.name}]")
            lines += [f"{key} = {value(getattr(record, key))}" for key in RECORD_KEYS
                      if getattr(record, key) is not None]
    path = tmp_path / "materials.toml"
    path.write_text("\n".join(lines) + "\n")
    library = load_library(path, 79e9)
    for record in MATERIALS:
        if record.library:
            copy = library[f"copy_{record.name}"]
            assert copy == record.material(79e9, name=f"copy_{record.name}")
    records = load_materials(path)
    assert records["copy_concrete"].itu == next(r.itu for r in MATERIALS if r.name == "concrete")
    path.write_text('[materials.rough_wood]\nbase = "wood"\nrms_height_m = 0.002\n'
                    '[materials.own]\nitu = [2.0, 0.0, 0.01, 1.0]\nroughness_deg = 5.0\n')
    library = load_library(path)
    assert library["rough_wood"].diffuse_fraction == round(rayleigh_diffuse_fraction(0.002, WAVELENGTH_M), 4)
    assert library["rough_wood"].thickness_m == default_library()["wood"].thickness_m
    assert library["own"].relative_permittivity == 2.0 and library["own"].conductivity_s_per_m == pytest.approx(0.77)
    path.write_text('[materials.both]\nbase = "wood"\nrms_height_m = 0.002\ndiffuse_fraction = 0.3\n')
    with pytest.raises(ValueError, match=r"\[materials.both\].*rms_height_m or diffuse_fraction"):
        load_library(path)
    path.write_text('[materials.nothing]\nroughness_deg = 3.0\n')
    with pytest.raises(ValueError, match=r"\[materials.nothing\].*needs itu"):
        load_library(path)
