import tarfile
from pathlib import Path

import numpy as np
import pytest

from radarcore.data import (
    DatasetError,
    HistorySamples,
    Predictions,
    RadarHDDataset,
    history_stack,
    prediction_filename,
    split_trajectories,
    write_png,
)
from tests.conftest import write_tiny_dataset


def test_history_stacking_order_and_boundaries(tiny_dataset):
    ds = RadarHDDataset.open(tiny_dataset)
    assert ds.trajectories == ["7", "12"]  # numeric order
    samples = HistorySamples(ds, history=40)
    # frames 40..44 of "7" and 40..42 of "12": the first 40 frames of each have no sample
    assert samples.index == [("7", f) for f in range(40, 45)] + [("12", f) for f in range(40, 43)]
    x, y = samples[0]
    assert x.shape == (41, 256, 64) and x.dtype == np.float32
    assert np.allclose(x[:, 0, 0] * 255, np.arange(0, 41))  # oldest first, ends at frame 40
    x, _ = samples[5]  # first sample of trajectory "12": pixels 100 + i, never frames of "7"
    assert np.allclose(x[:, 0, 0] * 255, 100 + np.arange(0, 41))
    assert y.shape == (1, 256, 512) and set(np.unique(y)) <= {0.0, 1.0}
    lidar = ds.lidar("12", 42)
    assert np.array_equal(samples[7][1][0], (lidar > 0).astype(np.float32))


def test_history_stack_rejects_early_frames():
    with pytest.raises(IndexError):
        history_stack(np.zeros((50, 256, 64), np.uint8), 39)


def test_frames_sort_numerically(tmp_path):
    write_tiny_dataset(tmp_path / "d", {"3": 101})
    ds = RadarHDDataset.open(tmp_path / "d")
    assert ds.frames["3"][99:101] == [99, 100]
    assert ds.radar("3", 100)[0, 0] == 100


def _tar(folder: Path, traj: str, out: Path) -> Path:
    with tarfile.open(out, "w:gz") as archive:
        for kind, prefix in (("radar", "R"), ("lidar", "L")):
            for png in sorted((folder / kind).glob(f"{prefix}_{traj}_*.png")):
                archive.add(png, arcname=f"{kind}/{png.name}")
    return out


def test_tars_read_like_folders(tiny_dataset, tmp_path):
    tars = tmp_path / "tars"
    tars.mkdir()
    for traj in ("7", "12"):
        _tar(tiny_dataset, traj, tars / f"{traj}.tar.gz")
    a, b = RadarHDDataset.open(tiny_dataset), RadarHDDataset.open(tars)
    assert a.frames == b.frames
    for traj, frame in (("7", 0), ("12", 42)):
        assert np.array_equal(a.lidar(traj, frame), b.lidar(traj, frame))
        assert np.array_equal(a.radar(traj, frame), b.radar(traj, frame))
    single = RadarHDDataset.open(tars / "12.tar.gz")
    assert single.trajectories == ["12"]


def test_missing_partner_names_the_file(tiny_dataset):
    (tiny_dataset / "lidar" / "L_7_3.png").unlink()
    with pytest.raises(DatasetError, match=r"R_7_3\.png: no matching lidar frame L_7_3\.png"):
        RadarHDDataset.open(tiny_dataset)


def test_gap_names_the_frame(tiny_dataset):
    (tiny_dataset / "lidar" / "L_7_3.png").unlink()
    (tiny_dataset / "radar" / "R_7_3.png").unlink()
    with pytest.raises(DatasetError, match=r"R_7_3\.png is missing"):
        RadarHDDataset.open(tiny_dataset)


def test_corrupt_and_wrong_size_files_are_named(tiny_dataset):
    (tiny_dataset / "radar" / "R_7_5.png").write_bytes(b"not a png")
    write_png(tiny_dataset / "lidar" / "L_12_2.png", np.zeros((256, 64), np.uint8))
    ds = RadarHDDataset.open(tiny_dataset)
    with pytest.raises(DatasetError, match=r"R_7_5\.png: not a readable PNG"):
        ds.radar("7", 5)
    with pytest.raises(DatasetError, match=r"L_12_2\.png: image is 256×64 .* expected 256×512"):
        ds.lidar("12", 2)


def test_missing_root_and_empty_folder(tmp_path):
    with pytest.raises(DatasetError, match="no such file"):
        RadarHDDataset.open(tmp_path / "nope")
    (tmp_path / "split" / "train").mkdir(parents=True)
    with pytest.raises(DatasetError, match="sub-folders train: pass one of them"):
        RadarHDDataset.open(tmp_path / "split")


def test_corrupt_tar_is_named(tmp_path):
    bad = tmp_path / "9.tar.gz"
    bad.write_bytes(b"\x1f\x8b garbage")
    with pytest.raises(DatasetError, match=r"9\.tar\.gz: corrupt"):
        RadarHDDataset.open(bad)


def test_unknown_trajectory_is_an_error(tiny_dataset):
    with pytest.raises(DatasetError, match="not found.*: 99"):
        RadarHDDataset.open(tiny_dataset, trajectories=["7", "99"])


def test_split_holds_out_whole_trajectories():
    trajs = [str(t) for t in range(10)]
    train, val = split_trajectories(trajs, val_count=3, seed=0)
    assert len(val) == 3 and not set(train) & set(val) and sorted(train + val, key=int) == trajs
    assert split_trajectories(trajs, val_count=3, seed=0) == (train, val)  # seeded
    assert split_trajectories(trajs, ["4"]) == ([t for t in trajs if t != "4"], ["4"])
    with pytest.raises(DatasetError):
        split_trajectories(trajs, ["42"])


def test_predictions_naming_and_epochs(tmp_path):
    assert prediction_filename(7, "117", 40) == "007_117_40_pred.png"
    for epoch in (5, 120):
        write_png(tmp_path / prediction_filename(epoch, "1", 41), np.full((256, 512), epoch, np.uint8))
    with pytest.raises(DatasetError, match="several epochs"):
        Predictions.open(tmp_path)
    preds = Predictions.open(tmp_path, epoch=120)
    assert ("1", 41) in preds and preds.image("1", 41)[0, 0] == 120
    with pytest.raises(DatasetError, match="no prediction for trajectory 1 frame 40"):
        preds.image("1", 40)
