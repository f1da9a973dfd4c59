"""Every bad input a clear error, in radarhd: one regression test per hostile case, on tiny
synthetic datasets and tiny models."""

import io
import json
import os
import shutil
import signal
import tarfile
from pathlib import Path

import numpy as np
import pytest
import torch
from PIL import Image
from typer.testing import CliRunner

from radarapps.hd_cli import app
from radarcore.data import DatasetError, RadarHDDataset, prediction_filename, write_png
from radarhd.models import RadarHDUNet, UNetConfig, build_model
from radarhd.predict import probabilities_to_image
from radarhd.report import write_json
from radarhd.train import TrainConfig, load_checkpoint, model_from_checkpoint, save_checkpoint, train

runner = CliRunner()
TINY = dict(model="tiny", history=4, width=4, head_width=4)
_TINY_ARGS = ("--model", "tiny", "--history", "4", "--width", "4", "--head-width", "4")


def _invoke(*args: str):
    return runner.invoke(app, [str(a) for a in args])


def _one_line(output: str) -> str:
    """The CLI's error: one line (a progress bar may stand above it), no traceback."""
    lines = [line for line in output.splitlines() if line.startswith("radarhd:")]
    assert "Traceback" not in output and len(lines) == 1, output
    return lines[0]


def _perfect_predictions(dataset_root: Path, out: Path, epoch: int = 1, keys=None) -> RadarHDDataset:
    ds = RadarHDDataset.open(dataset_root)
    keys = keys if keys is not None else [(t, f) for t in ds.trajectories for f in ds.frames[t][40:]]
    for traj, frame in keys:
        write_png(out / prediction_filename(epoch, traj, frame),
                  np.where(ds.lidar(traj, frame) > 0, 255, 0).astype(np.uint8))
    return ds


# --- predict into a folder of older predictions ---------------------------------------------------


def _tiny_checkpoint(path: Path, seed: int, epoch: int, probability_cut: float | None = None) -> Path:
    torch.manual_seed(seed)
    model = build_model(TrainConfig(data=["x"], **TINY).unet())
    state = {"epoch": epoch, "batch_in_epoch": 0, "samples_seen": 0, "step": 0, "elapsed_s": 0.0,
             "best_val_loss": float("inf")}
    if probability_cut is not None:  # as radarhd train stores the cut it chose on validation
        state["probability_cut"] = probability_cut
    save_checkpoint(path, model, torch.optim.Adam(model.parameters()), TrainConfig(data=["x"], **TINY), state)
    return path


def _predict(ckpt: Path, data: Path, out: Path, *extra: str):
    return _invoke("predict", "--ckpt", ckpt, "--data", data, "--out", out, "--trajs", "7", "--device", "cpu",
                   *extra)


def test_predict_resumes_its_own_checkpoint_and_refuses_another_ones_predictions(tiny_dataset, tmp_path):
    a, b = _tiny_checkpoint(tmp_path / "a.pt", 0, 1), _tiny_checkpoint(tmp_path / "b.pt", 1, 1)  # same epoch
    out = tmp_path / "pred"
    assert _predict(a, tiny_dataset, out, "--every", "10").exit_code == 0
    assert len(list(out.glob("*_pred.png"))) == 5  # frames 4, 14, 24, 34, 44
    assert json.loads((out / "predict.json").read_text())["checkpoint"] == str(a)
    again = _predict(a, tiny_dataset, out, "--every", "10")
    assert again.exit_code == 0 and f"resuming: 5 predictions of this checkpoint already in {out} are kept" \
        in again.output
    refused = _predict(b, tiny_dataset, out, "--every", "10")
    assert refused.exit_code == 2
    assert _one_line(refused.output) == (
        f"radarhd: {out}: already holds 5 predictions (epoch 1) from another checkpoint ({a}, epoch 1); pass "
        "--overwrite to replace them (the folder then holds only this run's predictions) or choose another --out")
    (out / "predict.json").unlink()  # predictions of an unrecorded origin are refused as well
    assert "from an unrecorded checkpoint (no predict.json)" in _predict(a, tiny_dataset, out).output


def test_predict_overwrite_leaves_only_this_runs_predictions(tiny_dataset, tmp_path):
    a, b = _tiny_checkpoint(tmp_path / "a.pt", 0, 1), _tiny_checkpoint(tmp_path / "b.pt", 1, 2)
    out = tmp_path / "pred"
    assert _predict(a, tiny_dataset, out, "--every", "10").exit_code == 0
    result = _predict(b, tiny_dataset, out, "--every", "20", "--overwrite")
    assert result.exit_code == 0, result.output
    assert f"--overwrite: removed 5 earlier predictions from {out} that this run does not rewrite" in result.output
    assert sorted(p.name for p in out.glob("*_pred.png")) == ["002_7_24_pred.png", "002_7_44_pred.png",
                                                              "002_7_4_pred.png"]
    assert json.loads((out / "predict.json").read_text())["checkpoint"] == str(b)


def test_predict_refuses_to_resume_with_settings_that_change_the_files(tiny_dataset, tmp_path):
    ckpt = _tiny_checkpoint(tmp_path / "cut.pt", 0, 1, probability_cut=0.5)
    out = tmp_path / "pred"
    assert _predict(ckpt, tiny_dataset, out, "--every", "10").exit_code == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}  # 5 PNGs cut at 0.5, predict.json
    other_data = Path(shutil.copytree(tiny_dataset, tmp_path / "copy"))  # other data, the same file names
    refusals = {
        "--raw": (["--every", "10", "--raw"], "--raw (this run: raw sigmoid; the folder: probability cut 0.5)"),
        "--data": (["--every", "10"], f"--data (this run: {other_data}; the folder: {tiny_dataset})"),
        "--every": (["--every", "20"], "--every (this run: 20; the folder: 10)"),
    }
    for option, (extra, difference) in refusals.items():
        result = _predict(ckpt, other_data if option == "--data" else tiny_dataset, out, *extra)
        assert result.exit_code == 2, (option, result.output)
        assert _one_line(result.output) == (
            f"radarhd: {out}: already holds 5 predictions of this checkpoint made with other settings: "
            f"{difference}; a resume would mix the two. Choose another --out, remove {out}, or pass --overwrite "
            "to replace them")
        assert {p.name: p.read_bytes() for p in out.iterdir()} == before  # nothing rewritten, predict.json kept
    same = _predict(ckpt, tiny_dataset, out, "--every", "10")  # the same settings still resume
    assert same.exit_code == 0 and f"resuming: 5 predictions of this checkpoint already in {out} are kept" \
        in same.output
    raw = _predict(ckpt, tiny_dataset, out, "--every", "10", "--raw", "--overwrite")
    assert raw.exit_code == 0, raw.output
    assert json.loads((out / "predict.json").read_text())["run"]["probability_cut"] is None


def test_predict_resume_compares_the_precision_and_the_data_as_resolved_paths(tmp_path):
    from radarhd.predict import PredictionSource

    ckpt = _tiny_checkpoint(tmp_path / "a.pt", 0, 1)
    recorded = {"run": {"data": [str(tmp_path / "d")], "every": 1, "probability_cut": None,
                        "precision": "bf16 autocast"}}
    source = PredictionSource.of(ckpt, 1, data=[f"{tmp_path}/./d"], every=1, probability_cut=None,
                                 precision="fp32")
    assert source.differences(recorded) == ["--fp32 (this run: fp32; the folder: bf16 autocast)"]
    assert source.differences({"checkpoint": "from before the settings were recorded"}) == []


# --- output paths are checked before any work -----------------------------------------------------


@pytest.fixture
def no_scoring(monkeypatch):
    def fail(*_args, **_kwargs):
        raise AssertionError("scored frames before checking the output paths")

    monkeypatch.setattr("radarhd.evaluate.evaluate", fail)


def test_eval_json_to_a_folder_fails_before_scoring(tiny_dataset, tmp_path, no_scoring):
    folder = tmp_path / "reports"
    folder.mkdir()
    result = _invoke("eval", "--data", tiny_dataset, "--thresholds", "3", "--json", folder)
    assert result.exit_code == 2
    assert _one_line(result.output) == (f"radarhd: --json {folder}: is a folder; give a file name, "
                                        f"e.g. {folder / 'report.json'}")
    assert list(tmp_path.rglob("*.part")) == []


def test_cfar_outputs_under_a_file_fail_before_scoring(tiny_dataset, tmp_path, no_scoring):
    blocker = tmp_path / "notes.txt"
    blocker.write_text("a file, not a folder")
    result = _invoke("cfar", "--data", tiny_dataset, "--thresholds", "3", "--json", blocker / "r.json")
    assert result.exit_code == 2
    assert _one_line(result.output) == (f"radarhd: --json {blocker / 'r.json'}: cannot be created, {blocker} is "
                                        "a file; choose another path")
    result = _invoke("cfar", "--data", tiny_dataset, "--thresholds", "3", "--write-images", blocker)
    assert result.exit_code == 2
    assert _one_line(result.output) == f"radarhd: --write-images {blocker}: is a file; give a folder"


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_eval_json_in_a_read_only_folder_fails_before_scoring(tiny_dataset, tmp_path, no_scoring):
    locked = tmp_path / "locked"
    locked.mkdir(mode=0o500)
    result = _invoke("eval", "--data", tiny_dataset, "--thresholds", "3", "--json", locked / "r.json")
    assert result.exit_code == 2
    assert _one_line(result.output) == (f"radarhd: --json {locked / 'r.json'}: {locked} is not writable; "
                                        "choose another path")


def test_a_failed_json_write_leaves_no_part_file(tmp_path):
    (tmp_path / "r.json").mkdir()
    with pytest.raises(OSError):
        write_json({"a": 1}, tmp_path / "r.json")
    assert not (tmp_path / "r.json.part").exists()


def test_json_onto_a_pipe_or_through_a_symlink_is_refused_before_scoring(tiny_dataset, tmp_path, no_scoring):
    kept = tmp_path / "kept.json"
    kept.write_text("{}\n")
    pipe, to_stdout, to_file = tmp_path / "pipe.json", tmp_path / "stdout.json", tmp_path / "link.json"
    os.mkfifo(pipe)
    to_stdout.symlink_to("/proc/self/fd/1")
    to_file.symlink_to(kept)
    cases = {
        pipe: "is a named pipe, not a regular file",
        to_stdout: "is a symbolic link (to /proc/self/fd/1), which writing would replace",
        to_file: f"is a symbolic link (to {kept}), which writing would replace",
    }
    for command in ("eval", "cfar"):
        for path, problem in cases.items():
            result = _invoke(command, "--data", tiny_dataset, "--thresholds", "3", "--json", path)
            assert result.exit_code == 2, (command, path, result.output)
            assert _one_line(result.output) == (f"radarhd: --json {path}: {problem}; give the path of a regular "
                                                "file or a new one")
    assert pipe.is_fifo() and os.readlink(to_stdout) == "/proc/self/fd/1" and os.readlink(to_file) == str(kept)
    assert kept.read_text() == "{}\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["kept.json", "link.json", "pipe.json", "stdout.json",
                                                          "tiny"]


def test_files_written_beside_the_json_are_checked_as_the_json(tiny_dataset, tmp_path, no_scoring):
    (tmp_path / "r_cdf.png").symlink_to("/dev/full")
    result = _invoke("cfar", "--data", tiny_dataset, "--thresholds", "3", "--json", tmp_path / "r.json")
    assert result.exit_code == 2
    assert _one_line(result.output) == (f"radarhd: --json {tmp_path / 'r.json'}: {tmp_path / 'r_cdf.png'}, written "
                                        "beside it, is a symbolic link (to /dev/full), which writing would "
                                        "replace; remove it or choose another --json")
    assert os.readlink(tmp_path / "r_cdf.png") == "/dev/full" and not (tmp_path / "r.json").exists()


def test_a_device_node_is_not_an_output_file():
    from radarcore.errors import CommandError, check_output_file

    with pytest.raises(CommandError, match=r"^--json /dev/full: is a character device, not a regular file; give "
                                           "the path of a regular file or a new one$"):
        check_output_file(Path("/dev/full"), "--json")


@pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="needs Linux's /proc")
def test_eval_json_under_proc_and_an_examples_folder_fail_before_scoring(tiny_dataset, tmp_path, no_scoring):
    pred = tmp_path / "pred"
    _perfect_predictions(tiny_dataset, pred)
    result = _invoke("eval", "--data", tiny_dataset, "--pred", pred, "--json", "/proc/r.json")
    assert result.exit_code == 2  # root passes os.access on /proc, yet nothing can be created there
    assert _one_line(result.output) == "radarhd: --json /proc/r.json: /proc is not writable; choose another path"
    (tmp_path / "r_examples.png").mkdir()  # where the example frames picture beside r.json goes
    result = _invoke("eval", "--data", tiny_dataset, "--pred", pred, "--json", tmp_path / "r.json")
    assert result.exit_code == 2
    assert _one_line(result.output) == (f"radarhd: --json {tmp_path / 'r.json'}: {tmp_path / 'r_examples.png'}, "
                                        "written beside it, is a folder; remove it or choose another --json")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["pred", "r_examples.png", "tiny"]


@pytest.fixture
def no_training(monkeypatch):
    def fail(*_args, **_kwargs):
        raise AssertionError("trained before checking --out")

    monkeypatch.setattr("radarhd.train.train", fail)


def test_train_out_that_is_a_file_or_cannot_be_created_fails_before_any_work(tiny_dataset, tmp_path, no_training):
    blocker = tmp_path / "notes.txt"
    blocker.write_text("a file, not a folder")
    result = _invoke("train", "--data", tiny_dataset, "--out", blocker)
    assert result.exit_code == 2
    assert _one_line(result.output) == f"radarhd: --out {blocker}: is a file; give a folder"
    assert blocker.read_text() == "a file, not a folder"
    result = _invoke("train", "--data", tiny_dataset, "--out", blocker / "run")
    assert result.exit_code == 2
    assert _one_line(result.output) == (f"radarhd: --out {blocker / 'run'}: cannot be created, {blocker} is a "
                                        "file; choose another path")
    if Path("/proc/self").is_dir():  # unwritable even for root
        result = _invoke("train", "--data", tiny_dataset, "--out", "/proc/radarhd-run")
        assert result.exit_code == 2
        assert _one_line(result.output) == ("radarhd: --out /proc/radarhd-run: /proc is not writable; choose "
                                            "another path")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt", "tiny"]


def test_check_output_dir_accepts_new_folders_and_links_to_folders(tmp_path):
    from radarcore.errors import CommandError, check_output_dir

    (tmp_path / "linked").symlink_to(tmp_path, target_is_directory=True)
    for ok in (tmp_path, tmp_path / "new" / "deeper", tmp_path / "linked"):
        check_output_dir(ok)
    (tmp_path / "dangling").symlink_to(tmp_path / "gone")
    with pytest.raises(CommandError, match=rf"^--root {tmp_path / 'dangling'}: is a symbolic link \(to "
                                           rf"{tmp_path / 'gone'}\); give a folder$"):
        check_output_dir(tmp_path / "dangling", "--root")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dangling", "linked"]  # the probe left nothing


# --- SIGTERM during train, --resume ---------------------------------------------------------------


def test_sigterm_during_train_saves_last_pt_like_ctrl_c(tiny_dataset, tmp_path, monkeypatch):
    import radarhd.train

    calls = []
    real_loss = radarhd.train.radarhd_loss

    def loss_then_sigterm(*args, **kwargs):
        calls.append(1)
        if len(calls) == 2:  # during the second batch
            os.kill(os.getpid(), signal.SIGTERM)
        return real_loss(*args, **kwargs)

    def swallow(*_args):  # without train's own handler the signal is lost here, not fatal to pytest
        pass

    monkeypatch.setattr(radarhd.train, "radarhd_loss", loss_then_sigterm)
    before = signal.signal(signal.SIGTERM, swallow)
    out = tmp_path / "run"
    args = ["train", "--data", tiny_dataset, "--trajs", "7", "--model", "tiny", "--history", "4", "--width", "4",
            "--head-width", "4", "--batch-size", "2", "--out", out]
    try:
        result = _invoke(*args, "--max-samples", "20")
        assert signal.getsignal(signal.SIGTERM) is swallow  # train put the previous handler back
    finally:
        signal.signal(signal.SIGTERM, before)
    assert result.exit_code == 143, result.output
    assert (f"interrupted (SIGTERM): progress saved in {out / 'last.pt'}; continue with --resume"
            in result.output)
    checkpoint = load_checkpoint(out / "last.pt")
    assert checkpoint["step"] == 1 and checkpoint["samples_seen"] == 2
    monkeypatch.setattr(radarhd.train, "radarhd_loss", real_loss)
    resumed = _invoke(*args, "--max-samples", "4", "--resume")
    assert resumed.exit_code == 0, resumed.output
    assert load_checkpoint(out / "last.pt")["samples_seen"] == 4


def test_resume_applies_the_new_learning_rate_to_the_optimizer(tiny_dataset, tmp_path):
    config = dict(data=[str(tiny_dataset)], out=str(tmp_path / "run"), batch_size=2, trajectories=["7"], **TINY)
    train(TrainConfig(**config, max_samples=2, lr=1e-3), progress=False)
    train(TrainConfig(**config, max_samples=4, lr=5e-3, weight_decay=1e-5), resume=True, progress=False)
    groups = load_checkpoint(tmp_path / "run" / "last.pt")["optimizer"]["param_groups"]
    assert [(g["lr"], g["weight_decay"]) for g in groups] == [(5e-3, 1e-5)]
    assert json.loads((tmp_path / "run" / "config.json").read_text())["train"]["lr"] == 5e-3


def test_resume_without_data_continues_the_run_its_config_json_records(tiny_dataset, tmp_path):
    out = tmp_path / "run"
    first = _invoke("train", "--data", tiny_dataset, "--trajs", "7", "--model", "tiny", "--history", "4", "--width",
                    "4", "--head-width", "4", "--batch-size", "2", "--max-samples", "2", "--out", out)
    assert first.exit_code == 0, first.output
    resumed = _invoke("train", "--out", out, "--resume", "--max-samples", "4")
    assert resumed.exit_code == 0, resumed.output
    assert f"resuming {out}: options not given are those recorded in {out / 'config.json'}" in resumed.output
    saved = json.loads((out / "config.json").read_text())["train"]
    assert saved["data"] == [str(tiny_dataset)] and saved["model"] == "tiny" and saved["trajectories"] == ["7"]
    assert saved["max_samples"] == 4 and load_checkpoint(out / "last.pt")["samples_seen"] == 4
    missing = tmp_path / "elsewhere"
    result = _invoke("train", "--out", missing, "--resume")
    assert result.exit_code == 2
    assert _one_line(result.output) == (f"radarhd: --resume needs the run's --data: {missing / 'config.json'}, "
                                        "which records it, does not exist; check --out, or give --data and the "
                                        "run's other options again")
    assert not missing.exists()


# --- images ---------------------------------------------------------------------------------------


def _png_bytes(image: Image.Image) -> bytes:
    buffer = io.BytesIO()
    image.save(buffer, format="PNG")
    return buffer.getvalue()


def test_16_bit_pngs_are_read_as_their_8_bit_levels(tiny_dataset, tmp_path):
    levels = np.random.default_rng(0).integers(0, 256, (256, 64)).astype(np.uint16)
    for scale, name in ((256, "R_7_1.png"), (257, "R_7_2.png"), (1, "R_7_3.png")):  # shifted, stretched, as is
        (tiny_dataset / "radar" / name).write_bytes(_png_bytes(Image.fromarray(levels * scale)))
    ds = RadarHDDataset.open(tiny_dataset)
    for frame in (1, 2, 3):
        assert np.array_equal(ds.radar("7", frame), levels)
    # a perfect prediction saved as 16-bit (v << 8) scores 0 m, as its 8-bit original
    _perfect_predictions(tiny_dataset, tmp_path / "pred")
    for png in (tmp_path / "pred").glob("*.png"):
        eight = np.asarray(Image.open(png)).astype(np.uint16)
        png.write_bytes(_png_bytes(Image.fromarray(eight << 8)))
    result = _invoke("eval", "--data", tiny_dataset, "--pred", f"p={tmp_path / 'pred'}", "--json",
                     tmp_path / "r.json", "--workers", "1")
    assert result.exit_code == 0, result.output
    assert json.loads((tmp_path / "r.json").read_text())["methods"]["p"]["chamfer_mean_m"] == 0.0


def test_palette_pngs_are_read_as_gray_levels_and_colour_palettes_refused(tiny_dataset):
    levels = np.random.default_rng(1).integers(0, 256, (256, 64)).astype(np.uint8)
    gray = Image.frombytes("P", (64, 256), (255 - levels).tobytes())  # index 255 - v ...
    gray.putpalette([c for v in range(256) for c in (255 - v,) * 3])  # ... shows gray v
    (tiny_dataset / "radar" / "R_7_1.png").write_bytes(_png_bytes(gray))
    colour = Image.frombytes("P", (64, 256), levels.tobytes())
    colour.putpalette([c for v in range(256) for c in (v, 0, 255 - v)])
    (tiny_dataset / "radar" / "R_7_2.png").write_bytes(_png_bytes(colour))
    ds = RadarHDDataset.open(tiny_dataset)
    assert np.array_equal(ds.radar("7", 1), levels)
    with pytest.raises(DatasetError, match=r"R_7_2\.png: a palette PNG with colours, not gray levels; save it as "
                                           r"8-bit grayscale \(Pillow mode 'L'\)"):
        ds.radar("7", 2)


def test_truncated_plain_tar_is_an_error(tiny_dataset, tmp_path):
    whole = tmp_path / "12.tar"
    with tarfile.open(whole, "w") as archive:
        for kind in ("radar", "lidar"):
            archive.add(tiny_dataset / kind, arcname=kind)
    with tarfile.open(whole) as archive:
        cut_at = archive.getmember("lidar/L_12_20.png").offset  # a member boundary: tarfile stops silently
    data = whole.read_bytes()
    assert len(RadarHDDataset.open(whole).frames["12"]) == 43
    for cut, name in ((cut_at, "boundary.tar"), (cut_at + 100, "header.tar")):
        (tmp_path / name).write_bytes(data[:cut])
        with pytest.raises(DatasetError, match=rf"{name}: truncated tar: it stops after \S+ without the "
                                               "end-of-archive marker, so later frames are lost; re-download "
                                               "or re-create it"):
            RadarHDDataset.open(tmp_path / name)


@pytest.mark.parametrize("workers", ["1", "2"])
def test_garbage_and_wrongly_sized_pngs_in_eval_and_cfar_are_one_line(tiny_dataset, tmp_path, workers):
    _perfect_predictions(tiny_dataset, tmp_path / "pred")
    bad_pred = tmp_path / "pred" / prediction_filename(1, "12", 41)
    write_png(bad_pred, np.zeros((256, 64), np.uint8))
    result = _invoke("eval", "--data", tiny_dataset, "--pred", tmp_path / "pred", "--workers", workers)
    assert result.exit_code == 2
    assert _one_line(result.output) == (f"radarhd: {bad_pred}: image is 256×64 (rows×cols), expected 256×512")
    bad_radar = tiny_dataset / "radar" / "R_7_40.png"
    bad_radar.write_bytes(b"garbage")
    result = _invoke("cfar", "--data", tiny_dataset, "--thresholds", "3", "--every", "1", "--workers", workers)
    assert result.exit_code == 2
    assert _one_line(result.output).startswith(f"radarhd: {bad_radar}: not a readable PNG (")


def test_partial_prediction_coverage_is_reported_and_only_covered_frames_scored(tiny_dataset, tmp_path):
    keys = [("7", f) for f in range(40, 45)] + [("12", 40)]
    pred = tmp_path / "pred"
    _perfect_predictions(tiny_dataset, pred, keys=keys)
    result = _invoke("eval", "--data", tiny_dataset, "--pred", f"p={pred}", "--thresholds", "3", "--json",
                     tmp_path / "r.json", "--workers", "1")
    assert result.exit_code == 0, result.output
    output = " ".join(result.output.split())  # the terminal may wrap long lines
    assert (f"radarhd: warning: predictions 'p' ({pred}) cover 6 of the 8 selected frames (frames >= 40, every "
            "1); covered per trajectory where incomplete: 12: 1 of 3") in output
    assert "radarhd: warning: scoring only the 6 of 8 selected frames that every prediction set covers" in output
    report = json.loads((tmp_path / "r.json").read_text())
    assert report["frames"]["count"] == 6 and report["frames"]["selected"] == 8
    assert report["prediction_coverage"] == {"p": {"covered": 6, "selected": 8}}
    assert report["methods"]["p"]["frames"] == 6 and report["methods"]["cfar_3dB"]["frames"] == 6


def test_several_epochs_hint_names_an_option_eval_has(tiny_dataset, tmp_path):
    pred = tmp_path / "pred"
    _perfect_predictions(tiny_dataset, pred, epoch=1)
    write_png(pred / prediction_filename(2, "7", 40), np.zeros((256, 512), np.uint8))
    result = _invoke("eval", "--data", tiny_dataset, "--pred", pred, "--workers", "1")
    assert result.exit_code == 2
    assert _one_line(result.output) == (f"radarhd: {pred}: predictions of several epochs (1, 2); choose one "
                                        "(radarhd eval --epoch N) or keep one epoch per folder")
    result = _invoke("eval", "--data", tiny_dataset, "--pred", pred, "--epoch", "1", "--json", tmp_path / "r.json",
                     "--workers", "1")
    assert result.exit_code == 0, result.output
    report = json.loads((tmp_path / "r.json").read_text())
    assert report["prediction_epochs"] == {"pred": 1} and report["methods"]["pred"]["chamfer_mean_m"] == 0.0


def test_symlinked_radar_and_lidar_folders_are_followed(tiny_dataset, tmp_path):
    linked = tmp_path / "linked"
    linked.mkdir()
    for kind in ("radar", "lidar"):
        (linked / kind).symlink_to(tiny_dataset / kind, target_is_directory=True)
    (linked / "loop").symlink_to(linked, target_is_directory=True)  # a cycle is walked once
    a, b = RadarHDDataset.open(tiny_dataset), RadarHDDataset.open(linked)
    assert b.frames == a.frames
    assert np.array_equal(b.lidar("12", 42), a.lidar("12", 42))


# --- the original <epoch>.pt_gen checkpoints ------------------------------------------------------


def _original_layout(model: RadarHDUNet) -> dict:
    """The original's state_dict: the output layer inside an OutConv wrapper (conventions §9)."""
    return {("outc.conv." + k.split(".", 1)[1] if k.startswith("outc.") else k): v
            for k, v in model.state_dict().items()}


def test_original_pt_gen_checkpoint_loads_and_predicts_unchanged(tiny_dataset, tmp_path):
    torch.manual_seed(0)
    ours = RadarHDUNet(UNetConfig(history=4, width=4)).eval()  # UNet1's architecture, narrow
    with torch.no_grad():
        for module in ours.modules():  # non-trivial BatchNorm statistics
            if isinstance(module, torch.nn.BatchNorm2d):
                module.running_mean.uniform_(-0.1, 0.1)
                module.running_var.uniform_(0.5, 1.5)
    ckpt = tmp_path / "120.pt_gen"
    torch.save({"state_dict": _original_layout(ours),
                "optimizer_state_dict": torch.optim.Adam(ours.parameters(), lr=1e-4).state_dict()}, ckpt)
    checkpoint = load_checkpoint(ckpt)
    loaded = model_from_checkpoint(checkpoint).eval()
    assert checkpoint["epoch"] == 120 and loaded.config == ours.config
    x = torch.from_numpy(np.random.default_rng(0).random((2, 5, 256, 64), dtype=np.float32))
    with torch.no_grad():
        assert torch.equal(loaded(x), ours(x))

    out = tmp_path / "pred"
    result = _invoke("predict", "--ckpt", ckpt, "--data", tiny_dataset, "--out", out, "--trajs", "7", "--every",
                     "20", "--device", "cpu", "--fp32")  # fp32 throughout: bit-exact with the original's maths
    assert result.exit_code == 0, result.output
    assert sorted(p.name for p in out.glob("*.png")) == ["120_7_24_pred.png", "120_7_44_pred.png",
                                                         "120_7_4_pred.png"]
    from radarcore.data import HistorySamples

    stack = torch.from_numpy(HistorySamples(RadarHDDataset.open(tiny_dataset), ["7"], 4).input(20))[None]
    with torch.no_grad():
        expected = probabilities_to_image(torch.sigmoid(ours(stack))[0, 0].numpy())
    assert np.array_equal(np.asarray(Image.open(out / "120_7_24_pred.png")), expected)

    broken = _original_layout(ours)
    del broken["up3.conv.double_conv.0.weight"]
    torch.save({"state_dict": broken, "optimizer_state_dict": {}}, tmp_path / "010.pt_gen")
    result = _invoke("predict", "--ckpt", tmp_path / "010.pt_gen", "--data", tiny_dataset, "--out", out)
    assert result.exit_code == 2
    assert _one_line(result.output).startswith(f"radarhd: {tmp_path / '010.pt_gen'}: its weights do not fit "
                                               "the model {'history': 4, 'width': 4,")


def test_published_unet1_state_dict_layout_loads(tmp_path):
    ours = RadarHDUNet()
    original = _original_layout(ours)
    assert len(original) == 170 and list(original)[-2:] == ["outc.conv.weight", "outc.conv.bias"]
    torch.save({"state_dict": original, "optimizer_state_dict": {}}, tmp_path / "120.pt_gen")
    checkpoint = load_checkpoint(tmp_path / "120.pt_gen")
    assert UNetConfig(**checkpoint["model_config"]) == UNetConfig()  # the published UNet1
    loaded = model_from_checkpoint(checkpoint)
    assert all(torch.equal(a, b) for a, b in zip(loaded.state_dict().values(), ours.state_dict().values(),
                                                 strict=True))


# --- messages that name the real problem -----------------------------------------------------------


def test_cfar_trajectory_not_in_the_dataset_lists_the_ones_it_holds(tiny_dataset, no_scoring):
    result = _invoke("cfar", "--data", tiny_dataset, "--trajs", "999", "--thresholds", "3")
    assert result.exit_code == 2
    assert _one_line(result.output) == (f"radarhd: trajectory not found in {tiny_dataset}: 999 (it holds "
                                        "trajectories 7, 12)")
    result = _invoke("cfar", "--data", tiny_dataset, "--trajs", "999,7,5", "--thresholds", "3")
    assert _one_line(result.output) == (f"radarhd: trajectories not found in {tiny_dataset}: 5, 999 (it holds "
                                        "trajectories 7, 12)")


def test_train_trajectory_both_trained_on_and_held_out_is_refused(tiny_dataset, tmp_path):
    out = tmp_path / "run"
    result = _invoke("train", "--data", tiny_dataset, "--trajs", "7", "--val-trajs", "7", "--out", out, *_TINY_ARGS)
    assert result.exit_code == 2
    assert _one_line(result.output) == ("radarhd: --trajs and --val-trajs both name trajectory 7: a trajectory is "
                                        "either trained on or held out for validation, not both; drop it from one "
                                        "of them")
    result = _invoke("train", "--data", tiny_dataset, "--val-trajs", "7,12", "--out", out, *_TINY_ARGS)
    assert result.exit_code == 2
    assert _one_line(result.output) == (f"radarhd: --val-trajs 7,12 holds out every trajectory of {tiny_dataset}; "
                                        "leave at least one for training (or give --trajs)")
    assert not out.exists()


def test_eval_descending_threshold_range_is_refused(tiny_dataset, tmp_path, no_scoring):
    pred = tmp_path / "pred"
    _perfect_predictions(tiny_dataset, pred)
    for command in (["eval", "--pred", pred], ["cfar"]):  # eval with --pred used to score without CFAR, exit 0
        result = _invoke(*command, "--data", tiny_dataset, "--thresholds", "8..1")
        assert result.exit_code == 2, (command, result.output)
        assert _one_line(result.output) == ("radarhd: --thresholds '8..1': an empty range (8 dB > 1 dB); write it "
                                            "low to high, e.g. '1..8', or 'none' for no CFAR")
