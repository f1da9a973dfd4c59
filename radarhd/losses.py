"""The RadarHD training loss: 0.9 · BCE + 0.1 · Dice (conventions doc, section 3)."""

from __future__ import annotations

import torch
import torch.nn.functional as F

BCE_WEIGHT = 0.9  #: the original's ``msew``
DICE_WEIGHT = 0.1  #: the original's ``dicew``
DICE_EPS = 1e-6


def dice_loss(probabilities: torch.Tensor, labels: torch.Tensor) -> torch.Tensor:
    """1 − (2 Σ o·g + ε) / (Σ o + Σ g + ε) over the whole batch flattened (plain sums, as in the
    original code, not the squared sums printed in the paper)."""
    o = probabilities.reshape(-1).float()
    g = labels.reshape(-1).float()
    return 1 - (2 * (o * g).sum() + DICE_EPS) / (o.sum() + g.sum() + DICE_EPS)


def radarhd_loss(logits: torch.Tensor, labels: torch.Tensor, bce_weight: float = BCE_WEIGHT,
                 dice_weight: float = DICE_WEIGHT) -> torch.Tensor:
    """Weighted BCE + Dice of ``[B, 1, 256, 512]`` logits against binary labels.

    BCE is computed from logits (the same value as BCE on the sigmoid output, stable in float16).
    """
    bce = F.binary_cross_entropy_with_logits(logits.float(), labels.float())
    return bce_weight * bce + dice_weight * dice_loss(torch.sigmoid(logits.float()), labels)
