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
def predict_dataset(model: RadarHDUNet, dataset: RadarHDDataset, out: Path, epoch: int,
                    trajectories: Sequence[str] | None = None, every: int = 1, batch_size: int = 8,
                    device: torch.device | str = "cpu", overwrite: bool = False,
                    progress: Callable[[int], None] | None = None) -> list[Path]:
    """Write one prediction PNG per sample (frames ≥ history); existing files are kept unless
    ``overwrite`` (so an interrupted run resumes). Returns the paths written or found."""
    device = torch.device(device)
    model = model.to(device).eval()
    samples = HistorySamples(dataset, trajectories, model.config.history, every)
    paths = [out / prediction_filename(epoch, t, f) for t, f in samples.index]
    todo = [k for k, p in enumerate(paths) if overwrite or not p.exists()]
    if progress and len(todo) < len(paths):
        progress(len(paths) - len(todo))
    for start in range(0, len(todo), batch_size):
        batch = todo[start:start + batch_size]
        x = torch.from_numpy(np.stack([samples.input(k) for k in batch])).to(device)
        probabilities = torch.sigmoid(model(x).float())[:, 0].cpu().numpy()  # (B, 256, 512)
        for k, p in zip(batch, probabilities, strict=True):
            write_png(paths[k], probabilities_to_image(p))
        if progress:
            progress(len(batch))
    return paths
