"""How far synthetic radar images are from real ones: one scalar from ``radarsim inspect``'s
statistics, and a classifier two-sample test (a small network trained to tell real from synthetic
radar frames; held-out accuracy near 50 % means it cannot).

The two-sample test splits by trajectory (classifier training and test frames never come from the
same trajectory), balances the classes in both splits, and reports accuracy with a 95 % Wilson
interval, so "indistinguishable" is a statement with an error bar.
"""

from __future__ import annotations

import math
import time

import numpy as np

from radarhd.data import RadarHDDataset

#: weights of the realism distance (see ``realism_distance``)
DISTANCE_TERMS = {"radar_nonzero_log10_emd": 2.0, "radar_range_emd_m": 1.0, "radar_histogram_total_variation": 2.0}


def realism_distance(distances: dict) -> float:
    """One number from ``compare_statistics`` (synthetic vs real): 2 × EMD of the per-frame
    log10(non-zero pixels) distributions (a factor 10 everywhere costs 2) + radar range-occupancy
    EMD [m] + 2 × intensity-histogram total variation. 0 = identical."""
    return sum(weight * distances[key] for key, weight in DISTANCE_TERMS.items())


def _frames(dataset: RadarHDDataset, trajectories: list[str], every: int) -> np.ndarray:
    images = [dataset.radar(t, f) for t in trajectories for f in dataset.frames[t][::every]]
    return np.stack(images) if images else np.zeros((0, 256, 64), np.uint8)


def _split(trajectories: list[str]) -> tuple[list[str], list[str]]:
    """Alternate trajectories into (fit, test)."""
    if len(trajectories) < 2:
        raise ValueError("the two-sample test needs at least two trajectories per dataset "
                         f"(got {trajectories}) so that test frames come from unseen trajectories")
    return trajectories[0::2], trajectories[1::2]


def _balance(a: np.ndarray, b: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    n = min(len(a), len(b))
    return a[rng.permutation(len(a))[:n]], b[rng.permutation(len(b))[:n]]


def wilson_interval(successes: int, n: int, z: float = 1.96) -> tuple[float, float]:
    if n == 0:
        return 0.0, 1.0
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return centre - half, centre + half


def _classifier():
    import torch

    return torch.nn.Sequential(
        torch.nn.Conv2d(1, 8, 3, stride=2, padding=1), torch.nn.ReLU(),
        torch.nn.Conv2d(8, 16, 3, stride=2, padding=1), torch.nn.ReLU(),
        torch.nn.Conv2d(16, 32, 3, stride=2, padding=1), torch.nn.ReLU(),
        torch.nn.AdaptiveAvgPool2d((8, 2)), torch.nn.Flatten(), torch.nn.Linear(32 * 16, 1))


def two_sample_test(real: RadarHDDataset, synthetic: RadarHDDataset, every: int = 1, steps: int = 600,
                    seed: int = 0, max_per_class: int = 2000) -> dict:
    """Train a small CNN to tell real (label 1) from synthetic (0) single radar frames; accuracy on
    frames of held-out trajectories of both datasets.

    Uses every ``every``-th frame, at most ``max_per_class`` per class and split (drawn at random),
    and ``steps`` Adam steps of 64 frames. Returns ``accuracy``, its 95 % ``interval``,
    ``test_frames`` and ``fit_frames`` (both classes),
    the test accuracy on each class, and ``seconds``.
    """
    import torch

    started = time.perf_counter()
    rng = np.random.default_rng(seed)
    torch.manual_seed(seed)
    real_fit, real_test = _split(real.trajectories)
    syn_fit, syn_test = _split(synthetic.trajectories)
    fit = _balance(_frames(real, real_fit, every), _frames(synthetic, syn_fit, every), rng)
    test = _balance(_frames(real, real_test, every), _frames(synthetic, syn_test, every), rng)
    fit = (fit[0][:max_per_class], fit[1][:max_per_class])
    test = (test[0][:max_per_class], test[1][:max_per_class])
    if len(fit[0]) == 0 or len(test[0]) == 0:
        raise ValueError("the two-sample test has no frames in a split; lower --every")

    def tensors(pair):
        x = np.concatenate(pair)[:, None].astype(np.float32) / 255.0
        y = np.concatenate([np.ones(len(pair[0])), np.zeros(len(pair[1]))]).astype(np.float32)
        return torch.from_numpy(x), torch.from_numpy(y)

    x_fit, y_fit = tensors(fit)
    x_test, y_test = tensors(test)
    net = _classifier()
    optimizer = torch.optim.Adam(net.parameters(), lr=1e-3)
    loss_fn = torch.nn.BCEWithLogitsLoss()
    net.train()
    for _ in range(steps):
        batch = torch.from_numpy(rng.integers(0, len(x_fit), 64))
        loss = loss_fn(net(x_fit[batch])[:, 0], y_fit[batch])
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    net.eval()
    with torch.no_grad():
        logits = torch.cat([net(x_test[i:i + 256])[:, 0] for i in range(0, len(x_test), 256)])
    correct = ((logits > 0).float() == y_test).numpy()
    n_real = len(test[0])
    accuracy = float(correct.mean())
    low, high = wilson_interval(int(correct.sum()), len(correct))
    return {"accuracy": accuracy, "interval": [low, high], "accuracy_real": float(correct[:n_real].mean()),
            "accuracy_synthetic": float(correct[n_real:].mean()), "test_frames": int(len(correct)),
            "fit_frames": int(len(x_fit)), "fit_trajectories": {"real": real_fit, "synthetic": syn_fit},
            "test_trajectories": {"real": real_test, "synthetic": syn_test}, "steps": steps,
            "seconds": time.perf_counter() - started}
