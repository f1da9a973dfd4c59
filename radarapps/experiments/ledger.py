"""The ledger of a multi-session experiment: what ``radarhd sim2real`` keeps of each finished arm
so that the curve survives the machine that trained it.

A run folder (``runs/…``) holds checkpoints and test predictions, tens of MB per arm, and is lost
with a fresh checkout. The ledger is a small folder meant to be committed: per finished arm,
``<arm folder>.json`` (the identity of its training runs, their ``config.json`` and
``summary.json``, its cost, the CPU it ran on) and ``<arm folder>_frames.csv`` (its per-frame
Chamfer and MHD on the real test frames, raw and with its probability cut). A shared pretraining
also keeps its weights, published as in the model zoo (``<arm folder>/model.pt``, fp16,
``radarhd.zoo.export_weights``), and its fine-tuning arms start from those (``init``), whether the
pretraining ran in this checkout or came from the ledger, so both paths train the same network.

On a rerun an arm found in the ledger is not trained again: its run folders get their
``config.json`` and ``summary.json`` back, and the report takes its rows from the CSV. A record
whose runs were trained with other settings is refused, as ``run_or_resume`` refuses such a run
folder.
"""

from __future__ import annotations

import hashlib
import json
import platform
from datetime import date
from pathlib import Path
from typing import TYPE_CHECKING, Protocol

from radarhd.report import read_rows_csv, write_json, write_rows_csv
from radarhd.train import RUN_IDENTITY, finished_summary, load_checkpoint
from radarhd.zoo import export_weights, weights_file

if TYPE_CHECKING:
    from radarcore.metrics import FrameScore
    from radarhd.train import TrainConfig


class Arm(Protocol):
    """What the ledger reads of an arm (``sim2real.Arm``, which imports this module)."""

    name: str
    kind: str
    runs: list[TrainConfig]

    @property
    def out(self) -> Path: ...


LEDGER_VERSION = 1
#: the published metric as ``radarcore.metrics`` computes it; raise it when a change there moves scores
METRIC_VERSION = 1


def cpu_name() -> str:
    """The CPU's model name (``/proc/cpuinfo``), else the platform's processor string."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def file_sha256(path: Path) -> str:
    with path.open("rb") as f:
        return hashlib.file_digest(f, "sha256").hexdigest()


def init_digest(run: TrainConfig) -> str | None:
    """The sha256 of the weights a fine-tuning run starts from (None: from scratch)."""
    if not run.init:
        return None
    path = weights_file(run.init)
    return file_sha256(path) if path.is_file() else None


def test_identity(real_test: str, frames: list[tuple[str, int]]) -> dict:
    """What the recorded rows were scored on: the test data, its frames and the metric stack's version."""
    keys = hashlib.sha256(";".join(f"{t}:{f}" for t, f in frames).encode()).hexdigest()
    return {"data": Path(real_test).name, "frames": len(frames), "frames_sha256": keys,
            "metric_version": METRIC_VERSION}


def run_identity(run: TrainConfig) -> dict:
    """The settings that make a training run what it is (``train.RUN_IDENTITY``) and its folder."""
    dumped = run.model_dump()
    return {"out": run.out, **{k: dumped[k] for k in RUN_IDENTITY}}


class Ledger:
    """Finished arms of one experiment, under ``root``, keyed by their folder below ``runs_root``."""

    def __init__(self, root: str | Path, runs_root: str | Path):
        self.root = Path(root)
        self.runs_root = Path(runs_root)

    def key(self, arm: Arm) -> str:
        """``seed0/real_1%`` for ``runs_root/seed0/real_1%``."""
        return arm.out.relative_to(self.runs_root).as_posix()

    def _paths(self, arm: Arm) -> tuple[Path, Path, Path]:
        base = self.root / self.key(arm)
        return base.with_name(base.name + ".json"), base.with_name(base.name + "_frames.csv"), base

    def find(self, arm: Arm, test: dict) -> dict | None:
        """The record of ``arm`` (None when it is not in the ledger); raises when the record's runs
        were trained with other settings than ``arm`` asks for, from other weights than the ledger now
        holds, or scored on other test frames (``test``: ``test_identity``) or by another metric."""
        record_path, rows_path, weights_path = self._paths(arm)
        if not record_path.exists():
            return None
        record = json.loads(record_path.read_text())
        want = [run_identity(run) for run in arm.runs]
        have = [r["identity"] for r in record["runs"]]
        if have != want:
            differ = [f"{k}: {h.get(k)!r} there, {w.get(k)!r} now" for h, w in zip(have, want, strict=False)
                      for k in w if h.get(k) != w[k]] or [f"{len(have)} runs there, {len(want)} now"]
            raise ValueError(f"{record_path} records arm {arm.name!r} trained with other settings "
                             f"({'; '.join(differ)}); remove it (and {rows_path.name}) to retrain the arm")
        if not rows_path.exists():
            raise FileNotFoundError(f"{rows_path}: the per-frame rows of {record_path} are missing; restore "
                                    f"it from version control or remove {record_path.name} to retrain the arm")
        if record.get("weights") and not (weights_path / "model.pt").is_file():
            raise FileNotFoundError(f"{weights_path / 'model.pt'}: the pretraining weights of {record_path} are "
                                    "missing (every fine-tuning starts from them); restore them from version "
                                    f"control or remove {record_path.name} to retrain the pretraining")
        for run, planned in zip(record["runs"], arm.runs, strict=True):
            recorded, now = run.get("init_sha256"), init_digest(planned)
            if recorded is not None and recorded != now:
                raise ValueError(f"{record_path}: arm {arm.name!r} fine-tuned from {planned.init} with sha256 "
                                 f"{recorded[:12]}…, which now {'is ' + now[:12] + '…' if now else 'is missing'}; "
                                 f"remove {record_path.name} (and {rows_path.name}) to retrain the arm")
        if record.get("test") != test:
            raise ValueError(f"{record_path}: arm {arm.name!r} was scored on {record.get('test')}, this report "
                             f"scores {test}; remove {record_path.name} (and {rows_path.name}) to rescore the arm")
        return record

    def rows(self, arm: Arm) -> list[FrameScore]:
        return read_rows_csv(self._paths(arm)[1])

    def write(self, arm: Arm, result: dict, rows: list[FrameScore], test: dict, weights: Path | None = None) -> Path:
        """Record a finished arm: ``result`` (cost and checkpoint), its per-frame ``rows`` scored on
        ``test`` (``test_identity``) and, for a pretraining that other arms start from, the network of
        checkpoint ``weights``."""
        import torch

        record_path, rows_path, weights_path = self._paths(arm)
        runs = []
        for run in arm.runs:
            folder = Path(run.out)
            runs.append({"identity": run_identity(run), "init_sha256": init_digest(run),
                         "config": json.loads((folder / "config.json").read_text()),
                         "summary": finished_summary(folder)})
        record = {"ledger_version": LEDGER_VERSION, "arm": arm.name, "kind": arm.kind, "result": result,
                  "test": test, "runs": runs, "cpu": cpu_name(), "torch": torch.__version__,
                  "date": date.today().isoformat()}
        write_rows_csv(rows, rows_path)
        if weights is not None:
            record["weights"] = weights_path.name
            record["weights_sha256"] = file_sha256(export_weights(load_checkpoint(weights), weights_path))
        write_json(record, record_path)  # last: a record exists only with its rows (and weights)
        return record_path

    def restore(self, arm: Arm, record: dict) -> None:
        """Give the run folders of ``arm`` their ``config.json`` and ``summary.json`` back, where they
        are missing, so that ``run_or_resume`` reads them as finished runs."""
        for run in record["runs"]:
            folder = Path(run["identity"]["out"])
            if finished_summary(folder) is not None:
                continue
            folder.mkdir(parents=True, exist_ok=True)
            (folder / "config.json").write_text(json.dumps(run["config"], indent=1) + "\n")
            (folder / "summary.json").write_text(json.dumps(run["summary"], indent=1) + "\n")
