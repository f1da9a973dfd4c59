"""How far synthetic radar images are from real ones: one scalar from ``radarsim inspect``'s
statistics, and a classifier two-sample test (a classifier trained to tell real from synthetic
radar frames; held-out accuracy near 50 % means it cannot).

The two-sample test respects trajectories, because frames of one walk are correlated: the
trajectories of each dataset are dealt into folds, a classifier is fitted on all folds but one and
scores the frames of the held-out trajectories, so every frame is scored by a classifier that never
saw its walk. The score is the balanced accuracy (mean of the per-class accuracies), its 95 %
interval a bootstrap over trajectories (resampling whole walks of each dataset).

Two classifiers: ``features`` (default), gradient-boosted trees (scikit-learn) on per-frame
features that see structure (blob statistics, range bands, range and azimuth profiles, the
intensity histogram) and history (how much of the frame persists from the previous one); ``cnn``,
a small convolutional network on the frame and its predecessor.
"""

from __future__ import annotations

import time

import numpy as np

from radarapps.analysis.statistics import HISTOGRAM_BINS, STRUCTURE_KEYS, frame_structure
from radarcore.data import RadarHDDataset

#: weights of the realism distance (see ``realism_distance``)
DISTANCE_TERMS = {"radar_nonzero_log10_emd": 2.0, "radar_range_emd_m": 1.0, "radar_histogram_total_variation": 2.0,
                  "structure_log10_emd": 2.0, "placement_emd": 2.0}
CLASSIFIERS = ("features", "cnn")


def realism_distance(distances: dict) -> float:
    """One number from ``compare_statistics`` (synthetic vs real): 2 × EMD of the per-frame
    log10(non-zero pixels) distributions (a factor 10 everywhere costs 2) + radar range-occupancy
    EMD [m] + 2 × intensity-histogram total variation + 2 × the mean log10 EMD of the blob and band
    statistics (blobs, blob area, width and range extent, range bands, peak-to-floor; a factor 10
    in all of them costs 2) + 2 × the mean EMD of the shares of lit pixels in front of and behind
    the lidar's first wall (``lidar_relative_placement``: where returns lie against the frame's own
    geometry; swapping real frames' 0.18 / 0.67 costs ~1). 0 = identical."""
    return sum(weight * distances[key] for key, weight in DISTANCE_TERMS.items())


def _picked_frames(frames: list[int], every: int, cap: int) -> list[int]:
    """Every ``every``-th frame after the first (each has a predecessor), at most ``cap`` evenly spread."""
    picks = list(range(1, len(frames), every))
    if len(picks) > cap:
        picks = [picks[int(i)] for i in np.linspace(0, len(picks) - 1, cap)]
    return picks


#: range and azimuth groups of the profiles in ``frame_features``: coarse, so that the classifier
#: sees how energy spreads over range (carpets bunched at 2–5 m) rather than one building's layout
PROFILE_GROUPS = (8, 8)


def frame_features(radar: np.ndarray, previous: np.ndarray, groups: tuple[int, int] = PROFILE_GROUPS) -> np.ndarray:
    """The ``features`` classifier's vector of one ``[256, 64]`` frame and its predecessor:
    log10 non-zero pixels, ``frame_structure``, lit share and mean level over ``groups[0]`` range
    groups, lit share over ``groups[1]`` azimuth groups, the intensity histogram, and two history
    terms (share of lit pixels lit in the previous frame too, correlation with it)."""
    n_range, n_azimuth = groups
    lit, lit_prev = radar > 0, previous > 0
    n_lit = int(lit.sum())
    structure = frame_structure(radar)
    level = radar.astype(np.float32) / 255.0
    counts, _ = np.histogram(radar[lit], HISTOGRAM_BINS)
    a, b = level.ravel() - level.mean(), previous.astype(np.float32).ravel() / 255.0
    b = b - b.mean()
    denominator = float(np.sqrt((a * a).sum() * (b * b).sum()))
    return np.concatenate([
        [np.log10(n_lit + 1.0)], [structure[k] for k in STRUCTURE_KEYS],
        lit.reshape(n_range, -1, 64).mean(axis=(1, 2)), level.reshape(n_range, -1, 64).mean(axis=(1, 2)),
        lit.reshape(256, n_azimuth, -1).mean(axis=(0, 2)), counts / max(n_lit, 1),
        [float((lit & lit_prev).sum()) / max(n_lit, 1), float((a * b).sum()) / denominator if denominator else 0.0],
    ]).astype(np.float32)


def _collect(dataset: RadarHDDataset, every: int, cap: int, cnn: bool) -> dict[str, np.ndarray]:
    """Per trajectory: the feature vectors ``[n, k]`` (or, for the CNN, the frame and its
    predecessor as ``[n, 2, 256, 64]`` uint8) of the picked frames."""
    out = {}
    for traj in dataset.trajectories:
        frames = dataset.frames[traj]
        rows = []
        for k in _picked_frames(frames, every, cap):
            radar, previous = dataset.radar(traj, frames[k]), dataset.radar(traj, frames[k - 1])
            rows.append(np.stack([radar, previous]) if cnn else frame_features(radar, previous))
        if rows:
            out[traj] = np.stack(rows)
    return out


def _deal(trajectories: list[str], folds: int) -> list[list[str]]:
    return [trajectories[i::folds] for i in range(folds)]


def _fit_predict_features(x_fit, y_fit, x_test, seed: int) -> np.ndarray:
    from sklearn.ensemble import HistGradientBoostingClassifier

    model = HistGradientBoostingClassifier(max_iter=200, learning_rate=0.1, max_leaf_nodes=15,
                                           class_weight="balanced", early_stopping=False, random_state=seed)
    model.fit(x_fit, y_fit)
    return model.predict(x_test)


def _cnn():
    import torch

    return torch.nn.Sequential(
        torch.nn.Conv2d(2, 8, 3, stride=2, padding=1), torch.nn.ReLU(),
        torch.nn.Conv2d(8, 16, 3, stride=2, padding=1), torch.nn.ReLU(),
        torch.nn.Conv2d(16, 32, 3, stride=2, padding=1), torch.nn.ReLU(),
        torch.nn.AdaptiveAvgPool2d((8, 2)), torch.nn.Flatten(), torch.nn.Linear(32 * 16, 1))


def _fit_predict_cnn(x_fit, y_fit, x_test, seed: int, steps: int = 600) -> np.ndarray:
    """A small CNN, ``steps`` Adam steps of 64 frames drawn class-balanced."""
    import torch

    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    net = _cnn()
    optimizer = torch.optim.Adam(net.parameters(), lr=1e-3)
    loss_fn = torch.nn.BCEWithLogitsLoss()
    by_class = [np.nonzero(y_fit == c)[0] for c in (0, 1)]
    net.train()
    for _ in range(steps):
        batch = np.concatenate([rng.choice(idx, 32) for idx in by_class])
        x = torch.from_numpy(x_fit[batch].astype(np.float32) / 255.0)
        loss = loss_fn(net(x)[:, 0], torch.from_numpy(y_fit[batch].astype(np.float32)))
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    net.eval()
    with torch.no_grad():
        logits = torch.cat([net(torch.from_numpy(x_test[i:i + 256].astype(np.float32) / 255.0))[:, 0]
                            for i in range(0, len(x_test), 256)])
    return (logits > 0).numpy().astype(np.int64)


def bootstrap_over_trajectories(correct: dict, classes: dict, draws: int, seed: int) -> tuple[float, float]:
    """95 % interval of the balanced accuracy, resampling the trajectories of each class:
    ``correct`` maps a trajectory key to its frames' correctness ``[n]`` bool, ``classes`` the key to
    its class (0 or 1)."""
    rng = np.random.default_rng(seed)
    per_class = {c: [t for t in correct if classes[t] == c] for c in (0, 1)}
    sums = {t: (float(v.sum()), len(v)) for t, v in correct.items()}
    values = []
    for _ in range(draws):
        accuracy = []
        for c in (0, 1):
            picks = rng.choice(len(per_class[c]), len(per_class[c]))
            hits = sum(sums[per_class[c][i]][0] for i in picks)
            total = sum(sums[per_class[c][i]][1] for i in picks)
            accuracy.append(hits / total)
        values.append(np.mean(accuracy))
    low, high = np.percentile(values, [2.5, 97.5])
    return float(low), float(high)


def two_sample_test(real: RadarHDDataset, synthetic: RadarHDDataset, every: int = 1, classifier: str = "features",
                    folds: int = 4, max_frames_per_trajectory: int = 200, seed: int = 0, steps: int = 600,
                    bootstrap: int = 2000) -> dict:
    """Tell real (label 1) from synthetic (0) radar frames, each frame scored by a classifier fitted
    on the other datasets' folds of trajectories (see the module doc).

    ``every``-th frame of each trajectory, at most ``max_frames_per_trajectory`` of them (so long
    walks do not outvote short ones); ``folds`` = at most that many folds, limited by the smaller
    dataset's trajectory count; ``steps`` is the CNN's training length. Returns ``accuracy``
    (balanced), its 95 % ``interval`` over trajectories, ``accuracy_real``, ``accuracy_synthetic``,
    ``test_frames``, ``folds``, ``per_trajectory`` accuracy, ``classifier`` and ``seconds``.
    """
    if classifier not in CLASSIFIERS:
        raise ValueError(f"unknown classifier {classifier!r}; choose from {', '.join(CLASSIFIERS)}")
    started = time.perf_counter()
    n_folds = min(folds, len(real.trajectories), len(synthetic.trajectories))
    if n_folds < 2:
        raise ValueError("the two-sample test needs at least two trajectories per dataset "
                         f"(got {real.trajectories} and {synthetic.trajectories}) so that every frame is scored "
                         "by a classifier that never saw its trajectory")
    cnn = classifier == "cnn"
    data = {1: _collect(real, every, max_frames_per_trajectory, cnn),
            0: _collect(synthetic, every, max_frames_per_trajectory, cnn)}
    if any(len(d) < n_folds for d in data.values()):
        raise ValueError("the two-sample test has trajectories without frames; lower --every")
    keyed = {(label, traj): x for label, d in data.items() for traj, x in d.items()}
    fold_of = {}
    for label, d in data.items():
        for f, trajs in enumerate(_deal(sorted(d), n_folds)):
            fold_of.update({(label, t): f for t in trajs})
    correct: dict[tuple[int, str], np.ndarray] = {}
    for f in range(n_folds):
        fit = [k for k in keyed if fold_of[k] != f]
        test = [k for k in keyed if fold_of[k] == f]
        x_fit = np.concatenate([keyed[k] for k in fit])
        y_fit = np.concatenate([np.full(len(keyed[k]), k[0]) for k in fit])
        x_test = np.concatenate([keyed[k] for k in test])
        predicted = (_fit_predict_cnn(x_fit, y_fit, x_test, seed + f, steps) if cnn
                     else _fit_predict_features(x_fit, y_fit, x_test, seed + f))
        offset = 0
        for k in test:
            correct[k] = predicted[offset:offset + len(keyed[k])] == k[0]
            offset += len(keyed[k])
    per_class = [float(np.concatenate([v for k, v in correct.items() if k[0] == c]).mean()) for c in (1, 0)]
    low, high = bootstrap_over_trajectories(correct, {k: k[0] for k in correct}, bootstrap, seed)
    return {"accuracy": float(np.mean(per_class)), "interval": [low, high], "accuracy_real": per_class[0],
            "accuracy_synthetic": per_class[1], "test_frames": int(sum(len(v) for v in correct.values())),
            "folds": n_folds, "classifier": classifier, "every": every,
            "per_trajectory": {f"{'real' if k[0] else 'synthetic'}/{k[1]}": float(v.mean())
                               for k, v in sorted(correct.items())},
            "seconds": time.perf_counter() - started}
