import json

import numpy as np
from typer.testing import CliRunner

from radarapps.hd_cli import app
from radarcore.data import RadarHDDataset, prediction_filename, write_png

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


# --- config files: --config FILE, command-line options override it ------------------------------


def test_train_reads_a_toml_config_and_the_command_line_overrides_it(tiny_dataset, tmp_path):
    out = tmp_path / "run"
    config = tmp_path / "train.toml"
    config.write_text(f'data = ["{tiny_dataset}"]\ntrajectories = ["7"]\nmodel = "tiny"\nhistory = 4\nwidth = 4\n'
                      f'head_width = 4\nbatch_size = 2\nmax_samples = 6\nlr = 0.002\nout = "{out}"\n')
    result = runner.invoke(app, ["train", "--config", str(config), "--max-samples", "2"])
    assert result.exit_code == 0, result.output
    saved = json.loads((out / "config.json").read_text())["train"]
    assert saved["max_samples"] == 2  # the command line wins
    assert saved["lr"] == 0.002 and saved["trajectories"] == ["7"] and saved["batch_size"] == 2  # from the file
    assert saved["epochs"] == 120 and saved["val_every"] == 5  # neither: TrainConfig's defaults
    assert json.loads((out / "summary.json").read_text())["samples_seen"] == 2


def test_a_config_file_with_an_unknown_key_is_one_clear_error(tiny_dataset, tmp_path):
    config = tmp_path / "train.toml"
    config.write_text(f'data = ["{tiny_dataset}"]\nlearning_rate = 0.1\n')
    result = runner.invoke(app, ["train", "--config", str(config), "--out", str(tmp_path / "r")])
    assert result.exit_code == 2
    assert f"radarhd: --config {config}: unknown key 'learning_rate'; TrainConfig has data," in result.output
    assert not (tmp_path / "r").exists()
    config.write_text("max_samples = 0\n")  # a bad value names the field and the file
    result = runner.invoke(app, ["train", "--config", str(config), "--data", str(tiny_dataset)])
    assert result.exit_code == 2 and f"invalid training options (--config {config}" in result.output
    assert "max_samples" in result.output


def test_train_without_a_config_takes_trainconfig_defaults(tiny_dataset, tmp_path, monkeypatch):
    seen = {}

    def fake_train(config, resume=False, progress=True):
        seen["config"] = config
        return {}

    monkeypatch.setattr("radarhd.train.train", fake_train)
    result = runner.invoke(app, ["train", "--data", str(tiny_dataset), "--no-amp", "--trajs", "7"])
    assert result.exit_code == 0, result.output
    from radarhd.train import TrainConfig

    expected = TrainConfig(data=[str(tiny_dataset)], amp=False, trajectories=["7"])
    assert seen["config"] == expected
