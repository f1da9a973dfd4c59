"""Predictions of a checkpoint on a dataset, written as PNG in the original naming
(``<epoch:03d>_<traj>_<frame>_pred.png``, 256 × 512, ``uint8(sigmoid × 255)``)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import torch

from radarhd.data import HistorySamples, RadarHDDataset, prediction_filename, write_png
from radarhd.models import RadarHDUNet


def probabilities_to_image(probabilities: np.ndarray) -> np.ndarray:
    """``uint8(p × 255)`` with truncation, as the original test script wrote its PNGs."""
    return (np.asarray(probabilities, dtype=np.float32) * 255).astype(np.uint8)


@torch.no_grad()
def predict_images(model: RadarHDUNet, inputs: np.ndarray, device: torch.device | str = "cpu") -> np.ndarray:
    """Network inputs ``[B, history+1, 256, 64]`` → prediction images ``[B, 256, 512]`` uint8
    (sigmoid × 255). The model must already be on ``device`` and in eval mode."""
    probabilities = torch.sigmoid(model(torch.from_numpy(inputs).to(device)).float())[:, 0].cpu().numpy()
    return probabilities_to_image(probabilities)


def trajectory_images(model: RadarHDUNet, dataset: RadarHDDataset, traj: str, frames: Sequence[int],
                      batch_size: int = 8, device: torch.device | str = "cpu") -> dict[int, np.ndarray]:
    """Prediction images of ``frames`` of one trajectory, in memory: frame → ``[256, 512]`` uint8."""
    from radarhd.data import history_stack

    model = model.to(device).eval()
    stack = dataset.radar_stack(traj)
    out: dict[int, np.ndarray] = {}
    for start in range(0, len(frames), batch_size):
        chunk = list(frames[start:start + batch_size])
        x = np.stack([history_stack(stack, f, model.config.history) for f in chunk])
        out.update(zip(chunk, predict_images(model, x, device), strict=True))
    return out


def predict_dataset(model: RadarHDUNet, dataset: RadarHDDataset, out: Path, epoch: int,
                    trajectories: Sequence[str] | None = None, every: int = 1, batch_size: int = 8,
                    device: torch.device | str = "cpu", overwrite: bool = False,
                    progress: Callable[[int], None] | None = None,
                    frames: Sequence[tuple[str, int]] | None = None) -> list[Path]:
    """Write one prediction PNG per sample (frames ≥ history, every ``every``-th; or exactly
    ``frames``, ``(traj, frame)`` pairs); existing files are kept unless ``overwrite`` (so an
    interrupted run resumes). Returns the paths written or found."""
    from radarhd.data import history_stack

    device = torch.device(device)
    model = model.to(device).eval()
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
        images = predict_images(model, x, device)  # (B, 256, 512)
        for k, image in zip(batch, images, strict=True):
            write_png(paths[k], image)
        if progress:
            progress(len(batch))
    return paths
