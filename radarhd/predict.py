"""Predictions of a checkpoint on a dataset, written as PNG in the original naming
(``<epoch:03d>_<traj>_<frame>_pred.png``, 256 × 512, ``uint8(sigmoid × 255)``).

An output folder records the checkpoint and the settings that made its predictions in
``predict.json``, so that a rerun with the same checkpoint and settings resumes and one with
another checkpoint, or settings that change the files (``OUTPUT_SETTINGS``), never mixes in stale
files.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch

from radarcore.data import (
    HistorySamples,
    Predictions,
    RadarHDDataset,
    history_stack,
    parse_prediction_filename,
    prediction_filename,
    write_png,
)
from radarcore.geometry import polar_image_to_points
from radarcore.metrics import label_image, point_cloud_distances
from radarhd.models import RadarHDUNet, cpu_supports_bf16, note_fp32_fallback

MANIFEST = "predict.json"  #: in every prediction folder: the checkpoint (path, sha256, epoch) and run


#: the run settings (``PredictionSource.run``) that change what the prediction files hold: a
#: folder resumes only a run of the same checkpoint with the same values of these
OUTPUT_SETTINGS = ("data", "every", "probability_cut", "precision")


class StalePredictionsError(ValueError):
    """The output folder holds predictions of another (or an unknown) checkpoint, or of the same
    checkpoint with other ``OUTPUT_SETTINGS``."""


@dataclass(frozen=True)
class PredictionSource:
    """The checkpoint a prediction folder's files come from; ``sha256`` identifies it."""

    checkpoint: str
    sha256: str
    epoch: int
    run: dict = field(default_factory=dict, compare=False)  #: data, every, trajectories (provenance)

    @classmethod
    def of(cls, checkpoint: Path, epoch: int, **run) -> PredictionSource:
        with checkpoint.open("rb") as f:
            digest = hashlib.file_digest(f, "sha256").hexdigest()
        return cls(str(checkpoint), digest, epoch, run)

    def differences(self, recorded: dict) -> list[str]:
        """The ``OUTPUT_SETTINGS`` in which this run differs from the ``recorded`` one (a
        ``predict.json``), each as ``"<option> (this run: …; the folder: …)"``; settings the record
        lacks are not compared."""
        before = recorded.get("run") if isinstance(recorded.get("run"), dict) else {}
        out = []
        for key in OUTPUT_SETTINGS:
            if key not in before:
                continue
            mine, theirs = self.run.get(key), before[key]
            if key == "data":
                same = _resolved(mine) == _resolved(theirs)
            else:
                same = mine == theirs
            if not same:
                option, show = _SETTING_OPTIONS[key]
                out.append(f"{option} (this run: {show(mine)}; the folder: {show(theirs)})")
        return out


def _resolved(paths) -> set[str] | None:
    """Dataset roots as absolute paths, so that ``tiny`` and ``./tiny`` are the same data."""
    return {str(Path(p).resolve()) for p in paths} if isinstance(paths, list) else None


#: setting → (how the user sets it, how a value reads)
_SETTING_OPTIONS = {
    "data": ("--data", lambda v: ", ".join(map(str, v)) if isinstance(v, list) else str(v)),
    "every": ("--every", str),
    "probability_cut": ("--raw", lambda v: "raw sigmoid" if v is None else f"probability cut {v:g}"),
    "precision": ("--fp32", str),
}


@dataclass(frozen=True)
class PreparedOutput:
    """What ``prepare_output`` found and did."""

    removed: list[Path]  #: earlier predictions deleted (``overwrite``)
    kept: int  #: predictions of this checkpoint already there (skipped unless ``overwrite``)


def prepare_output(out: Path, source: PredictionSource, planned: Sequence[Path],
                   overwrite: bool = False) -> PreparedOutput:
    """Make ``out`` ready for the predictions ``planned`` of ``source`` and record it in ``predict.json``.

    Without ``overwrite``: predictions of the same checkpoint and ``OUTPUT_SETTINGS`` stay (the run
    resumes); predictions of another checkpoint, of one not recorded, or of other settings raise
    ``StalePredictionsError``. With
    ``overwrite``: every prediction this run does not rewrite is deleted, so the folder then holds
    this run's predictions only.
    """
    existing = sorted(p for p in out.iterdir() if parse_prediction_filename(p.name)) if out.is_dir() else []
    previous = _read_manifest(out / MANIFEST)
    same = previous is not None and previous.get("sha256") == source.sha256
    removed: list[Path] = []
    if overwrite:
        keep = set(planned)
        removed = [p for p in existing if p not in keep]
        for path in removed:
            path.unlink()
    elif existing and not same:
        epochs = sorted({parse_prediction_filename(p.name)[0] for p in existing})
        origin = (f"another checkpoint ({previous.get('checkpoint')}, epoch {previous.get('epoch')})"
                  if previous else f"an unrecorded checkpoint (no {MANIFEST})")
        raise StalePredictionsError(
            f"{out}: already holds {len(existing)} predictions (epoch {', '.join(map(str, epochs))}) from "
            f"{origin}; pass --overwrite to replace them (the folder then holds only this run's "
            "predictions) or choose another --out")
    elif existing and (changed := source.differences(previous)):
        raise StalePredictionsError(
            f"{out}: already holds {len(existing)} predictions of this checkpoint made with other settings: "
            f"{'; '.join(changed)}; a resume would mix the two. Choose another --out, remove {out}, or pass "
            "--overwrite to replace them")
    out.mkdir(parents=True, exist_ok=True)
    tmp = out / (MANIFEST + ".part")
    tmp.write_text(json.dumps(asdict(source), indent=1, default=str) + "\n")
    tmp.replace(out / MANIFEST)
    kept = 0 if overwrite else len(set(existing) & set(planned))
    return PreparedOutput(removed=removed, kept=kept)


def _read_manifest(path: Path) -> dict | None:
    try:
        record = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return record if isinstance(record, dict) else None


def probabilities_to_image(probabilities: np.ndarray) -> np.ndarray:
    """``uint8(p × 255)`` with truncation, as the original test script wrote its PNGs."""
    return (np.asarray(probabilities, dtype=np.float32) * 255).astype(np.uint8)


#: probability cuts a run chooses from on its validation trajectories (1/255: the published
#: metric's own cut, i.e. the raw output)
PROBABILITY_CUTS = (1 / 255, 0.02, 0.05, 0.1, 0.2, 0.3, 0.5)


def cut_image(image: np.ndarray, probability: float | None) -> np.ndarray:
    """A prediction image with the pixels at or below ``probability`` cleared (None: unchanged)."""
    if not probability:
        return image
    return np.where(image > int(probability * 255), image, 0).astype(np.uint8)


def use_fast_inference(device: torch.device | str, fast: bool | None = None) -> bool:
    """Whether inference runs the CPU fast path (bf16 autocast, channels_last): ``fast`` if given,
    else on a CPU with native bf16 (AVX-512-BF16 / AMX)."""
    if fast is not None:
        return fast
    if torch.device(device).type != "cpu":
        return False
    if not cpu_supports_bf16():
        note_fp32_fallback()
        return False
    return True


def prepare_model(model: RadarHDUNet, device: torch.device | str, fast: bool | None = None) -> RadarHDUNet:
    """The model on ``device`` in eval mode, in channels_last when the fast path is on."""
    model = model.to(device).eval()
    return model.to(memory_format=torch.channels_last) if use_fast_inference(device, fast) else model


@torch.no_grad()
def predict_images(model: RadarHDUNet, inputs: np.ndarray, device: torch.device | str = "cpu",
                   probability_cut: float | None = None, fast: bool | None = None) -> np.ndarray:
    """Network inputs ``[B, history+1, 256, 64]`` → prediction images ``[B, 256, 512]`` uint8
    (sigmoid × 255, pixels at or below ``probability_cut`` cleared). The model must already be on
    ``device`` and in eval mode (``prepare_model``; subnormal floats are flushed, see
    ``radarhd.models``). ``fast`` (default: on CPUs with native bf16) runs bf16 autocast on
    channels_last inputs: ~3× faster here, outputs within a few levels of fp32's
    (``tests/radarhd/test_fast_path.py``); ``fast=False`` is fp32 throughout."""
    x = torch.from_numpy(inputs).to(device)
    if use_fast_inference(device, fast):
        with torch.autocast("cpu", dtype=torch.bfloat16):
            logits = model(x.contiguous(memory_format=torch.channels_last))
    else:
        logits = model(x)
    probabilities = torch.sigmoid(logits.float())[:, 0].cpu().numpy()
    return cut_image(probabilities_to_image(probabilities), probability_cut)


def choose_probability_cut(model: RadarHDUNet, dataset: RadarHDDataset, keys: Sequence[tuple[str, int]],
                           cuts: Sequence[float] = PROBABILITY_CUTS, batch_size: int = 8,
                           device: torch.device | str = "cpu", fast: bool | None = None) -> dict:
    """The probability cut with the lowest sum of Chamfer and modified-Hausdorff medians (the
    published metric's two numbers, equal weight) on validation frames ``keys``. Returns
    ``{"probability_cut", "frames", "table": [{cut, chamfer_median_m, mhd_median_m}]}``."""
    model = prepare_model(model, device, fast)
    scores = {cut: ([], []) for cut in cuts}
    for start in range(0, len(keys), batch_size):
        chunk = keys[start:start + batch_size]
        x = np.stack([history_stack(dataset.radar_stack(t), f, model.config.history) for t, f in chunk])
        for (t, f), image in zip(chunk, predict_images(model, x, device, fast=fast), strict=True):
            label = polar_image_to_points(label_image(dataset.lidar(t, f)))
            for cut in cuts:
                d = point_cloud_distances(label, polar_image_to_points(cut_image(image, cut)))
                scores[cut][0].append(d.chamfer_m)
                scores[cut][1].append(d.mhd_m)
    table = [{"cut": cut, "chamfer_median_m": float(np.median(c)), "mhd_median_m": float(np.median(m))}
             for cut, (c, m) in scores.items()]
    best = min(table, key=lambda row: row["chamfer_median_m"] + row["mhd_median_m"])
    return {"probability_cut": best["cut"], "frames": len(keys), "table": table}


def trajectory_images(model: RadarHDUNet, dataset: RadarHDDataset, traj: str, frames: Sequence[int],
                      batch_size: int = 8, device: torch.device | str = "cpu",
                      fast: bool | None = None) -> dict[int, np.ndarray]:
    """Prediction images of ``frames`` of one trajectory, in memory: frame → ``[256, 512]`` uint8."""
    model = prepare_model(model, device, fast)
    stack = dataset.radar_stack(traj)
    out: dict[int, np.ndarray] = {}
    for start in range(0, len(frames), batch_size):
        chunk = list(frames[start:start + batch_size])
        x = np.stack([history_stack(stack, f, model.config.history) for f in chunk])
        out.update(zip(chunk, predict_images(model, x, device, fast=fast), strict=True))
    return out


def predict_dataset(model: RadarHDUNet, dataset: RadarHDDataset, out: Path, epoch: int,
                    trajectories: Sequence[str] | None = None, every: int = 1, batch_size: int = 8,
                    device: torch.device | str = "cpu", overwrite: bool = False,
                    progress: Callable[[int], None] | None = None,
                    frames: Sequence[tuple[str, int]] | None = None,
                    probability_cut: float | None = None, fast: bool | None = None) -> list[Path]:
    """Write one prediction PNG per sample (frames ≥ history, every ``every``-th; or exactly
    ``frames``, ``(traj, frame)`` pairs); existing files are kept unless ``overwrite`` (so an
    interrupted run resumes). Returns the paths written or found."""
    device = torch.device(device)
    model = prepare_model(model, device, fast)
    keys = list(frames) if frames is not None else HistorySamples(dataset, trajectories, model.config.history,
                                                                  every).index
    paths = [out / prediction_filename(epoch, t, f) for t, f in keys]
    todo = [k for k, p in enumerate(paths) if overwrite or not p.exists()]
    if progress and len(todo) < len(paths):
        progress(len(paths) - len(todo))
    for start in range(0, len(todo), batch_size):
        batch = todo[start:start + batch_size]
        x = np.stack([history_stack(dataset.radar_stack(keys[k][0]), keys[k][1], model.config.history)
                      for k in batch])
        images = predict_images(model, x, device, probability_cut, fast)  # (B, 256, 512)
        for k, image in zip(batch, images, strict=True):
            write_png(paths[k], image)
        if progress:
            progress(len(batch))
    return paths


def write_cut_predictions(raw_dir: Path, out: Path, keys: Sequence[tuple[str, int]], probability_cut: float,
                          source: dict) -> Path:
    """The predictions ``keys`` of ``raw_dir`` with pixels at or below ``probability_cut`` cleared,
    into ``out`` (no second pass of the network). ``out/cut.json`` records the cut and ``source``;
    a folder made from another cut or source is emptied first, existing files are kept otherwise."""
    import shutil

    record = {"probability_cut": probability_cut, "raw": str(raw_dir), **source}
    manifest = out / "cut.json"
    if manifest.exists() and json.loads(manifest.read_text()) != record:
        shutil.rmtree(out)
    out.mkdir(parents=True, exist_ok=True)
    manifest.write_text(json.dumps(record) + "\n")
    raw = Predictions.open(raw_dir)
    for traj, frame in keys:
        path = out / prediction_filename(raw.epoch, traj, frame)
        if not path.exists():
            write_png(path, cut_image(raw.image(traj, frame), probability_cut))
    return out
