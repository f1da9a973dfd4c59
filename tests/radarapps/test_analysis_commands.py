"""The analysis commands (``radarsim realism-table`` … ``radarhd model-family``): every one's help
names its units, and each runs on small inputs whose answer is known (a planted return, a stretched
profile, a lobe of known width, twins whose agreement is set by hand)."""

from __future__ import annotations

import csv
import json
import tarfile

import numpy as np
import pytest
from typer.testing import CliRunner

from radarapps.analysis.agreement import AGREEMENT_KEYS
from radarapps.experiments.twin import COMPARISONS, default_calibration_point
from radarapps.hd_cli import app as radarhd_app
from radarapps.sim_cli import app as radarsim_app
from radarcore.data import write_png
from radarcore.geometry import RANGE_GRID_M
from radarcore.layout import LIDAR_DIR, RADAR_DIR, frame_path
from tests.conftest import write_tiny_dataset

runner = CliRunner()

#: command → (program, units its help names)
COMMANDS = {
    "realism-table": (radarsim_app, ("[px]", "[columns]", "[m]", "[dB]", "[deg]")),
    "realism-sweep": (radarsim_app, ("[m]", "[deg]")),
    "strong-returns": (radarsim_app, ("[m]",)),
    "peak-sources": (radarsim_app, ("[m]",)),
    "azimuth-beam": (radarsim_app, ("[columns]", "[dB]", "[deg]")),
    "radar-beyond-lidar": (radarsim_app, ("[m]",)),
    "loop-drift": (radarsim_app, ("[m]", "[deg]")),
    "twin-knob-scan": (radarsim_app, ("[m]", "[dB]", "[deg]")),
    "twin-report": (radarsim_app, ("[m]",)),
    "model-family": (radarhd_app, ("[samples/s]", "[samples]", "[min]", "[m]")),
}


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_every_analysis_command_explains_its_units(command):
    app, units = COMMANDS[command]
    result = runner.invoke(app, [command, "--help"])
    assert result.exit_code == 0, result.output
    missing = [u for u in units if u not in result.output]
    assert missing == [], f"{command} --help does not name {missing}"


def _write_frames(root, traj: str, radars, lidars) -> None:
    for i, (radar, lidar) in enumerate(zip(radars, lidars, strict=True)):
        write_png(frame_path(root, RADAR_DIR, traj, i), radar.astype(np.uint8))
        write_png(frame_path(root, LIDAR_DIR, traj, i), lidar.astype(np.uint8))


def _scattered(root, trajs, n: int, seed: int) -> None:
    """Frames with speckle, a few blobs and a streak row, and a wall arc in the lidar: every statistic
    of the realism table has something to measure."""
    rng = np.random.default_rng(seed)
    for traj in trajs:
        radars, lidars = [], []
        for i in range(n):
            radar = (rng.random((256, 64)) > 0.97) * rng.integers(1, 120, (256, 64))
            for _ in range(3):
                r, c = rng.integers(20, 230), rng.integers(14, 50)
                radar[r:r + 4, c - 2:c + 3] = rng.integers(150, 256)
            radar[rng.integers(10, 240), 8:40] = 90
            lidar = np.zeros((256, 512))
            columns = np.arange(100, 412)
            lidar[np.clip(rng.integers(40, 150) + (10 * np.sin(columns / 40 + i)).astype(int), 0, 255), columns] = 255
            radars.append(radar)
            lidars.append(lidar)
        _write_frames(root, traj, radars, lidars)


def _as_tars(folder, out) -> None:
    """One ``<traj>.tar.gz`` per trajectory of a dataset folder, as the real training set ships."""
    out.mkdir(parents=True, exist_ok=True)
    trajs = sorted({p.stem.split("_")[1] for p in (folder / RADAR_DIR).iterdir()})
    for traj in trajs:
        with tarfile.open(out / f"{traj}.tar.gz", "w:gz") as archive:
            for sub in (RADAR_DIR, LIDAR_DIR):
                for path in sorted((folder / sub).glob(f"*_{traj}_*.png")):
                    archive.add(path, arcname=f"{sub}/{path.name}")


def test_realism_table_of_the_real_set_itself_is_at_distance_zero(tmp_path):
    _scattered(tmp_path / "real", ["112", "114"], 8, seed=0)
    _scattered(tmp_path / "test", ["117", "124"], 8, seed=1)
    _scattered(tmp_path / "sim", ["900", "901"], 8, seed=2)
    out = tmp_path / "table"
    result = runner.invoke(radarsim_app, ["realism-table", "--dataset", f"itself={tmp_path / 'real'}",
                                          "--dataset", f"sim={tmp_path / 'sim'}", "--real", str(tmp_path / "real"),
                                          "--reference", str(tmp_path / "test"), "--real-every", "1",
                                          "--no-two-sample", "--out", str(out)])
    assert result.exit_code == 0, result.output
    report = json.loads(out.with_suffix(".json").read_text())
    assert [r["name"] for r in report["rows"]] == ["itself", "sim", "real test (reference)"]
    itself = report["rows"][0]
    assert itself["realism_distance"] == pytest.approx(0.0, abs=1e-12)
    assert all(v == pytest.approx(1.0) for v in itself["ratios"].values())
    assert report["rows"][1]["realism_distance"] > 0 and itself["two_sample"] == {}
    table = out.with_suffix(".md").read_text()
    assert table.count("\n| ") == 5  # header, rule, 3 rows
    # the command as given, whatever process ran it (here pytest's)
    command = table.split("\nCommand: `")[1]
    assert command.startswith(f"radarsim realism-table --dataset itself={tmp_path / 'real'} --dataset sim=")
    assert "--no-two-sample" in command and "--classifier" not in command  # given options only
    # the dataset option's form is checked before any work
    result = runner.invoke(radarsim_app, ["realism-table", "--dataset", "no-equals-sign", "--real",
                                          str(tmp_path / "real"), "--reference", str(tmp_path / "test")])
    assert result.exit_code == 2 and "expected NAME=PATH" in result.output


def test_realism_sweep_scores_each_candidate_and_the_shipped_defaults(tmp_path):
    _scattered(tmp_path / "real", ["112", "114"], 6, seed=0)
    candidates = tmp_path / "candidates.json"
    candidates.write_text(json.dumps({"untuned": {}}))
    out = tmp_path / "sweep"
    args = ["realism-sweep", "--real", str(tmp_path / "real"), "--out", str(out), "--candidates", str(candidates),
            "--trajectories", "1", "--frames", "2", "--rays", "2000", "--real-every", "1"]
    result = runner.invoke(radarsim_app, args)
    assert result.exit_code == 0, result.output
    report = json.loads((out / "sweep.json").read_text())
    assert [c["name"] for c in report["candidates"]] == ["untuned", "shipped defaults"]
    assert report["best"] in ("untuned", "shipped defaults") and report["frames_per_candidate"] == 2
    assert f"wrote {out / 'sweep.json'}" in result.output
    again = runner.invoke(radarsim_app, args)  # resumable: the datasets are reused, the scores the same
    assert again.exit_code == 0, again.output
    assert json.loads((out / "sweep.json").read_text())["candidates"] == report["candidates"]


def test_realism_calibration_steers_on_one_half_and_reports_the_other(tmp_path):
    _scattered(tmp_path / "folder", ["112", "114", "116"], 4, seed=0)
    _as_tars(tmp_path / "folder", tmp_path / "train")
    _scattered(tmp_path / "test", ["117"], 4, seed=1)
    out = tmp_path / "cal"
    result = runner.invoke(radarsim_app, ["realism-sweep", "--optuna", "1", "--real", str(tmp_path / "train"),
                                          "--real-test", str(tmp_path / "test"), "--out", str(out),
                                          "--trajectories", "1", "--frames", "2", "--rays", "2000",
                                          "--real-every", "1"])
    assert result.exit_code == 0, result.output
    report = json.loads((out / "calibration.json").read_text())
    assert report["fit_trajectories"] == ["112.tar.gz", "116.tar.gz"]
    assert report["held_out_trajectories"] == ["114.tar.gz"] and report["trials"] == 1
    assert {"distance", "radar_nonzero_median"} <= set(report["held_out"]) and "distance" in report["test"]


def _planted_return(radar_row: int, lidar_row: int, column: int = 32) -> tuple[np.ndarray, np.ndarray]:
    """A radar frame whose one lit pixel lies in ``column`` at ``radar_row``, and a lidar frame whose
    wall in that radar column (lidar columns 8·column … 8·column + 7) lies at ``lidar_row``."""
    radar, lidar = np.zeros((256, 64)), np.zeros((256, 512))
    radar[radar_row, column] = 200
    lidar[lidar_row, 8 * column: 8 * column + 8] = 255
    return radar, lidar


def test_strong_returns_measure_a_planted_return_behind_the_wall(tmp_path):
    frames = [_planted_return(100, 80) for _ in range(4)]
    _write_frames(tmp_path / "train", "5", *zip(*frames, strict=True))
    out, picture = tmp_path / "strong.json", tmp_path / "strong.png"
    result = runner.invoke(radarsim_app, ["strong-returns", str(tmp_path / "train"), "--every", "1", "--out", str(out),
                                          "--figure", str(picture), "--picks", "train/5/0,train/5/2"])
    assert result.exit_code == 0, result.output
    row = json.loads(out.read_text())["datasets"][str(tmp_path / "train")]
    assert row["frames"] == row["strong_columns"] == 4
    assert row["strong_beyond_lidar_median_m"] == pytest.approx(RANGE_GRID_M[100] - RANGE_GRID_M[80])  # 20 rows
    assert row["first_wall_median_m"] == pytest.approx(RANGE_GRID_M[80])
    assert row["strong_at_lidar_share"] == 0.0 and row["behind_lidar_share"] == 1.0
    assert picture.stat().st_size > 0
    # output paths and picks are checked before any work
    result = runner.invoke(radarsim_app, ["strong-returns", str(tmp_path / "train"), "--out", str(tmp_path)])
    assert result.exit_code == 2 and "is a folder" in result.output
    result = runner.invoke(radarsim_app, ["strong-returns", str(tmp_path / "train"), "--out", str(out),
                                          "--figure", str(picture)])
    assert result.exit_code == 2 and "--figure needs --picks" in result.output


def test_radar_beyond_lidar_finds_the_stretch_of_a_stretched_profile(tmp_path):
    """Radar returns at 1.2× the lidar's walls' ranges (rows 72 and 120 against 60 and 100): the
    radar's range profile matches the lidar's stretched by 1.2."""
    radar, lidar = np.zeros((256, 64)), np.zeros((256, 512))
    radar[[72, 120], :] = 150
    lidar[[60, 100], :] = 255
    _write_frames(tmp_path / "ds", "3", [radar] * 3, [lidar] * 3)
    out = tmp_path / "beyond.json"
    result = runner.invoke(radarsim_app, ["radar-beyond-lidar", str(tmp_path / "ds"), "--every", "1",
                                          "--out", str(out)])
    assert result.exit_code == 0, result.output
    report = json.loads(out.read_text())
    assert report["benchmark"] == "radar_beyond_lidar" and "python" in report["environment"]
    row = report[str(tmp_path / "ds")]
    assert row["frames"] == 3 and row["best_stretch"] == 1.2
    assert row["first_wall_m_quantiles"] == [round(float(RANGE_GRID_M[60]), 2)] * 5
    assert row["radar_occupancy_m_quantiles"] == [round(float(RANGE_GRID_M[r]), 2) for r in (72, 72, 72, 120, 120)]


def test_azimuth_beam_reads_the_lobe_of_the_brightest_row(tmp_path):
    """A brightest pixel with two columns either side at 200 / 240 (above the 0.75 lobe level): a lobe
    of 5 columns; the fit picks a point of the model grid."""
    rng = np.random.default_rng(0)
    radars = []
    for _ in range(4):
        radar = rng.integers(0, 40, (256, 64))
        radar[100, 30:35] = [200, 200, 240, 200, 200]
        radars.append(radar)
    _write_frames(tmp_path / "ds", "4", radars, [np.zeros((256, 512))] * 4)
    out = tmp_path / "beam.json"
    result = runner.invoke(radarsim_app, ["azimuth-beam", str(tmp_path / "ds"), "--frames", "4",
                                          "--model-frames", "2", "--out", str(out)])
    assert result.exit_code == 0, result.output
    entry = json.loads(out.read_text())["trajectories"]["4"]
    assert entry["frames"] == 4 and entry["lobe_columns_median"] == 5.0
    assert entry["profile"][12] == 1.0 and entry["profile"][10] == pytest.approx(200 / 240, abs=1e-3)
    assert entry["best"]["tx2_gain_db"] in (0.0, -6.0, -14.0, -20.0, -40.0)


def test_peak_sources_retrace_a_generated_dataset(tmp_path):
    from radarsim.dataset.config import GenerateConfig
    from radarsim.dataset.generate import generate

    generate(GenerateConfig(out=str(tmp_path / "gen"), trajectories=1, frames=2, rays=2000, workers=1),
             progress=False)
    result = runner.invoke(radarsim_app, ["peak-sources", str(tmp_path / "gen"), "--every", "1"])
    assert result.exit_code == 0, result.output
    near, far = result.output.strip().splitlines()
    assert near.startswith("peak within 1.5 m") and far.startswith("peak beyond 1.5 m")
    counted = sum(int(line.split(", ")[1].split()[0]) for line in (near, far))
    assert counted == 2  # both frames' peaks are made by traced paths
    # a folder that generate did not write: one line, exit 2
    write_tiny_dataset(tmp_path / "tiny", {"1": 2})
    result = runner.invoke(radarsim_app, ["peak-sources", str(tmp_path / "tiny")])
    assert result.exit_code == 2 and "no generate.json" in result.output


def test_loop_drift_of_a_returning_walk_is_measured(tmp_path):
    pytest.importorskip("kiss_icp")
    from tests.radarapps.experiments.test_twin import write_capture

    write_capture(tmp_path / "real" / "train")
    out = tmp_path / "loop"
    result = runner.invoke(radarsim_app, ["loop-drift", "--real", str(tmp_path / "real"), "--splits", "train",
                                          "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert "drift measured on 1 of 1 walks" in result.output
    [row] = json.loads(out.with_suffix(".json").read_text())["rows"]
    assert row["split"] == "train" and row["trajectory"] == "7" and row["frames"] == 100
    assert row["returns"] and row["drift_m"] is not None and row["drift_m"] < 0.2
    assert "| train | 7 | 100 | returns" in out.with_suffix(".md").read_text()


def test_twin_knob_scan_shifts_the_twins_by_the_range_bias(tmp_path):
    """radar.range_bias_m moves every return 0.2 m further: the twins' brightest pixel moves with it."""
    pytest.importorskip("kiss_icp")
    pytest.importorskip("skimage")
    from tests.radarapps.experiments.test_twin import write_capture

    write_capture(tmp_path / "capture")
    out = tmp_path / "scan"
    result = runner.invoke(radarsim_app, ["twin-knob-scan", str(tmp_path / "capture"), "--trajs", "7",
                                          "--knob", "radar.range_bias_m", "--values", "0,0.2", "--frames", "2",
                                          "--stride", "40", "--set", "office.diffuse_scale=0.5",
                                          "--floorplan", "frame_post_m=0.06", "--out", str(out)])
    assert result.exit_code == 0, result.output
    scan = json.loads((out / "scan.json").read_text())
    assert scan["knob"] == "radar.range_bias_m" and scan["base"]["office.diffuse_scale"] == 0.5
    assert set(scan["results"]) == {"0.0", "0.2"}
    assert (out / "radar.range_bias_m=0.2" / "dataset" / "7").is_dir()
    peak = {v: scan["results"][v]["strongest_return_median"]["twin"]["peak_range_m"] for v in ("0.0", "0.2")}
    assert peak["0.2"] - peak["0.0"] == pytest.approx(0.2, abs=0.1)
    result = runner.invoke(radarsim_app, ["twin-knob-scan", str(tmp_path / "capture"), "--trajs", "7",
                                          "--knob", "radar.range_bias_m", "--values", "0,x", "--out", str(out)])
    assert result.exit_code == 2 and "--values '0,x'" in result.output


def _twin_folder(folder, trajs, twin_m: float, other_m: float, seed: int) -> None:
    """What ``radarsim twin`` leaves for the report: per-frame agreement rows (CFAR distances near
    ``twin_m`` for the twin, ``other_m`` for the other pose) and each trajectory's record."""
    rng = np.random.default_rng(seed)
    rows = []
    for traj in trajs:
        for j, frame in enumerate(range(0, 200, 20)):
            row = {"trajectory": traj, "twin_frame": j, "real_frame": frame}
            for name, level in zip(COMPARISONS, (twin_m, other_m, 0.2), strict=True):
                for key in AGREEMENT_KEYS:
                    row[f"{name}.{key}"] = level * (2 if key == "mhd_m" else 1) + 0.01 * rng.standard_normal()
            row["lidar_chamfer_m"], row["lidar_mhd_m"] = 0.05, 0.1
            rows.append(row)
        (folder / "twin").mkdir(parents=True, exist_ok=True)
        loop = {"returns": True, "gap_m": 0.1, "turned_deg": 2.0, "revisit_frames": [0, 99], "drift_walked_m": 10.0,
                "drift_m": 0.05, "drift_deg": 1.0, "residual_m": 0.02}
        (folder / "twin" / f"{traj}.json").write_text(json.dumps(
            {"trajectory": traj, "path_length_m": 10.4, "loop": loop, "walls": 5, "furniture": 3, "obstacles": 2,
             "explained_share": 0.97}))
    with (folder / "agreement_frames.csv").open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)


def _calibration(folder, best: dict) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    spread = {k: ([v, v] if isinstance(v, float) else [str(v)]) for k, v in best.items()}
    (folder / "calibration.json").write_text(json.dumps(
        {"fit_trajectories": ["112"], "best": best, "trials": 3, "objective_is": "median CFAR Chamfer [m]",
         "best_trial": 0, "objective": 0.3, "objective_se": 0.01, "tied_trials": 1, "uncertainty": spread}))


def test_twin_report_pairs_frames_and_resolves_the_twin_over_the_wrong_pose(tmp_path):
    _twin_folder(tmp_path / "train", ["112", "126"], twin_m=0.3, other_m=0.5, seed=0)
    _twin_folder(tmp_path / "test", ["117"], twin_m=0.35, other_m=0.5, seed=1)
    _calibration(tmp_path / "cal", default_calibration_point())  # the calibration kept the defaults
    out = tmp_path / "report"
    result = runner.invoke(radarsim_app, ["twin-report", "--train-before", str(tmp_path / "train"),
                                          "--test-before", str(tmp_path / "test"), "--calibration",
                                          str(tmp_path / "cal"), "--out", str(out)])
    assert result.exit_code == 0, result.output
    report = json.loads(out.with_suffix(".json").read_text())
    assert report["kept_defaults"] and list(report["groups"]) == ["fit (training)", "held-out training", "test"]
    assert report["groups"]["held-out training"]["trajectories"] == ["126"]
    difference = report["groups"]["fit (training)"]["before_twin_over_other_pose_chamfer_m"]
    assert difference["median"] == pytest.approx(0.2, abs=0.02) and difference["resolved"]
    assert difference["frames"] == 10
    assert [r["trajectory"] for r in report["loops"]] == ["112", "126", "117"]
    text = out.with_suffix(".md").read_text()
    assert "The best is the shipped defaults" in text and "| 117 | 10.4 | 0.10 | returns" in text
    # a calibration that moved needs the twins made with it
    _calibration(tmp_path / "moved", {**default_calibration_point(), "office.roughness_scale": 9.0})
    result = runner.invoke(radarsim_app, ["twin-report", "--train-before", str(tmp_path / "train"),
                                          "--test-before", str(tmp_path / "test"), "--calibration",
                                          str(tmp_path / "moved"), "--out", str(out)])
    assert result.exit_code == 2 and "give --train-after and --test-after" in result.output


def test_model_family_candidates_parse_and_name_their_runs(tmp_path):
    from radarapps.experiments.model_family import candidate_name, parse_candidate

    assert parse_candidate("cpu") == ("cpu", {})
    assert parse_candidate("cpu:head_width=8+width=12") == ("cpu", {"head_width": 8, "width": 12})
    assert candidate_name("cpu:head_width=8+width=12") == "cpu_head_width8_width12"
    with pytest.raises(ValueError, match="expected preset"):
        parse_candidate("cpu:colour=3")
    result = runner.invoke(radarhd_app, ["model-family", "--candidates", "cpu:depth=2", "--real-train",
                                         str(tmp_path), "--real-test", str(tmp_path), "--out", str(tmp_path / "f"),
                                         "--json", str(tmp_path / "f.json")])
    assert result.exit_code == 2 and "candidate 'cpu:depth=2'" in result.output


@pytest.mark.slow
def test_model_family_trains_each_candidate_at_equal_wall_time(tmp_path):
    """Minutes on 2 cores: the throughput rounds and a spawned training run of the tiny preset."""
    write_tiny_dataset(tmp_path / "train", {"112": 45, "119": 45})
    write_tiny_dataset(tmp_path / "test", {"117": 45}, seed=1)
    out, result_json = tmp_path / "family", tmp_path / "family.json"
    result = runner.invoke(radarhd_app, ["model-family", "--candidates", "tiny", "--samples", "6", "--every", "2",
                                         "--real-train", str(tmp_path / "train"), "--real-test",
                                         str(tmp_path / "test"), "--out", str(out), "--json", str(result_json),
                                         "--workers", "1"])
    assert result.exit_code == 0, result.output
    family = json.loads(result_json.read_text())
    [entry] = family["results"]
    assert entry["candidate"] == "tiny" and entry["budget_samples"] == 6 and entry["samples_seen"] == 6
    assert family["test_frames"] == 3 and np.isfinite(entry["raw_chamfer_median_m"])
    assert (out / "throughput.json").exists() and (out / "tiny" / "pred_test_cut").is_dir()
