"""Dataset generation: determinism, reader round trip, resume, local processes and Ray, the
corner-reflector scene and the raw capture."""

import json
from pathlib import Path

import numpy as np
import pytest

from radarcore.data import HistorySamples, RadarHDDataset
from radarsim.dataset.config import GenerateConfig
from radarsim.dataset.generate import generate
from radarsim.dataset.knobs import REALISM_DEFAULTS
from radarsim.dataset.pipeline import generate_trajectory
from radarsim.dataset.writer import pending_trajectories
from radarsim.scene.trajectory import Trajectory

SMALL = dict(preset="single_room", frames=4, rays=20_000, max_depth=2, workers=1)


def _images(root: Path) -> dict[str, bytes]:
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*.png"))}


def reflector_scene(folder: Path, apex_m, opening) -> tuple[Path, Path]:
    """A metal trihedral (apex ``apex_m``, opening along ``opening``, 0.25 m edges, faces both ways
    round) as ``folder/reflector.glb`` and its material map: (mesh, map)."""
    import trimesh

    from radarsim.scene.meshes import trihedral_mesh

    vertices, faces = trihedral_mesh(np.asarray(apex_m, dtype=float), opening, 0.25)
    scene = trimesh.Scene()
    scene.add_geometry(trimesh.Trimesh(vertices, np.concatenate([faces, faces[:, ::-1]]), process=False),
                       node_name="trihedral", geom_name="trihedral")
    scene.export(folder / "reflector.glb")
    (folder / "materials.toml").write_text('[materials]\n"trihedral*" = "metal"\n')
    return folder / "reflector.glb", folder / "materials.toml"


def test_generation_is_deterministic_and_readable(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    generate(GenerateConfig(out=str(a), trajectories=1, seed=3, **SMALL), progress=False)
    generate(GenerateConfig(out=str(b), trajectories=1, seed=3, **SMALL), progress=False)
    assert _images(a) == _images(b) and len(_images(a)) == 12
    c = tmp_path / "c"
    generate(GenerateConfig(out=str(c), trajectories=1, seed=4, **SMALL), progress=False)
    assert _images(a) != _images(c)
    ds = RadarHDDataset.open(a)  # the radarhd reader takes the folder unchanged
    assert ds.frames == {"900": [0, 1, 2, 3]}
    x, y = HistorySamples(ds, history=2)[0]
    assert x.shape == (3, 256, 64) and y.shape == (1, 256, 512)
    meta = json.loads((a / "meta" / "900" / "config.json").read_text())
    assert meta["generate"]["seed"] == 3 and meta["frames"] == 4
    assert meta["knobs"]["radar"]["noise_figure_db"] == REALISM_DEFAULTS["radar.noise_figure_db"]  # what was used
    assert Trajectory.read_tum(a / "meta" / "900" / "poses.tum").positions_m.shape == (4, 3)


def test_resume_after_an_interrupted_run(tmp_path):
    config = GenerateConfig(out=str(tmp_path / "d"), trajectories=2, **SMALL)
    generate_trajectory(config.model_dump_json(), 0)  # trajectory 900 finished …
    staging = tmp_path / "d" / ".staging" / "901" / "radar"  # … 901 interrupted mid-way
    staging.mkdir(parents=True)
    (staging / "R_901_0.png").write_bytes(b"partial")
    assert pending_trajectories(config) == [1]
    assert RadarHDDataset.open(tmp_path / "d").trajectories == ["900"]  # the partial one is invisible
    before = (tmp_path / "d" / "radar" / "R_900_0.png").stat().st_mtime_ns
    summary = generate(config, progress=False)
    assert summary["trajectories_generated"] == 1 and summary["trajectories_skipped"] == 1
    assert (tmp_path / "d" / "radar" / "R_900_0.png").stat().st_mtime_ns == before  # not regenerated
    assert RadarHDDataset.open(tmp_path / "d").trajectories == ["900", "901"]
    assert not (tmp_path / "d" / ".staging" / "901").exists()


def test_two_local_processes(tmp_path):
    summary = generate(GenerateConfig(out=str(tmp_path / "p"), trajectories=2, **{**SMALL, "workers": 2}),
                       progress=False)
    assert summary["frames"] == 8
    assert set(summary["stage_seconds"]) == {"tracing", "synthesis", "lidar", "dsp", "writing"}
    assert RadarHDDataset.open(tmp_path / "p").trajectories == ["900", "901"]


def test_ray_local_cluster(tmp_path):
    pytest.importorskip("ray")
    local = generate(GenerateConfig(out=str(tmp_path / "l"), trajectories=2, **SMALL), progress=False)
    remote = generate(GenerateConfig(out=str(tmp_path / "r"), trajectories=2, ray_address="local",
                                     **{**SMALL, "workers": 2}), progress=False)
    assert remote["workers"] == "ray" and remote["frames"] == local["frames"] == 8
    assert _images(tmp_path / "l") == _images(tmp_path / "r")  # same seeds, same data, wherever it runs


def test_corner_reflector_scene(tmp_path):
    """One metal trihedral, apex 4 m away at +20°, static radar: the brightest radar pixel sits at
    that range row and azimuth column, and the lidar sees it at the same azimuth."""
    azimuth = np.radians(20.0)
    apex = np.array([4.0 * np.cos(azimuth), 4.0 * np.sin(azimuth), 1.0])
    reflector_scene(tmp_path, apex, -(apex - [0, 0, 1.0]))
    poses = tmp_path / "static.tum"
    poses.write_text("0.0 0 0 1.0 0 0 0 1\n0.05 0 0 1.0 0 0 0 1\n")
    out = tmp_path / "cr"
    generate(GenerateConfig(out=str(out), mesh=str(tmp_path / "reflector.glb"),
                            materials=str(tmp_path / "materials.toml"), poses=[str(poses)], trajectories=1, frames=2,
                            rays=200_000, workers=1, realism_defaults=False), progress=False)  # datasheet physics
    ds = RadarHDDataset.open(out)
    radar = ds.radar("900", 0)
    row, col = np.unravel_index(np.argmax(radar), radar.shape)
    # the trihedral's phase centre is its apex: 4 m, +20°
    assert abs(row - np.searchsorted(np.linspace(0, 10.8, 256), 4.0)) <= 2
    assert abs(col - np.searchsorted(np.linspace(-90, 90, 64), 20.0)) <= 1
    lidar_cols = np.nonzero(ds.lidar("900", 0))[1]
    lidar_az = np.linspace(-90, 90, 512)[lidar_cols]
    assert len(lidar_cols) > 0 and abs(np.median(lidar_az) - 20.0) < 4.0


def test_a_moving_radar_sees_the_reflector_where_each_frame_stands(tmp_path):
    """The radar walks at 1 m/s towards a trihedral 4 m ahead, its poses stamped 100 s into a
    capture: every frame's brightest pixel sits at that frame's distance, since each frame's paths
    describe its own pose (the time since the capture began must not move them)."""
    reflector_scene(tmp_path, [4.0, 0.0, 1.0], [-1.0, 0.0, 0.0])
    stamps_s, x_m = [100.0, 100.05, 101.0, 101.05], [0.0, 0.05, 1.0, 1.05]
    (tmp_path / "walk.tum").write_text("".join(f"{t} {x} 0 1.0 0 0 0 1\n" for t, x in zip(stamps_s, x_m, strict=True)))
    out = tmp_path / "walk"
    generate(GenerateConfig(out=str(out), mesh=str(tmp_path / "reflector.glb"),
                            materials=str(tmp_path / "materials.toml"), poses=[str(tmp_path / "walk.tum")],
                            trajectories=1, frames=4, rays=200_000, workers=1, realism_defaults=False), progress=False)
    ds = RadarHDDataset.open(out)
    for i, x in enumerate(x_m):
        row = np.unravel_index(np.argmax(ds.radar("900", i)), (256, 64))[0]
        assert abs(row - np.searchsorted(np.linspace(0, 10.8, 256), 4.0 - x)) <= 2, f"frame {i}"


def test_raw_capture_matches_the_radar_images(tmp_path):
    """--write-bin: the DCA1000 capture holds the ADC codes the radar images were made from."""
    from PIL import Image

    from radarsim.radar.dca1000 import read_bin
    from radarsim.radar.dsp import frame_to_radarhd_image

    out = tmp_path / "b"
    generate(GenerateConfig(out=str(out), trajectories=1, write_bin=True, **SMALL), progress=False)
    cube = read_bin(out / "raw" / "900.bin", chirps_per_frame=3)
    assert cube.shape == (4, 3, 4, 512)
    for i in range(4):
        image = np.asarray(Image.open(out / "radar" / f"R_900_{i}.png"))
        assert np.array_equal(image, frame_to_radarhd_image(cube[i]))
    # without the capture only the azimuth TX's chirps are synthesised: every image is the same
    lean = tmp_path / "lean"
    generate(GenerateConfig(out=str(lean), trajectories=1, **SMALL), progress=False)
    assert _images(lean) == _images(out) and len(_images(lean)) == 12
    assert not (lean / "raw").exists()


def test_seed_stages_keep_their_values():
    """The stage numbers enter every seed sequence: renumbering one would change the data."""
    from radarsim.dataset.seeds import SeedStage, stage_seed

    assert {s.name: int(s) for s in SeedStage} == {"WALK": 1, "STATIC": 2, "RECEIVER": 3, "LIDAR": 4, "TRACER": 5,
                                                    "RANDOMISE": 6}
    assert stage_seed(5, 1, SeedStage.TRACER, 3) == int(np.random.SeedSequence([5, 1, 5, 3]).generate_state(1)[0])


def _openradar_organize(raw_frame: np.ndarray, num_chirps: int, num_rx: int, num_samples: int) -> np.ndarray:
    """What OpenRadar's ``DCA1000.organize`` does with one frame of int16 words (complex, 2 LVDS
    lanes): I of two samples, then their Q; ``[num_chirps, num_rx, num_samples]`` with num_chirps
    = loops × TX."""
    frame = np.zeros(len(raw_frame) // 2, dtype=complex)
    frame[0::2] = raw_frame[0::4] + 1j * raw_frame[2::4]
    frame[1::2] = raw_frame[1::4] + 1j * raw_frame[3::4]
    return frame.reshape((num_chirps, num_rx, num_samples))


def test_full_raw_capture_holds_every_loop_of_every_frame(tmp_path):
    """--write-bin full: frames × loops × TX × RX × samples int16 I/Q in DCA1000 order, its .cfg
    with the profile's 64 loops, read back alike by OpenRadar's organize, the reader and bin2images;
    its first loop and the images are those of --write-bin first with the same seed, bit for bit."""
    from PIL import Image
    from typer.testing import CliRunner

    from radarapps.sim_cli import app
    from radarsim.radar.config import RadarConfig
    from radarsim.radar.dca1000 import read_bin, read_capture

    small = {**SMALL, "frames": 2}
    full, first = tmp_path / "full", tmp_path / "first"
    generate(GenerateConfig(out=str(full), trajectories=1, seed=5, write_bin="full", **small), progress=False)
    generate(GenerateConfig(out=str(first), trajectories=1, seed=5, write_bin="first", **small), progress=False)
    radar = RadarConfig()  # the generated trajectory's profile: RadarHD's
    frames, loops, tx, rx, samples = 2, radar.loops_per_frame, len(radar.tx_order), radar.rx_channels, \
        radar.adc_samples
    assert (loops, tx, rx, samples) == (64, 3, 4, 512)
    capture, cfg = full / "raw" / "900.bin", full / "raw" / "900.cfg"
    assert capture.stat().st_size == frames * loops * tx * rx * samples * 2 * 2  # int16 I and Q
    profile = RadarConfig.from_ti_cfg(cfg)
    assert (profile.loops_per_frame, profile.tx_order, profile.frames_per_capture) == (loops, radar.tx_order, frames)
    assert json.loads((full / "meta" / "900" / "config.json").read_text())["dca1000_chirps_per_frame"] == loops * tx
    cube = read_capture(capture, profile)
    assert cube.shape == (frames, loops * tx, rx, samples)
    words = np.fromfile(capture, dtype="<i2").reshape(frames, -1)
    for f in range(frames):
        organized = _openradar_organize(words[f], loops * tx, rx, samples)
        assert np.array_equal(organized, cube[f])
    by_loop = cube.reshape(frames, loops, tx, rx, samples)
    assert np.array_equal(by_loop[:, 0], read_bin(first / "raw" / "900.bin", chirps_per_frame=tx))
    assert not np.array_equal(by_loop[:, 1], by_loop[:, 0])  # later loops: their own chirps and noise
    assert _images(full) == _images(first)
    result = CliRunner().invoke(app, ["bin2images", str(capture), "--out", str(tmp_path / "back"), "--traj", "900"])
    assert result.exit_code == 0, result.output
    for i in range(frames):
        assert np.array_equal(np.asarray(Image.open(tmp_path / "back" / "radar" / f"R_900_{i}.png")),
                              np.asarray(Image.open(full / "radar" / f"R_900_{i}.png")))


def test_full_raw_capture_measures_the_walking_speed(tmp_path):
    """The radar walks at 1 m/s towards a trihedral 4 m ahead: the full capture's range-Doppler
    peak in the reflector's range bins sits at −1 m/s (approaching) within one Doppler bin
    (λ / (2 · 64 · T_loop) = 0.14 m/s), as the 64 loops' phase progression says."""
    from radarsim.radar.config import RadarConfig
    from radarsim.radar.dca1000 import read_capture
    from radarsim.radar.dsp import doppler_velocities_m_per_s, range_axis_m, range_doppler_heatmap

    reflector_scene(tmp_path, [4.0, 0.0, 1.0], [-1.0, 0.0, 0.0])
    (tmp_path / "walk.tum").write_text("0.0 0 0 1.0 0 0 0 1\n0.05 0.05 0 1.0 0 0 0 1\n")
    out = tmp_path / "walk"
    generate(GenerateConfig(out=str(out), mesh=str(tmp_path / "reflector.glb"),
                            materials=str(tmp_path / "materials.toml"), poses=[str(tmp_path / "walk.tum")],
                            trajectories=1, frames=2, rays=100_000, workers=1, realism_defaults=False,
                            write_bin="full"), progress=False)
    profile = RadarConfig.from_ti_cfg(out / "raw" / "900.cfg")
    frame = read_capture(out / "raw" / "900.bin", profile)[0]
    heatmap = range_doppler_heatmap(frame, profile)  # [doppler, range]
    near = np.abs(range_axis_m(profile) - 4.0) < 0.1
    doppler_bin = np.unravel_index(np.argmax(heatmap[:, near]), heatmap[:, near].shape)[0]
    velocity = doppler_velocities_m_per_s(profile.loops_per_frame, profile.loop_time_s, profile.wavelength_m)
    assert abs(velocity[doppler_bin] - (-1.0)) <= profile.velocity_resolution_m_per_s


def test_write_bin_option_values(tmp_path, monkeypatch):
    """--write-bin takes off, first or full; alone (last, or before another option) it is first, as
    the flag it was, and --no-write-bin is off; a config's true / false read as first / off."""
    from typer.testing import CliRunner

    import radarsim.dataset.generate as generate_module
    from radarapps.sim_cli import app

    class Resolved(Exception):
        """The config the command would generate with, instead of generating."""

    def fake_generate(config, *args, **kwargs):
        raise Resolved(config)

    monkeypatch.setattr(generate_module, "generate", fake_generate)
    base = ["generate", "--out", str(tmp_path / "d")]
    cases = {(): "off", ("--write-bin",): "first", ("--write-bin", "--seed", "2"): "first",
             ("--write-bin", "first"): "first", ("--write-bin", "full"): "full", ("--write-bin=full",): "full",
             ("--write-bin", "off"): "off", ("--no-write-bin",): "off"}
    for extra, expected in cases.items():
        result = CliRunner().invoke(app, [*base, *extra])
        assert isinstance(result.exception, Resolved), (extra, result.output)
        assert result.exception.args[0].write_bin == expected, extra
    assert CliRunner().invoke(app, [*base, "--write-bin", "every"]).exit_code != 0
    assert GenerateConfig(out="d", write_bin=True).write_bin == "first"
    assert GenerateConfig(out="d", write_bin=False).write_bin == "off"
