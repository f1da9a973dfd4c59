import json

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from radarcore.data import Predictions, RadarHDDataset
from radarhd.losses import dice_loss, radarhd_loss
from radarhd.predict import predict_dataset, probabilities_to_image
from radarhd.train import TrainConfig, load_checkpoint, model_from_checkpoint, train

LOSS_TOL = 1e-6
TINY = dict(model="tiny", history=4, width=4, head_width=4)


def test_loss_matches_the_formula(np_rng):
    logits = torch.from_numpy(np_rng.normal(size=(2, 1, 8, 16))).float()
    labels = torch.from_numpy(np_rng.random((2, 1, 8, 16)) > 0.7).float()
    p = torch.sigmoid(logits)
    bce = F.binary_cross_entropy(p, labels)
    dice = 1 - (2 * (p * labels).sum() + 1e-6) / (p.sum() + labels.sum() + 1e-6)
    assert float(dice_loss(p, labels)) == pytest.approx(float(dice), abs=LOSS_TOL)
    assert float(radarhd_loss(logits, labels)) == pytest.approx(float(0.9 * bce + 0.1 * dice), abs=LOSS_TOL)


def _config(data, out, **kw):
    return TrainConfig(data=[str(data)], out=str(out), batch_size=2, val_trajectories=["12"], val_every=1,
                       **{**TINY, **kw})


def test_train_checkpoint_resume_and_init(tiny_dataset, tmp_path):
    out = tmp_path / "run"
    summary = train(_config(tiny_dataset, out, max_samples=4), progress=False)
    assert summary["samples_seen"] == 4 and summary["stop_reason"] == "max_samples"
    ckpt = torch.load(out / "last.pt", weights_only=True)  # plain tensors and values only
    assert {"model", "optimizer", "model_config", "train_config", "epoch", "samples_seen"} <= set(ckpt)
    assert ckpt["model_config"]["width"] == 4
    assert (out / "best.pt").exists() and (out / "loss.csv").read_text().startswith("step,epoch")
    config = json.loads((out / "config.json").read_text())
    assert config["val_trajectories"] == ["12"] and config["train_trajectories"] == ["7"]

    with pytest.raises(FileExistsError, match="--resume"):
        train(_config(tiny_dataset, out, max_samples=8), progress=False)
    resumed = train(_config(tiny_dataset, out, max_samples=8), resume=True, progress=False)
    assert resumed["samples_seen"] == 8
    assert load_checkpoint(out / "last.pt")["step"] == 4

    # one whole epoch of trajectory "7" (41 samples at history 4) finishes cleanly
    full = train(_config(tiny_dataset, tmp_path / "epoch", epochs=1, every=8), progress=False)
    assert full["epochs_completed"] == 1 and full["samples_seen"] == 6

    fine = train(_config(tiny_dataset, tmp_path / "fine", max_samples=2, init=str(out / "last.pt")), progress=False)
    assert fine["samples_seen"] == 2
    with pytest.raises(ValueError, match="differs"):
        train(_config(tiny_dataset, tmp_path / "bad", max_samples=2, width=6, init=str(out / "last.pt")),
              progress=False)


def test_training_learns_a_learnable_mapping(tmp_path):
    """Lidar occupancy at the radar's bright row: a tiny net learns it, and the loss of the
    third epoch is well below that of the first."""
    from radarcore.data import write_png

    root = tmp_path / "rows"
    for traj in ("7", "12"):
        for i in range(30):
            row = (20 + 7 * i + int(traj)) % 256
            radar, lidar = np.zeros((256, 64), np.uint8), np.zeros((256, 512), np.uint8)
            radar[row], lidar[row] = 255, 255
            write_png(root / "radar" / f"R_{traj}_{i}.png", radar)
            write_png(root / "lidar" / f"L_{traj}_{i}.png", lidar)
    out = tmp_path / "fit"
    train(_config(root, out, epochs=3, lr=1e-2), progress=False)
    rows = [r.split(",") for r in (out / "loss.csv").read_text().splitlines()[1:]]
    epoch_means = [float(r[3]) for r in rows if r[4] != ""]  # end-of-epoch rows carry a val loss
    assert len(epoch_means) == 3
    assert epoch_means[2] < 0.8 * epoch_means[0]


def test_predict_writes_the_original_naming(tiny_dataset, tmp_path):
    train(_config(tiny_dataset, tmp_path / "run", max_samples=2), progress=False)
    checkpoint = load_checkpoint(tmp_path / "run" / "last.pt")
    model = model_from_checkpoint(checkpoint)
    ds = RadarHDDataset.open(tiny_dataset)
    paths = predict_dataset(model, ds, tmp_path / "pred", epoch=3, every=10)
    names = sorted(p.name for p in paths)
    assert names == sorted(["003_7_4_pred.png", "003_7_14_pred.png", "003_7_24_pred.png", "003_7_34_pred.png",
                            "003_7_44_pred.png", "003_12_4_pred.png", "003_12_14_pred.png", "003_12_24_pred.png",
                            "003_12_34_pred.png"])
    preds = Predictions.open(tmp_path / "pred")
    with torch.no_grad():
        from radarcore.data import HistorySamples

        x = torch.from_numpy(HistorySamples(ds, ["7"], 4).input(10))[None]
        expected = probabilities_to_image(torch.sigmoid(model.eval()(x))[0, 0].numpy())
    assert np.array_equal(preds.image("7", 14), expected)


def test_probabilities_truncate():
    assert probabilities_to_image(np.array([0.0, 0.5, 0.999, 1.0])).tolist() == [0, 127, 254, 255]


def test_distributed_training_with_torchrun(tiny_dataset, tmp_path):
    """Two processes (gloo on the CPU): both ranks train, rank 0 writes the run."""
    import subprocess
    import sys
    from pathlib import Path

    torchrun = Path(sys.executable).with_name("torchrun")
    out = tmp_path / "ddp"
    cmd = [str(torchrun), "--nproc_per_node", "2", "-m", "radarapps.hd_cli", "train", "--data", str(tiny_dataset),
           "--model", "tiny", "--history", "4", "--width", "4", "--head-width", "4", "--val-trajs", "12",
           "--max-samples", "8", "--batch-size", "2", "--out", str(out)]
    result = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-2000:]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["world_size"] == 2 and summary["samples_seen"] == 8 and summary["steps"] == 2
    assert result.stdout.count('"world_size"') == 1
