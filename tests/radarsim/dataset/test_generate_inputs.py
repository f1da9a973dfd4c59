"""Bad inputs to ``radarsim generate`` and what a capture must hold: pose files, reruns with
other settings, crashing or killed workers, the DCA1000 capture and its profile, seeds on record."""

import hashlib
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from radarapps.sim_cli import app
from radarcore.data import RadarHDDataset
from radarsim.dataset.config import GenerateConfig
from radarsim.dataset.generate import generate
from radarsim.dataset.runners import run_processes
from radarsim.dataset.world import office_seed
from radarsim.propagation.paths import point_target_paths
from radarsim.radar.config import RadarConfig
from radarsim.radar.synthesis import Synthesizer
from radarsim.scene.trajectory import Trajectory
from tests.radarsim.radar.test_capture import PROFILE_2D
from tests.radarsim.scene.test_trajectory import edit_tum_line, static_pose_file

SMALL = dict(preset="single_room", frames=4, rays=20_000, max_depth=2, workers=1)
runner = CliRunner()


def test_bad_pose_file_stops_generate_before_any_work(tmp_path):
    """NaN in one of two pose files: the command refuses up front (it crashed finufft with SIGSEGV
    and took the healthy trajectory down), no trajectory is started."""
    good, bad = static_pose_file(tmp_path / "good.tum"), static_pose_file(tmp_path / "bad.tum")
    edit_tum_line(bad, 1, 2, "nan")
    out = tmp_path / "ds"
    result = runner.invoke(app, ["generate", "--out", str(out), "--preset", "single_room", "--trajectories", "2",
                                 "--frames", "4", "--rays", "20000", "--poses", str(good), "--poses", str(bad)])
    assert result.exit_code == 2 and "bad.tum: pose 2 has a NaN or infinite value" in result.output
    assert not (out / "meta").exists()


def test_a_short_pose_file_is_an_error_not_a_short_trajectory(tmp_path):
    path = static_pose_file(tmp_path / "walk.tum", n=3)
    with pytest.raises(ValueError, match=r"walk.tum: 3 poses for 4 frames; pass --frames 3"):
        generate(GenerateConfig(out=str(tmp_path / "ds"), trajectories=1, poses=[str(path)], **SMALL), progress=False)


def test_non_finite_paths_raise_instead_of_crashing_finufft():
    config = RadarConfig()
    paths = point_target_paths([[4.0, 0.0, 0.0], [np.nan, 1.0, 0.0]], 1.0, config.wavelength_m)
    with pytest.raises(ValueError, match="non-finite value"):
        Synthesizer(config).signal(paths)


def _job(payload: str, k: int) -> dict:
    """A stand-in trajectory job: 900 crashes its process, 902 raises, 901 and 903 finish."""
    if k == 0:
        time.sleep(0.5)
        os.kill(os.getpid(), signal.SIGSEGV)
    if k == 2:
        raise ValueError("bad scene")
    time.sleep(1.0)
    return {"trajectory": str(900 + k), "frames": 1}


def test_a_crashing_worker_costs_only_its_own_trajectory(tmp_path):
    config = GenerateConfig(out=str(tmp_path), trajectories=4, workers=2)
    results, failures = run_processes(config, config.model_dump_json(), [0, 1, 2, 3], lambda n: None, job=_job)
    assert sorted(r["trajectory"] for r in results) == ["901", "903"]
    assert set(failures) == {"900", "902"}
    assert "worker process died" in failures["900"] and failures["902"] == "ValueError: bad scene"


def test_rerun_with_other_settings_is_refused(tmp_path):
    out = tmp_path / "ds"
    generate(GenerateConfig(out=str(out), trajectories=1, seed=1, **SMALL), progress=False)
    with pytest.raises(ValueError, match=r"already holds 1 trajectories generated with other settings \(frames 4 → 5, "
                                         r"seed 1 → 2\)"):
        generate(GenerateConfig(out=str(out), trajectories=1, seed=2, **{**SMALL, "frames": 5}), progress=False)
    assert json.loads((out / "generate.json").read_text())["seed"] == 1  # the record still tells the truth
    summary = generate(GenerateConfig(out=str(out), trajectories=1, seed=1, **{**SMALL, "workers": 2}), progress=False)
    assert summary["trajectories_skipped"] == 1  # other run settings (workers) are fine


def test_seeds_and_frame_rate_on_record(tmp_path):
    """meta records the office seed actually used; walks have one pose per frame period of the profile."""
    cfg = tmp_path / "profile_2d.cfg"
    cfg.write_text(PROFILE_2D)  # 100 ms frames
    out = tmp_path / "ds"
    config = GenerateConfig(out=str(out), trajectories=2, seed=3, radar_cfg=str(cfg), **{**SMALL, "frames": 3})
    generate(config, progress=False)
    from radarsim.scene.office import load_preset

    for k, name in enumerate(("900", "901")):
        meta = json.loads((out / "meta" / name / "config.json").read_text())
        assert meta["seeds"]["office"] == load_preset("single_room").seed + 3000 + k == office_seed(config, k)
        times = Trajectory.read_tum(out / "meta" / name / "poses.tum").times_s
        assert np.allclose(np.diff(times), 0.1, atol=1e-6)


@pytest.mark.parametrize("profile", ["radarhd", "profile_2d"])
def test_written_capture_reproduces_the_radar_pngs_byte_for_byte(tmp_path, profile):
    """--write-bin writes the capture and its profile (<traj>.cfg, one TDM loop a frame, the frame
    count); bin2images picks the profile up and writes the same PNG files."""
    extra = {}
    if profile == "profile_2d":
        (tmp_path / "p.cfg").write_text(PROFILE_2D)
        extra["radar_cfg"] = str(tmp_path / "p.cfg")
    out = tmp_path / "ds"
    generate(GenerateConfig(out=str(out), trajectories=1, write_bin=True, **SMALL, **extra), progress=False)
    capture = RadarConfig.from_ti_cfg(out / "raw" / "900.cfg")
    assert capture.frames_per_capture == 4 and capture.loops_per_frame == 1
    meta = json.loads((out / "meta" / "900" / "config.json").read_text())
    assert meta["dca1000_chirps_per_frame"] == capture.chirps_per_frame and meta["dca1000_cfg"] == "raw/900.cfg"
    result = runner.invoke(app, ["bin2images", str(out / "raw" / "900.bin"), "--out", str(tmp_path / "back"),
                                 "--traj", "900"])
    assert result.exit_code == 0, result.output
    for i in range(4):
        assert (tmp_path / "back" / "radar" / f"R_900_{i}.png").read_bytes() == \
            (out / "radar" / f"R_900_{i}.png").read_bytes()
    # the default (64-loop) profile on this capture disagrees with the profile beside it
    (tmp_path / "default.cfg").write_text(RadarConfig().to_ti_cfg())
    result = runner.invoke(app, ["bin2images", str(out / "raw" / "900.bin"), "--out", str(tmp_path / "x"),
                                 "--cfg", str(tmp_path / "default.cfg")])
    assert result.exit_code == 2 and "disagrees with" in result.output and "900.cfg beside the capture" in result.output


def _children(pid: int) -> list[int]:
    path = Path(f"/proc/{pid}/task/{pid}/children")
    return [int(c) for c in path.read_text().split()] if path.exists() else []


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0]
    except (FileNotFoundError, ProcessLookupError):
        return False
    return state not in ("Z", "X")


@pytest.mark.skipif(not Path("/proc/self/task").exists(), reason="needs Linux /proc")
def test_killed_generate_takes_its_workers_with_it(tmp_path):
    command = [sys.executable, "-m", "radarapps.sim_cli", "generate", "--out", str(tmp_path / "ds"), "--preset",
               "single_room", "--trajectories", "2", "--frames", "400", "--rays", "20000", "--workers", "2"]
    parent = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    workers: list[int] = []
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and len(workers) < 2:
            workers = [c for c in _children(parent.pid) if "spawn_main" in Path(f"/proc/{c}/cmdline").read_text()]
            time.sleep(0.2)
        assert len(workers) >= 2, "the workers did not start"
        parent.send_signal(signal.SIGKILL)
        parent.wait()
        deadline = time.monotonic() + 15
        while time.monotonic() < deadline and any(_alive(w) for w in workers):
            time.sleep(0.2)
        assert not any(_alive(w) for w in workers)
    finally:
        parent.kill()
        for w in workers:
            if _alive(w):
                os.kill(w, signal.SIGKILL)


def test_a_material_knob_scales_that_material_only(tmp_path):
    """``material.<name>.permittivity_scale``: that library material's ε' and σ × the value, in a
    procedural office and in a user mesh alike; the others unchanged."""
    from radarsim.dataset.knobs import check_knobs, knob_default
    from radarsim.dataset.world import build_world

    base = GenerateConfig(out="unused", trajectories=1, preset="single_room", realism_defaults=False)
    scaled = base.model_copy(update={"overrides": {"material.concrete.permittivity_scale": 2.0}})
    before = {m.name: m for m in build_world(base, 0).scene.materials}
    after = {m.name: m for m in build_world(scaled, 0).scene.materials}
    assert "concrete" in before and len(before) > 1
    for name, m in before.items():
        factor = 2.0 if name == "concrete" else 1.0
        assert after[name].relative_permittivity == pytest.approx(m.relative_permittivity * factor, rel=1e-12)
        assert after[name].conductivity_s_per_m == pytest.approx(m.conductivity_s_per_m * factor, rel=1e-12)
    from radarsim.scene.meshes import box_mesh, write_meshes

    mesh = write_meshes(tmp_path / "room.glb", [("shell", *box_mesh([0, 0, 1.5], [8, 6, 3]), "concrete"),
                                                 ("desk", *box_mesh([2, 0, 0.4], [1, 1, 0.8]), "wood")])
    plain, doubled = ({m.name: m.relative_permittivity
                       for m in build_world(c.model_copy(update={"mesh": str(mesh)}), 0).scene.materials}
                      for c in (base, scaled))
    assert set(plain) == {"concrete", "wood"}
    assert doubled == pytest.approx({n: e * (2.0 if n == "concrete" else 1.0) for n, e in plain.items()})
    assert knob_default("material.carpet.permittivity_scale") == 1.0
    for bad in ("material.unobtainium.permittivity_scale", "office.floor_materials", "office.ceiling_material"):
        with pytest.raises(ValueError, match="unknown knob"):
            check_knobs({bad: 1.0})
    assert "material" not in base.knobs(0)  # records of datasets without one stay as they were


def test_the_polarisation_knob_reaches_the_tracer_and_is_recorded_only_when_set():
    """``tracer.polarisation_deg`` (set or randomised per trajectory) is each frame's
    ``TracerSettings.polarisation_deg``; unset, the tracer is unpolarised and the trajectory's
    knob record has no ``tracer`` group."""
    from radarsim.dataset.knobs import check_knobs, knob_default
    from radarsim.dataset.pipeline import set_up, tracer_settings

    base = GenerateConfig(out="unused", trajectories=2, frames=2, preset="single_room")
    assert "tracer" not in base.knobs(0)
    assert tracer_settings(set_up(base, 0), base, 0, 1).polarisation_deg is None
    vertical = base.model_copy(update={"overrides": {"tracer.polarisation_deg": 90.0}})
    assert tracer_settings(set_up(vertical, 0), vertical, 0, 1).polarisation_deg == 90.0
    drawn = base.model_copy(update={"randomise": {"tracer.polarisation_deg": (0.0, 90.0)}})
    angles = [tracer_settings(set_up(drawn, k), drawn, k, 0).polarisation_deg for k in range(2)]
    assert all(0.0 <= a <= 90.0 for a in angles) and angles[0] != angles[1]
    assert np.isnan(knob_default("tracer.polarisation_deg"))
    with pytest.raises(ValueError, match="unknown knob"):
        check_knobs({"tracer.rays": 1.0})


def test_the_shipped_domain_randomisation_config_resolves_to_per_walk_draws_in_its_ranges():
    """``configs/pretrain_dr.toml`` is a valid ``--config`` file: its ``[randomise]`` ranges hold, and
    two walks draw different receivers and surfaces inside them."""
    from pathlib import Path

    from radarsim.dataset.config import resolve_config

    path = Path(__file__).resolve().parents[3] / "configs" / "pretrain_dr.toml"
    config = resolve_config(path, {"out": "unused", "trajectories": 2})
    assert config.randomise["receiver.tx2_gain_db"] == (-40.0, 0.0) and len(config.randomise) == 7
    draws = [config.knobs(k) for k in range(2)]
    for key, (low, high) in config.randomise.items():
        group, _, name = key.partition(".")
        values = [d[group][name] for d in draws]
        assert all(low <= v <= high for v in values) and values[0] != values[1], key


#: a wall and, in a ``g`` group inside the wall's ``o`` object, a desk
ROOM_OBJ = ("v 0 0 0\nv 4 0 0\nv 4 3 0\nv 0 3 0\nv 0 0 2.5\nv 4 0 2.5\nv 4 3 2.5\nv 1 1 0\nv 2 1 0\nv 2 2 0.8\n"
            "o wall_east\nf 2 3 7\nf 2 7 6\ng desk\nf 8 9 10\n")
ROOM_MAP = '[materials]\n"desk" = "metal"\n"wall_*" = "plasterboard"\n'
TINY = ["--trajectories", "1", "--frames", "2", "--rays", "2000", "--max-depth", "2", "--workers", "1"]


def _room(tmp_path, obj: str = ROOM_OBJ, materials: str = ROOM_MAP) -> list[str]:
    """``generate`` options of a one-trajectory run through the room (``ROOM_OBJ``) with a static
    pose file."""
    (tmp_path / "room.obj").write_text(obj)
    (tmp_path / "materials.toml").write_text(materials)
    poses = static_pose_file(tmp_path / "walk.tum", n=2)
    return ["--mesh", str(tmp_path / "room.obj"), "--materials", str(tmp_path / "materials.toml"), "--poses",
            str(poses), *TINY]


@pytest.mark.parametrize(("obj", "materials", "message"), [
    (ROOM_OBJ, '[materials]\n"wall_*" = "plasterboard"\n',
     'room.obj: no radar material for 1 mesh(es): desk; map them in the [materials] table of a TOML file (glob '
     'patterns allowed), e.g. "desk" = "concrete"'),
    (ROOM_OBJ.split("o wall_east")[0] + "o empty\n", ROOM_MAP, "room.obj: no triangle meshes in the file"),
    (ROOM_OBJ, "[materials\n", "materials.toml: cannot read materials TOML (Expected ']' at the end of a table "
                               "declaration (at line 1, column 11))"),
    (ROOM_OBJ, '[materials]\n"desk" = "oak"\n"wall_*" = "plasterboard"\n',
     "room.obj: mesh 'desk': unknown radar material 'oak'; known: brick,"),
    (ROOM_OBJ, ROOM_MAP + '"lamp" = "metal"\n',
     "materials.toml: material map entry that decides no mesh's material: 'lamp' matches no mesh. The meshes are "
     "named: desk, wall_east; fix or remove the entry"),
    (ROOM_OBJ.replace("v 2 2 0.8", "v 2 nan 0.8"), ROOM_MAP,
     "room.obj:10: vertex 10 is 'v 2 nan 0.8', not a finite position; fix or remove it"),
], ids=["unmapped-group", "empty-mesh", "toml-syntax", "unknown-material", "unused-map-entry", "nan-vertex"])
def test_mesh_and_map_errors_stop_generate_before_any_work(tmp_path, obj, materials, message):
    """They were trajectory failures (exit 1, "rerun the same command", a .staging and a
    generate.json left); now they are input errors: exit 2, nothing in --out."""
    out = tmp_path / "ds"
    result = runner.invoke(app, ["generate", "--out", str(out), *_room(tmp_path, obj, materials)])
    assert result.exit_code == 2, result.output
    assert message in result.output and "trajectories failed" not in result.output
    assert not out.exists()


def test_an_unknown_preset_stops_generate_before_any_work(tmp_path):
    out = tmp_path / "ds"
    result = runner.invoke(app, ["generate", "--out", str(out), "--preset", "singel_room", *TINY])
    assert result.exit_code == 2 and "no office preset 'singel_room'; known: " in result.output
    assert not out.exists()


def test_an_out_that_cannot_be_a_dataset_folder_is_refused_before_any_work(tmp_path):
    """An --out that is a file, lies under one, or cannot be written: one line, exit 2 (it was a raw
    ``[Errno 17] File exists``)."""
    taken = tmp_path / "taken"
    taken.write_text("keep me")
    cases = [(taken, f"--out {taken}: is a file; give a folder"),
             (taken / "ds", f"--out {taken / 'ds'}: cannot be created, {taken} is a file; choose another path")]
    if Path("/proc/self").is_dir():  # nothing can be created there, even by root
        cases.append((Path("/proc/radarsim_ds"), "--out /proc/radarsim_ds: /proc is not writable; choose another path"))
    for out, message in cases:
        result = runner.invoke(app, ["generate", "--out", str(out), "--preset", "single_room", *TINY])
        assert result.exit_code == 2 and message in result.output and "Errno" not in result.output, result.output
    assert taken.read_text() == "keep me"


def test_a_run_the_disk_cannot_hold_is_refused_after_its_estimate(tmp_path, monkeypatch):
    """--frames 100000000: the estimate of disk and time comes first, then the refusal, at once
    and with nothing written (before, nothing was said for a minute)."""
    import shutil

    monkeypatch.setattr(shutil, "disk_usage", lambda path: shutil._ntuple_diskusage(100e9, 50e9, 50e9))
    out = tmp_path / "ds"
    result = runner.invoke(app, ["generate", "--out", str(out), "--preset", "single_room", "--trajectories", "2",
                                 "--frames", "100000000"])
    assert result.exit_code == 2
    lines = [line for line in result.output.splitlines() if line]
    assert re.fullmatch(r"radarsim: 200000000 frame pairs to generate \(2 trajectories\): about [\d.]+ TB on disk "
                        r"\([\d.]+ kB a frame pair; 50\.0 GB free on .*'s file system\) and about "
                        r"231\.5 days–289\.4 days at 8–10 frame pairs/s, typical of 2 cores with 100k rays",
                        lines[0]), lines[0]
    assert re.fullmatch(rf"radarsim: --out {re.escape(str(out))}: 200000000 frame pairs need about [\d.]+ TB on "
                        rf"disk \([\d.]+ kB a frame pair\), but {re.escape(str(tmp_path))}'s file system has 50\.0 "
                        r"GB free; generate fewer --frames or --trajectories, or choose another --out",
                        lines[1]), lines[1]
    assert len(lines) == 2 and not out.exists()


def test_the_time_estimate_uses_the_folders_own_throughput(tmp_path):
    from radarsim.dataset.generate import estimate

    config = GenerateConfig(out=str(tmp_path), trajectories=2, frames=36_000, preset="single_room")
    assert "about 2.0 h–2.5 h at 8–10 frame pairs/s, typical of 2 cores" in estimate(config, [0, 1]).describe()
    (tmp_path / "throughput.json").write_text(json.dumps({"frame_pairs_per_s": 2.0}))
    plan = estimate(config, [1])
    assert plan.frames == 36_000 and plan.files == 3 * 36_000 + 4
    assert "about 5.0 h at 2.00 frame pairs/s, as the last run into this folder" in plan.describe()


def test_an_input_file_edited_between_runs_is_refused(tmp_path):
    """A material map (or pose file) edited between two runs into one folder: the rerun is refused
    by name, and generate.json keeps the sha256 of the files its trajectories were made from."""
    out = tmp_path / "ds"
    options = ["generate", "--out", str(out), *_room(tmp_path)]
    result = runner.invoke(app, options)
    assert result.exit_code == 0, result.output
    record = json.loads((out / "generate.json").read_text())
    files = {name: hashlib.sha256(Path(name).read_bytes()).hexdigest()
             for name in (str(tmp_path / n) for n in ("room.obj", "materials.toml", "walk.tum"))}
    assert record["input_sha256"] == files
    assert GenerateConfig.model_validate(record).mesh == str(tmp_path / "room.obj")  # still reads as its config
    (tmp_path / "materials.toml").write_text(ROOM_MAP.replace("metal", "wood"))
    result = runner.invoke(app, options)
    new = hashlib.sha256((tmp_path / "materials.toml").read_bytes()).hexdigest()
    assert result.exit_code == 2
    assert (f"{out} already holds 1 trajectories generated from other input files: {tmp_path / 'materials.toml'} "
            f"(sha256 {files[str(tmp_path / 'materials.toml')][:12]}… → {new[:12]}…) changed since; restore it to "
            "finish the dataset, or choose another --out for the new version") in result.output.replace("\n", "")
    assert json.loads((out / "generate.json").read_text()) == record
    (tmp_path / "materials.toml").write_text(ROOM_MAP)
    edit_tum_line(tmp_path / "walk.tum", 1, 1, "2.5")
    result = runner.invoke(app, options)
    assert result.exit_code == 2 and "walk.tum (sha256 " in result.output


def test_more_trajectories_and_pose_files_continue_a_finished_folder(tmp_path):
    """README: more trajectories are fine, with --trajectories alone or with a pose file each (the
    second --poses file was refused as "other settings"); other settings still are refused."""
    first, second = static_pose_file(tmp_path / "a.tum", n=2), static_pose_file(tmp_path / "b.tum", n=2)
    out = tmp_path / "ds"
    base = ["generate", "--out", str(out), "--preset", "single_room", *TINY[2:]]
    assert runner.invoke(app, [*base, "--trajectories", "1", "--poses", str(first)]).exit_code == 0
    result = runner.invoke(app, [*base, "--trajectories", "2", "--poses", str(first), "--poses", str(second)])
    assert result.exit_code == 0, result.output
    assert "radarsim: 2 frame pairs to generate (1 trajectory)" in result.output  # 900 is kept, 901 made
    assert RadarHDDataset.open(out).trajectories == ["900", "901"]
    record = json.loads((out / "generate.json").read_text())
    assert record["trajectories"] == 2 and record["poses"] == [str(first), str(second)]
    assert set(record["input_sha256"]) == {str(first), str(second)}
    assert runner.invoke(app, [*base, "--trajectories", "1", "--poses", str(first)]).exit_code == 0  # fewer: done
    assert json.loads((out / "generate.json").read_text())["poses"] == [str(first), str(second)]
    result = runner.invoke(app, [*base, "--trajectories", "2", "--poses", str(second), "--poses", str(first)])
    assert result.exit_code == 2 and "generated with other settings (poses" in result.output
    walks = tmp_path / "walks"
    assert runner.invoke(app, [*base, "--out", str(walks), "--trajectories", "1"]).exit_code == 0
    result = runner.invoke(app, [*base, "--out", str(walks), "--trajectories", "2"])
    assert result.exit_code == 0 and RadarHDDataset.open(walks).trajectories == ["900", "901"]
    result = runner.invoke(app, [*base, "--out", str(walks), "--trajectories", "3", "--seed", "1"])
    assert result.exit_code == 2 and "generated with other settings (seed 0 → 1)" in result.output


def test_comment_only_pose_file_and_bad_frame_periods_say_so_in_one_line(tmp_path):
    comments = tmp_path / "comments.tum"
    comments.write_text("# t x y z qx qy qz qw\n# nothing yet\n")
    out = tmp_path / "ds"
    result = runner.invoke(app, ["generate", "--out", str(out), "--preset", "single_room", "--poses", str(comments),
                                 *TINY])
    assert result.exit_code == 2 and "TUM lines need" not in result.output
    assert result.output.strip() == (f"radarsim: {comments}: no poses (the file holds only comments or blank lines); "
                                     "give one line of t x y z qx qy qz qw per pose")
    (tmp_path / "negative.cfg").write_text(RadarConfig().to_ti_cfg().replace(" 50 1 0\n", " -50 1 0\n"))
    for options, message in [
            (["--set", "radar.frame_period_s=-0.05"],
             "--set radar.frame_period_s=-0.05: frame_period_s must be greater than 0"),
            (["--randomise", "radar.frame_period_s=-1:0.05"],
             "--randomise radar.frame_period_s=-1:0.05 (trajectory 900 drew -0.554645): frame_period_s must be "
             "greater than 0"),
            (["--cfg", str(tmp_path / "negative.cfg")],
             f"{tmp_path / 'negative.cfg'}: frame_period_s must be greater than 0, got -0.05")]:
        result = runner.invoke(app, ["generate", "--out", str(out), "--preset", "single_room", *options, *TINY])
        assert result.exit_code == 2 and result.output.strip() == f"radarsim: {message}", result.output
    assert not out.exists()


def test_a_folder_recorded_with_the_old_boolean_write_bin_continues(tmp_path):
    """generate.json written before --write-bin took off / first / full says true or false: a rerun
    with the same settings continues, and another capture mode is still other settings."""
    out = tmp_path / "ds"
    base = ["generate", "--out", str(out), "--preset", "single_room", *TINY]
    assert runner.invoke(app, [*base, "--trajectories", "1"]).exit_code == 0
    record = json.loads((out / "generate.json").read_text())
    assert record["write_bin"] == "off"
    (out / "generate.json").write_text(json.dumps({**record, "write_bin": False}))
    result = runner.invoke(app, [*base, "--trajectories", "2"])
    assert result.exit_code == 0, result.output
    assert json.loads((out / "generate.json").read_text())["write_bin"] == "off"  # recorded anew
    result = runner.invoke(app, [*base, "--trajectories", "3", "--write-bin"])
    assert result.exit_code == 2 and "generated with other settings (write_bin 'off' → 'first')" in result.output
