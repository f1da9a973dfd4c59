"""Two-stage training and the sim-to-real experiment runner on tiny datasets."""

import json

import numpy as np
import pytest

from radarapps.experiments.sim2real import (
    Sim2RealConfig,
    fraction_stretches,
    run_sim2real,
    stretch_share,
    verdict,
)
from radarcore.data import Predictions
from radarhd.train import TrainConfig, load_checkpoint, train
from tests.conftest import write_tiny_dataset

TINY = dict(model="tiny", history=4, width=4, head_width=4, batch_size=2)


def test_a_fraction_is_whole_walks_then_one_contiguous_stretch_to_the_sample():
    frames = {"a": list(range(10)), "b": list(range(30)), "c": list(range(100, 160))}
    assert fraction_stretches(frames, 0.1) == ["a"]
    assert fraction_stretches(frames, 0.25) == ["a", "b:0-15"]  # 25 of 100 frames: a, then b's first 15
    assert fraction_stretches(frames, 0.5) == ["a", "b", "c:100-110"]  # frame numbers, not positions
    assert fraction_stretches(frames, 1.0) == ["a", "b", "c"]
    assert fraction_stretches(frames, 0.0) == ["a:0-1"]  # never empty
    # with 4 frames of history a walk of n frames gives n - 4 samples (6 + 26 + 56 = 88): 25 % is 22 of
    # them, a's 6 and 16 of b's, whose stretch then spans 4 + 16 frames
    assert fraction_stretches(frames, 0.25, history=4) == ["a", "b:0-20"]
    assert stretch_share(frames, ["a", "b:0-20"], history=4) == pytest.approx(22 / 88)
    assert fraction_stretches(frames, 0.001, history=4) == ["a:0-5"]  # one sample: its history and itself
    for fraction in (0.03, 0.25, 0.5, 0.77):
        for history in (0, 4):
            specs = fraction_stretches(frames, fraction, history)
            assert stretch_share(frames, specs, history) == pytest.approx(fraction, abs=0.006)


def test_a_stretch_trains_on_its_frames_only_with_their_history_inside_it(tmp_path):
    from radarcore.data import DatasetError, RadarHDDataset, parse_stretch, sample_frames

    write_tiny_dataset(tmp_path, {"7": 30, "12": 30}, seed=1)
    dataset = RadarHDDataset.open(tmp_path)
    assert sample_frames(dataset, ["12:10-20"], history=4) == [("12", f) for f in range(14, 20)]
    assert sample_frames(dataset, ["7", "12:25-"], history=4) == [("7", f) for f in range(4, 30)] + [("12", 29)]
    assert parse_stretch("126:-900") == ("126", None, 900)
    for bad in ("12:10", "12:x-20", "12:20-10"):
        with pytest.raises(DatasetError, match="stretch"):
            parse_stretch(bad)
    config = TrainConfig(data=[str(tmp_path)], trajectories=["7:0-12"], val_trajectories=["12"], val_every=4,
                         max_samples=4, out=str(tmp_path / "run"), **TINY)
    train(config, progress=False)
    saved = json.loads((tmp_path / "run" / "config.json").read_text())
    assert saved["train_trajectories"] == ["7:0-12"]


def test_one_command_pretrains_then_fine_tunes(tmp_path):
    real, synthetic = tmp_path / "real", tmp_path / "syn"
    write_tiny_dataset(real, {"7": 30, "12": 30}, seed=1)
    write_tiny_dataset(synthetic, {"900": 30}, seed=2)
    out = tmp_path / "run"
    config = TrainConfig(data=[str(real)], val_trajectories=["12"], val_every=4, max_samples=6, out=str(out),
                         pretrain_data=[str(synthetic)], pretrain_samples=4, **TINY)
    summary = train(config, progress=False)
    pre = json.loads((out / "pretrain" / "config.json").read_text())
    assert pre["train_trajectories"] == ["900"] and pre["val_trajectories"] == []
    assert load_checkpoint(out / "pretrain" / "last.pt")["samples_seen"] == 4
    saved = json.loads((out / "config.json").read_text())
    assert saved["train"]["pretrain_data"] == [str(synthetic)]  # the schedule is in the saved config
    assert saved["init_from"]["checkpoint"] == str(out / "pretrain" / "last.pt")
    assert saved["init_from"]["samples_seen"] == 4 and saved["stages"]["pretrain"]["samples_seen"] == 4
    assert saved["train_trajectories"] == ["7"] and summary["samples_seen"] == 6
    with pytest.raises(ValueError, match="budget"):
        TrainConfig(data=[str(real)], pretrain_data=[str(synthetic)], out=str(tmp_path / "x")).pretrain_stage()


def test_runner_trains_every_arm_on_one_budget_and_reports_gains(tmp_path):
    real, synthetic = tmp_path / "real", tmp_path / "syn"
    write_tiny_dataset(real, {"1": 44, "2": 44, "3": 88, "9": 44}, seed=1)  # frames >= 40 are scored
    write_tiny_dataset(synthetic, {"900": 30, "901": 30}, seed=2)
    config = Sim2RealConfig(real_train=str(real), real_test=str(real), synthetic={"s": str(synthetic)},
                            fractions=[0.25, 1.0], val_trajectories=["9"], model="tiny", budget_samples=8,
                            batch_size=2, val_every=8, every=8, original=None, cfar_thresholds_db=[5.0],
                            seeds=[0], convergence_factor=None, workers=1, out=str(tmp_path / "exp"))
    report = run_sim2real(config, progress=False)
    arms = {a["name"]: a for a in report["arms"]}
    assert set(arms) == {"real 25%", "real 100%", "synthetic s", "sim2real s 25%", "sim2real s 100%"}
    # every arm with real validation is also scored with the cut its run chose there; zero-shot is not
    assert arms["synthetic s"]["probability_cut"] is None and "synthetic s cut" not in report["methods"]
    for name in ("real 25%", "sim2real s 100%"):
        cut = arms[name]["probability_cut"]
        assert cut == load_checkpoint(tmp_path / "exp" / name.replace(" ", "_") / "best.pt")["probability_cut"]
        assert arms[name]["cut_mhd_median_m"] == report["methods"][f"{name} cut"]["mhd_median_m"]
    folder = tmp_path / "exp" / "real_25%"
    raw, cut_image = (Predictions.open(folder / d) for d in ("pred_test", "pred_test_cut"))
    level = int(arms["real 25%"]["probability_cut"] * 255)
    for key in raw.keys():
        a, b = raw.image(*key), cut_image.image(*key)
        assert np.array_equal(b, np.where(a > level, a, 0))
    assert {g["output"] for g in report["gains"]} == {"raw", "cut"} and len(report["gains"]) == 4
    assert all(a["samples"] == 8 for a in arms.values())  # pretraining counts in the budget
    # 25 % of the pool's 24 + 24 + 68 labelled samples (tiny: 20 frames of history): walk 1, 5 samples of walk 2
    assert arms["real 25%"]["real_trajectories"] == ["1", "2:0-25"]
    assert arms["real 25%"]["real_share"] == pytest.approx(29 / 116)
    assert arms["real 100%"]["real_trajectories"] == ["1", "2", "3"]
    methods = report["methods"]
    for gain in report["gains"]:
        base, ours = methods[gain["against"]], methods[gain["arm"]]
        assert gain["chamfer_gain_m"] == pytest.approx(base["chamfer_median_m"] - ours["chamfer_median_m"])
        assert gain["mhd_gain_pct"] == pytest.approx(
            100 * (base["mhd_median_m"] - ours["mhd_median_m"]) / base["mhd_median_m"])
    zero = report["zero_shot"][0]
    assert zero["chamfer_best_cfar_over_arm"] == pytest.approx(
        methods["cfar_5dB"]["chamfer_median_m"] / methods["synthetic s"]["chamfer_median_m"])
    text = (tmp_path / "exp" / "sim2real.md").read_text()
    assert "| sim2real s 25% | real 25% |" in text and (tmp_path / "exp" / "sim2real_cdf.png").stat().st_size > 0
    again = run_sim2real(config, progress=False)  # finished arms are reused, not retrained
    assert again["methods"] == report["methods"]


def _capture_sim2real(monkeypatch, raise_after: BaseException | None = None):
    seen = {}

    def fake(config, progress=True):
        seen["config"] = config
        raise raise_after or ValueError("stopped by the test")

    monkeypatch.setattr("radarapps.experiments.sim2real.run_sim2real", fake)
    return seen


def test_sim2real_reads_a_toml_config_and_the_command_line_overrides_it(tmp_path, monkeypatch):
    from typer.testing import CliRunner

    from radarapps.hd_cli import app

    synthetic = tmp_path / "syn"
    synthetic.mkdir()
    config = tmp_path / "s2r.toml"
    config.write_text(f'budget_samples = 16\nfractions = [0.5, 1.0]\nlr = 0.01\nledger = "keep"\n\n'
                      f'[synthetic]\ns = "{synthetic}"\n')
    seen = _capture_sim2real(monkeypatch)
    result = CliRunner().invoke(app, ["sim2real", "--config", str(config), "--budget-samples", "8",
                                      "--thresholds", "3,5", "--ledger", "none"])
    assert result.exit_code == 2 and "stopped by the test" in result.output
    resolved = seen["config"]
    assert resolved.budget_samples == 8 and resolved.cfar_thresholds_db == [3.0, 5.0]  # the command line wins
    assert resolved.ledger is None
    assert resolved.fractions == [0.5, 1.0] and resolved.lr == 0.01 and resolved.synthetic == {"s": str(synthetic)}
    assert resolved.every == Sim2RealConfig.model_fields["every"].default  # neither: the model's default
    # without a file, the defaults are Sim2RealConfig's, thresholds as floats as the command line gives them
    CliRunner().invoke(app, ["sim2real", "--synthetic", f"s={synthetic}"])
    assert seen["config"] == Sim2RealConfig(synthetic={"s": str(synthetic)})
    assert json.loads(seen["config"].model_dump_json())["cfar_thresholds_db"] == [1.0, 2.0, 3.0, 4.0, 5.0, 6.0,
                                                                                   7.0, 8.0]


def test_sim2real_config_errors_and_interrupts(tmp_path, monkeypatch):
    from typer.testing import CliRunner

    from radarapps.hd_cli import app

    config = tmp_path / "s2r.toml"
    config.write_text('budget = 10\n')
    result = CliRunner().invoke(app, ["sim2real", "--config", str(config)])
    assert result.exit_code == 2
    assert f"radarhd: --config {config}: unknown key 'budget'; Sim2RealConfig has" in result.output
    _capture_sim2real(monkeypatch, KeyboardInterrupt())
    (tmp_path / "syn").mkdir()
    result = CliRunner().invoke(app, ["sim2real", "--synthetic", f"s={tmp_path / 'syn'}"])
    assert result.exit_code == 130
    assert "interrupted: finished arms are kept; rerun the same command to continue" in result.output


def _rows(shift_by_traj: dict[str, float], frames: int = 30, methods=("real a", "sim a"), seed: int = 0):
    """Scores of two methods on the same frames: the second better by ``shift`` metres on trajectory t."""
    import numpy as np

    from radarcore.metrics import FrameScore

    rng = np.random.default_rng(seed)
    rows = []
    for traj, shift in shift_by_traj.items():
        for frame in range(frames):
            base = rng.uniform(0.3, 0.6)
            noise = rng.normal(0, 0.02)
            rows.append(FrameScore(traj, frame, methods[0], base, base, 100, 100))
            rows.append(FrameScore(traj, frame, methods[1], base - shift + noise, base - shift + noise, 100, 100))
    return rows


def test_paired_gain_interval_resolves_a_real_shift_and_not_noise():
    from radarapps.experiments.sim2real import paired_gain

    shifted = paired_gain(_rows({"1": 0.1, "2": 0.12, "3": 0.08, "4": 0.1}), ["real a"], ["sim a"], 500)
    assert shifted["chamfer_paired_gain_m"] == pytest.approx(0.1, abs=0.01)
    low, high = shifted["chamfer_paired_gain_ci_m"]
    assert 0 < low < 0.1 < high and shifted["chamfer_resolved"] and shifted["paired_trajectories"] == 4
    noise = paired_gain(_rows({"1": 0.05, "2": -0.05, "3": 0.04, "4": -0.04}), ["real a"], ["sim a"], 500)
    low, high = noise["mhd_paired_gain_ci_m"]
    assert low < 0 < high and not noise["mhd_resolved"]


def test_seeds_average_per_frame_before_the_difference():
    from radarapps.experiments.sim2real import paired_gain

    rows = _rows({"1": 0.2, "2": 0.2}, methods=("real a seed 0", "sim a seed 0"), seed=1)
    rows += _rows({"1": 0.0, "2": 0.0}, methods=("real a seed 1", "sim a seed 1"), seed=2)
    both = paired_gain(rows, ["real a seed 0", "real a seed 1"], ["sim a seed 0", "sim a seed 1"], 200)
    assert both["chamfer_paired_gain_m"] == pytest.approx(0.1, abs=0.01) and both["paired_frames"] == 60


def test_several_seeds_train_every_arm_per_seed(tmp_path):
    real = tmp_path / "real"
    write_tiny_dataset(real, {"1": 44, "2": 44, "9": 44}, seed=1)
    config = Sim2RealConfig(real_train=str(real), real_test=str(real), synthetic={}, fractions=[1.0],
                            val_trajectories=["9"], model="tiny", budget_samples=4, batch_size=2, val_every=8,
                            every=8, original=None, cfar_thresholds_db=[], seeds=[0, 1], workers=1,
                            out=str(tmp_path / "exp"))
    report = run_sim2real(config, progress=False)
    names = {"real 100% seed 0", "real 100% seed 1", "real 100% x2 budget seed 0"}
    assert {a["name"] for a in report["arms"]} == names and report["complete"]
    assert (tmp_path / "exp" / "seed0" / "real_100%" / "last.pt").exists()
    assert (tmp_path / "exp" / "seed1" / "real_100%" / "last.pt").exists()
    longer = {a["name"]: a for a in report["arms"]}["real 100% x2 budget seed 0"]
    assert longer["samples"] == 8 and longer["kind"] == "convergence"
    methods = report["methods"]
    for check in report["convergence"]:  # raw and cut: the change against seed 0, the range over both seeds
        suffix = "" if check["output"] == "raw" else " cut"
        seeds = [methods[f"real 100%{suffix} seed {s}"]["chamfer_median_m"] for s in (0, 1)]
        assert check["chamfer_change_m"] == pytest.approx(
            seeds[0] - methods[f"real 100% x2 budget{suffix} seed 0"]["chamfer_median_m"])
        assert check["chamfer_seed_range_m"] == pytest.approx(max(seeds) - min(seeds))
        assert check["converged"] == (abs(check["chamfer_change_m"]) <= check["chamfer_seed_range_m"]
                                      and abs(check["mhd_change_m"]) <= check["mhd_seed_range_m"])
    assert {c["output"] for c in report["convergence"]} == {"raw", "cut"}


class _MinuteClock:
    """``time`` for the runner: each ``monotonic()`` reading is a minute after the one before."""

    def __init__(self):
        import time

        self.now, self.perf_counter = 0.0, time.perf_counter

    def monotonic(self) -> float:
        self.now += 60.0
        return self.now


def test_a_session_cap_reports_the_finished_arms_and_a_rerun_goes_on(tmp_path, monkeypatch):
    real = tmp_path / "real"
    write_tiny_dataset(real, {"1": 44, "2": 44, "9": 44}, seed=1)
    common = dict(real_train=str(real), real_test=str(real), synthetic={}, fractions=[0.5, 1.0],
                  val_trajectories=["9"], model="tiny", budget_samples=4, batch_size=2, val_every=8, every=8,
                  original=None, cfar_thresholds_db=[], seeds=[0], convergence_factor=None, workers=1,
                  out=str(tmp_path / "exp"))
    # the cap counts from the command's start: read at the start, 1 min before the first arm, 2 before the second
    monkeypatch.setattr("radarapps.experiments.sim2real.time", _MinuteClock())
    partial = run_sim2real(Sim2RealConfig(**common, session_minutes=1.5), progress=False)
    monkeypatch.undo()
    assert not partial["complete"] and partial["pending"] == ["real 100%"]
    assert [a["name"] for a in partial["arms"]] == ["real 50%"]
    text = (tmp_path / "exp" / "sim2real.md").read_text()
    assert "**Partial report**: 1 arms finished, 1 pending (real 100%)" in text
    first = (tmp_path / "exp" / "real_50%" / "last.pt").stat().st_mtime_ns
    full = run_sim2real(Sim2RealConfig(**common), progress=False)
    assert full["complete"] and [a["name"] for a in full["arms"]] == ["real 50%", "real 100%"]
    assert (tmp_path / "exp" / "real_50%" / "last.pt").stat().st_mtime_ns == first  # reused, not retrained
    assert full["methods"]["real 50%"] == partial["methods"]["real 50%"]


def test_verdict_says_resolved_only_when_the_interval_excludes_zero():
    gain = {"arm": "sim2real s 5%", "against": "real 5%", "output": "cut", "fraction": 0.05, "seeds": 3,
            "seeds_against": 3, "chamfer_paired_gain_m": 0.05, "chamfer_paired_gain_ci_m": [0.01, 0.09],
            "mhd_paired_gain_m": -0.02, "mhd_paired_gain_ci_m": [-0.06, 0.01]}
    text = verdict(gain)
    assert "a Chamfer gain of +0.050 m is resolved (+0.010 … +0.090)" in text
    assert "no MHD gain is resolved (-0.060 … +0.010 m spans 0)" in text and text.startswith("**5 % real, cut")
    gain["mhd_paired_gain_ci_m"] = [-0.06, -0.01]
    assert "a MHD loss of -0.020 m is resolved" in verdict(gain)


def test_twins_pretrain_only_on_trajectories_outside_the_real_fractions_and_validation(tmp_path):
    """A synthetic set of twins (trajectories named like real ones) never pretrains on the twin of a
    trajectory that a real fraction fine-tunes on, that validates or that tests; other synthetic sets
    train on all."""
    from radarapps.experiments.sim2real import plan_arms, twins_outside

    real, test, twins, office = tmp_path / "real", tmp_path / "test", tmp_path / "twins", tmp_path / "office"
    write_tiny_dataset(real, {"1": 44, "2": 44, "3": 88, "9": 44}, seed=1)
    write_tiny_dataset(test, {"50": 44}, seed=4)
    write_tiny_dataset(twins, {"1": 44, "2": 44, "3": 44, "9": 44, "50": 44}, seed=2)  # 50: a test trajectory
    write_tiny_dataset(office, {"900": 30}, seed=3)
    config = Sim2RealConfig(real_train=str(real), real_test=str(test), synthetic={"twins": str(twins),
                                                                                  "office": str(office)},
                            fractions=[0.25], val_trajectories=["9"], model="tiny", budget_samples=8,
                            out=str(tmp_path / "exp"))
    arms = {arm.name: arm for arm in plan_arms(config)}
    assert arms["real 25%"].real_trajectories == ["1", "2:0-25"]  # a stretch of 2 keeps 2's twin out too
    assert arms["sim2real twins 25%"].runs[0].trajectories == ["3"]
    assert arms["synthetic twins"].runs[0].trajectories == ["3"]
    assert arms["sim2real office 25%"].runs[0].trajectories is None
    with pytest.raises(ValueError, match="every trajectory is a twin"):
        twins_outside(str(twins), {"1", "2", "3", "9", "50"})


def test_shared_pretraining_budgets_per_fraction_and_a_doubling_run_for_every_arm(tmp_path):
    real, synthetic = tmp_path / "real", tmp_path / "syn"
    write_tiny_dataset(real, {"1": 44, "2": 44, "3": 88, "9": 44}, seed=1)
    write_tiny_dataset(synthetic, {"900": 30, "901": 30}, seed=2)
    config = Sim2RealConfig(real_train=str(real), real_test=str(real), synthetic={"s": str(synthetic)},
                            fractions=[0.25, 1.0], budgets={0.25: 4}, val_trajectories=["9"], model="tiny",
                            budget_samples=6, pretrain_samples=4, batch_size=2, val_every=8, every=8, original=None,
                            cfar_thresholds_db=[5.0], seeds=[0], convergence_factor=2.0, convergence_arms="every",
                            bootstrap=100, workers=1, out=str(tmp_path / "exp"))
    report = run_sim2real(config, progress=False)
    arms = {a["name"]: a for a in report["arms"]}
    # one pretraining, shared: it is the zero-shot arm, and each sim2real arm fine-tunes its fraction's budget
    assert arms["synthetic s"]["samples"] == 4 and arms["synthetic s"]["checkpoint"].endswith("pretrain_s/last.pt")
    assert arms["real 25%"]["samples"] == 4 and arms["real 100%"]["samples"] == 6
    assert arms["sim2real s 25%"]["samples"] == 4 + 4 and arms["sim2real s 100%"]["samples"] == 4 + 6
    # the doubling runs: every family, the sim2real ones from the same pretraining
    assert arms["sim2real s 25% x2 budget"]["samples"] == 4 + 8 and arms["synthetic s x2 budget"]["samples"] == 8
    checked = {(c["against"], c["output"]) for c in report["convergence"]}
    assert {("real 25%", "raw"), ("real 25% cut", "cut"), ("sim2real s 100%", "raw"), ("synthetic s", "raw")} <= checked
    assert all(c["converged"] is None for c in report["convergence"])  # one seed: no seed range to judge by
    # the saving factor against real-only at each reference fraction, per metric and output
    assert {(s["reference_fraction"], s["metric"], s["output"]) for s in report["savings"]} == {
        (f, m, o) for f in (0.25, 1.0) for m in ("chamfer", "mhd") for o in ("raw", "cut")}
    assert (tmp_path / "exp" / "sim2real_curve.png").exists()
    assert "saving factor" in (tmp_path / "exp" / "sim2real.md").read_text()


def test_the_data_efficiency_config_plans_the_curve_it_describes(tmp_path, shared_data):
    """``configs/data_efficiency.toml`` is a valid config; on the shipped training walks it plans the
    36 arms and 804,000 samples its comment states, and 1 % real is one stretch of one walk."""
    import tomllib
    from pathlib import Path

    from radarapps.experiments.sim2real import plan_seeded_arms, remaining_samples

    path = Path(__file__).resolve().parents[3] / "configs" / "data_efficiency.toml"
    write_tiny_dataset(tmp_path / "syn", {"900": 2})
    fields = tomllib.loads(path.read_text()) | {"synthetic": {"dr": str(tmp_path / "syn")},
                                                 "real_train": str(shared_data / "radarhd_dataset5" / "train"),
                                                 "out": str(tmp_path / "exp")}
    arms = plan_seeded_arms(Sim2RealConfig(**fields))
    assert len(arms) == 36 and remaining_samples(arms) == 804_000
    one = next(a for a in arms if a.name == "real 1% seed 0")
    assert len(one.real_trajectories) == 1 and ":" in one.real_trajectories[0]
    assert one.real_share == pytest.approx(0.01, abs=0.001)


def test_a_finished_run_of_other_settings_is_refused_not_reused(tmp_path):
    from radarcore.data import DatasetError
    from radarhd.train import run_or_resume

    write_tiny_dataset(tmp_path / "data", {"7": 24, "12": 24}, seed=1)
    config = TrainConfig(data=[str(tmp_path / "data")], val_trajectories=["12"], val_every=4, max_samples=4,
                         out=str(tmp_path / "run"), **TINY)
    assert run_or_resume(config, progress=False)["samples_seen"] == 4
    assert run_or_resume(config, progress=False)["samples_seen"] == 4  # the same settings: read back
    with pytest.raises(ValueError, match="max_samples: 4 there, 8 now"):
        run_or_resume(config.model_copy(update={"max_samples": 8}), progress=False)
    with pytest.raises(DatasetError, match="whole walks"):
        train(config.model_copy(update={"val_trajectories": ["12:0-10"], "out": str(tmp_path / "b")}),
              progress=False)


def test_the_ledger_keeps_finished_arms_across_a_fresh_checkout(tmp_path):
    """Arms recorded in the ledger are not retrained when their run folders are gone, report the same
    figures, and a new arm fine-tunes from the ledger's published pretraining."""
    import shutil

    real, synthetic = tmp_path / "real", tmp_path / "syn"
    write_tiny_dataset(real, {"1": 44, "2": 44, "3": 88, "9": 44}, seed=1)
    write_tiny_dataset(synthetic, {"900": 30, "901": 30}, seed=2)
    exp, ledger = tmp_path / "exp", tmp_path / "ledger"
    common = dict(real_train=str(real), real_test=str(real), synthetic={"s": str(synthetic)}, val_trajectories=["9"],
                  model="tiny", budget_samples=4, pretrain_samples=4, batch_size=2, val_every=8, every=8,
                  original=None, cfar_thresholds_db=[5.0], seeds=[0], convergence_factor=None, bootstrap=100,
                  workers=1, out=str(exp), ledger=str(ledger))
    first = run_sim2real(Sim2RealConfig(**common, fractions=[0.25]), progress=False)
    # pretraining first, then each fraction's real-only arm beside its sim2real arm
    assert [a["name"] for a in first["arms"]] == ["synthetic s", "real 25%", "sim2real s 25%"]
    assert {p.name for p in ledger.iterdir()} == {
        "pretrain_s.json", "pretrain_s_frames.csv", "pretrain_s", "real_25%.json", "real_25%_frames.csv",
        "sim2real_s_25%.json", "sim2real_s_25%_frames.csv"}
    fine_tuning = json.loads((exp / "sim2real_s_25%" / "config.json").read_text())
    assert fine_tuning["init_from"]["checkpoint"] == str(ledger / "pretrain_s")
    shutil.rmtree(exp)  # a fresh checkout: the ledger is all that is left, not even the synthetic data
    shutil.rmtree(synthetic)
    again = run_sim2real(Sim2RealConfig(**common, fractions=[0.25]), progress=False)
    assert again["methods"] == first["methods"] and again["gains"] == first["gains"]
    assert not list(exp.rglob("*.pt")) and not list(exp.rglob("pred_test"))  # nothing was trained or predicted
    more = run_sim2real(Sim2RealConfig(**common, fractions=[0.25, 1.0]), progress=False)
    assert not (exp / "pretrain_s" / "last.pt").exists()  # the pretraining came from the ledger
    assert (exp / "sim2real_s_100%" / "best.pt").exists()
    assert json.loads((exp / "sim2real_s_100%" / "config.json").read_text())["init_from"]["checkpoint"] == \
        str(ledger / "pretrain_s")
    assert more["methods"]["real 25%"] == first["methods"]["real 25%"]
    with pytest.raises(ValueError, match=r"records arm 'real 25%' trained with other settings \(max_samples: 4 there"):
        run_sim2real(Sim2RealConfig(**common | {"budget_samples": 6}, fractions=[0.25]), progress=False)
    with pytest.raises(ValueError, match=r"'synthetic s' was scored on .*'frames': 9,.* this report scores "
                                         r".*'frames': 6,"):
        run_sim2real(Sim2RealConfig(**common | {"every": 16}, fractions=[0.25]), progress=False)
    # fine-tunings are tied to the weights they started from, and those weights must be there
    weights = ledger / "pretrain_s" / "model.pt"
    original = weights.read_bytes()
    weights.write_bytes(original + b"\0")
    with pytest.raises(ValueError, match=r"'sim2real s 25%' fine-tuned from .*pretrain_s with sha256"):
        run_sim2real(Sim2RealConfig(**common, fractions=[0.25]), progress=False)
    weights.unlink()
    with pytest.raises(FileNotFoundError, match="the pretraining weights of .*pretrain_s.json are missing"):
        run_sim2real(Sim2RealConfig(**common, fractions=[0.25]), progress=False)
    with pytest.raises(ValueError, match="ledger needs pretrain_samples"):
        Sim2RealConfig(**common | {"pretrain_samples": None}, fractions=[0.25])
