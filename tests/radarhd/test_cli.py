import json

import numpy as np
from typer.testing import CliRunner

from radarhd.cli import app
from radarhd.data import RadarHDDataset, prediction_filename, write_png

runner = CliRunner()


def test_eval_of_a_perfect_prediction_is_zero(tiny_dataset, tmp_path):
    ds = RadarHDDataset.open(tiny_dataset)
    for traj in ds.trajectories:
        for frame in ds.frames[traj][40:]:
            write_png(tmp_path / "pred" / prediction_filename(1, traj, frame),
                      np.where(ds.lidar(traj, frame) > 0, 255, 0).astype(np.uint8))
    result = runner.invoke(app, ["eval", "--data", str(tiny_dataset), "--pred", f"perfect={tmp_path / 'pred'}",
                                 "--thresholds", "3", "--json", str(tmp_path / "r.json"), "--workers", "1"])
    assert result.exit_code == 0, result.output
    report = json.loads((tmp_path / "r.json").read_text())
    assert report["methods"]["perfect"]["chamfer_median_m"] == 0.0
    assert report["methods"]["perfect"]["frames"] == 8
    assert report["methods"]["cfar_3dB"]["frames"] == 8
    assert (tmp_path / "r_frames.csv").exists() and (tmp_path / "r_cdf.png").exists()


def test_bad_input_exits_with_a_reason(tiny_dataset, tmp_path):
    (tiny_dataset / "lidar" / "L_7_3.png").unlink()
    result = runner.invoke(app, ["eval", "--data", str(tiny_dataset), "--thresholds", "2"])
    assert result.exit_code == 2
    assert "R_7_3.png: no matching lidar frame" in result.output
    result = runner.invoke(app, ["cfar", "--data", str(tiny_dataset), "--thresholds", "x..y"])
    assert result.exit_code == 2


def test_train_refuses_unknown_trajectories(tiny_dataset, tmp_path):
    result = runner.invoke(app, ["train", "--data", str(tiny_dataset), "--trajs", "99", "--out", str(tmp_path / "r")])
    assert result.exit_code == 2 and "--trajs: trajectories not in" in result.output


def test_train_runs_both_stages_from_the_command_line(tiny_dataset, tmp_path):
    from tests.conftest import write_tiny_dataset

    write_tiny_dataset(tmp_path / "syn", {"900": 30}, seed=3)
    out = tmp_path / "s2r"
    result = runner.invoke(app, ["train", "--data", str(tiny_dataset), "--trajs", "7", "--model", "tiny",
                                 "--history", "4", "--width", "4", "--head-width", "4", "--batch-size", "2",
                                 "--max-samples", "2", "--pretrain-data", str(tmp_path / "syn"),
                                 "--pretrain-samples", "2", "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert json.loads((out / "pretrain" / "summary.json").read_text())["samples_seen"] == 2
    assert json.loads((out / "config.json").read_text())["init_from"]["checkpoint"] == str(out / "pretrain" / "last.pt")
