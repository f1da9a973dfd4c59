"""The sim-to-real experiment's config (``radarhd sim2real``; ``radarapps.experiments.sim2real``
runs it): its own module, light to import, so that the CLI's help reads its defaults without
importing the training stack."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from radarcore.cfar import DEFAULT_THRESHOLDS_DB
from radarcore.paths import DEFAULT_ORIGINAL_PREDICTIONS, DEFAULT_REAL_TEST, DEFAULT_REAL_TRAIN


class Sim2RealConfig(BaseModel):
    model_config = ConfigDict(extra="forbid", protected_namespaces=())

    real_train: str = DEFAULT_REAL_TRAIN
    real_test: str = DEFAULT_REAL_TEST
    synthetic: dict[str, str] = Field(description="name → synthetic dataset (one synthetic and one sim2real "
                                                  "arm family per entry)")
    fractions: list[float] = Field([0.05, 0.25], min_length=1)
    val_trajectories: list[str] = ["119"]
    model: str = "cpu"
    lr: float = Field(2e-3, gt=0, description="peak of the one-cycle schedule over each run's budget")
    batch_size: int = 6
    budget_samples: int = Field(7200, ge=1, description="training samples per arm, pretraining included "
                                "(unless pretrain_samples is set)")
    budgets: dict[float, int] = Field({}, description="real fraction → training samples of its arms in place of "
                                      "budget_samples (a sim2real arm's fine-tuning alone when pretrain_samples is "
                                      "set, else pretraining included); chosen per fraction by the doubling check")
    pretrain_share: float = Field(0.5, gt=0, lt=1, description="share of a sim2real arm's budget spent "
                                  "pretraining (when pretrain_samples is unset: equal compute per arm)")
    pretrain_samples: int | None = Field(None, ge=1, description="pretrain once per seed and synthetic set for "
                                         "this many samples, shared by every fraction (it is also the synthetic-"
                                         "only arm); sim2real arms then fine-tune for their fraction's full budget")
    val_every: int = 20
    every: int = Field(10, ge=1, description="evaluate every n-th real test frame")
    original: str | None = DEFAULT_ORIGINAL_PREDICTIONS
    cfar_thresholds_db: list[float] = list(DEFAULT_THRESHOLDS_DB)
    seeds: list[int] = Field([0, 1, 2], min_length=1, description="every arm is trained once per seed; gains "
                                                                  "average the seeds per frame")
    convergence_factor: float | None = Field(2.0, gt=1, description="doubling runs (first seed) at this multiple "
                                             "of an arm's last run, for the arms convergence_arms names (None: "
                                             "skip)")
    convergence_arms: Literal["largest", "every"] = Field(
        "largest", description="which arms get the doubling run (first seed): the real-only arm of the largest "
                               "fraction, or every arm family (real-only and sim2real of every fraction, and "
                               "synthetic-only), each against its own normal budget")
    saving_references: list[float] = Field([0.25, 1.0], description="real-only fractions whose quality the "
                                           "saving factor matches with pretraining (those among fractions)")
    session_minutes: float | None = Field(None, gt=0, description="start no new arm after this many minutes; "
                                          "rerun the same command to go on")
    bootstrap: int = Field(2000, ge=100, description="bootstrap resamples of the test trajectories")
    workers: int = 2
    out: str = "runs/sim2real"
    ledger: str | None = Field(None, description="folder to commit: each finished arm's per-frame test scores, "
                               "runs' summaries and a shared pretraining's published weights, so that a rerun on "
                               "another machine or a fresh checkout skips it (radarapps.experiments.ledger)")

    @model_validator(mode="after")
    def _ledger_needs_a_shared_pretraining(self) -> Sim2RealConfig:
        if self.ledger and self.synthetic and self.pretrain_samples is None:
            raise ValueError("ledger needs pretrain_samples: the ledger keeps one shared pretraining per seed "
                             "and synthetic set, which its sim2real arms fine-tune from")
        return self

    def seed_list(self) -> list[int]:
        return list(self.seeds)
