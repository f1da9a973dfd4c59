"""The CPU fast path and the recipe of short runs: uint8 samples in memory, bf16 autocast +
channels_last, the one-cycle schedule, the width sub-pixel head, and the probability cut chosen on
validation, stored in the checkpoint and applied by predict."""

import numpy as np
import pytest
import torch
from PIL import Image
from typer.testing import CliRunner

from radarapps.hd_cli import app
from radarcore.data import HistorySamples, InMemorySamples, RadarHDDataset, prediction_filename
from radarhd.losses import radarhd_loss
from radarhd.models import PRESETS, UNetConfig, WidthShuffle, build_model
from radarhd.predict import PROBABILITY_CUTS, predict_images, prepare_model
from radarhd.train import TrainConfig, cpu_supports_bf16, load_checkpoint, model_from_checkpoint, onecycle_lr, train

#: bf16 keeps 8 bits of mantissa: a loss of O(1) agrees with fp32 to well under 1 %
BF16_LOSS_RTOL = 1e-2
TINY = dict(model="tiny", history=4, width=4, head_width=4)


def test_samples_in_memory_equal_the_decoded_ones(tiny_dataset):
    samples = HistorySamples(RadarHDDataset.open(tiny_dataset), history=4)
    memory = InMemorySamples(samples)
    assert len(memory) == len(samples) == (45 - 4) + (43 - 4)
    x, y = memory.batch([0, 40, len(samples) - 1])
    assert x.dtype == np.uint8 and y.dtype == np.uint8 and x.shape == (3, 5, 256, 64) and y.shape == (3, 1, 256, 512)
    for k in (0, 17, 40, len(samples) - 1):
        xs, ys = samples[k]
        xm, ym = memory[k]
        assert np.array_equal(xs, xm) and np.array_equal(ys, ym)
    assert memory.nbytes == 88 * 256 * 64 + len(samples) * 256 * 512 // 8


def test_onecycle_schedule_closed_form():
    peak, total = 2e-3, 1000
    assert onecycle_lr(0, total, peak) == pytest.approx(peak / 25)
    assert onecycle_lr(300, total, peak) == pytest.approx(peak)
    assert onecycle_lr(150, total, peak) == pytest.approx((peak / 25 + peak) / 2)  # cosine midpoint
    assert onecycle_lr(total, total, peak) == pytest.approx(peak / 1e4)
    curve = [onecycle_lr(s, total, peak) for s in range(total + 1)]
    assert all(np.diff(curve[:301]) >= 0) and all(np.diff(curve[300:]) <= 0)


@pytest.mark.skipif(not cpu_supports_bf16(), reason="this CPU has no native bf16 (AVX-512-BF16 / AMX)")
def test_bf16_channels_last_loss_is_within_tolerance_of_fp32(np_rng):
    torch.manual_seed(0)
    model = build_model(PRESETS["cpu"]).eval()
    x = torch.from_numpy(np_rng.random((2, 41, 256, 64), dtype=np.float32))
    y = torch.from_numpy((np_rng.random((2, 1, 256, 512)) > 0.99).astype(np.float32))
    with torch.no_grad():
        reference = float(radarhd_loss(model(x), y))
        fast = model.to(memory_format=torch.channels_last)
        with torch.autocast("cpu", dtype=torch.bfloat16):
            logits = fast(x.contiguous(memory_format=torch.channels_last))
        assert logits.dtype == torch.bfloat16
        assert float(radarhd_loss(logits, y)) == pytest.approx(reference, rel=BF16_LOSS_RTOL)


@pytest.mark.skipif(not cpu_supports_bf16(), reason="this CPU has no native bf16 (AVX-512-BF16 / AMX)")
def test_bf16_inference_images_are_within_two_levels_of_fp32(np_rng):
    """predict's default on this CPU (bf16 autocast, channels_last) against fp32 throughout, on a
    network whose output spans a range of levels (output weights ×30, bias 0)."""
    torch.manual_seed(0)
    model = build_model(PRESETS["cpu"])
    torch.nn.init.zeros_(model.outc.bias)
    model.outc.weight.data *= 30
    x = np_rng.random((2, 41, 256, 64), dtype=np.float32)
    reference = predict_images(prepare_model(model, "cpu", fast=False), x, fast=False)
    fast = predict_images(prepare_model(model, "cpu", fast=True), x, fast=True)
    assert int(reference.max()) - int(reference.min()) >= 10  # the comparison sees a range, not one level
    diff = np.abs(reference.astype(int) - fast.astype(int))
    assert diff.max() <= 2 and diff.mean() < 0.1


def test_width_shuffle_lays_channel_groups_out_as_columns():
    """Channel c·8 + j of column w becomes channel c of column 8·w + j."""
    block = WidthShuffle(2, 3, factor=8)
    block.expand, block.conv = torch.nn.Identity(), torch.nn.Identity()
    b, h, w = 1, 2, 4
    c, j, col = torch.meshgrid(torch.arange(3), torch.arange(8), torch.arange(w), indexing="ij")
    code = (100 * c + 10 * j + 1000 * col).float()  # [3, 8, w]
    x = code.reshape(1, 24, 1, w).expand(b, 24, h, w).contiguous()
    out = block(x)
    assert out.shape == (b, 3, h, 8 * w)
    expected = torch.tensor([[100 * cc + 10 * (k % 8) + 1000 * (k // 8) for k in range(8 * w)] for cc in range(3)])
    assert torch.equal(out[0, :, 0], expected.float())


def test_shuffle_preset_keeps_the_io_of_the_published_network():
    model = build_model(PRESETS["cpu_shuffle"])
    assert model(torch.zeros(1, 41, 256, 64)).shape == (1, 1, 256, 512)
    assert not hasattr(model, "up6") and PRESETS["unet1"] == UNetConfig()  # UNet1 itself unchanged


def test_probability_cut_chosen_on_validation_is_stored_and_applied(tiny_dataset, tmp_path):
    out = tmp_path / "run"
    summary = train(TrainConfig(data=[str(tiny_dataset)], out=str(out), batch_size=2, val_trajectories=["12"],
                                val_every=3, max_samples=8, **TINY), progress=False)
    checkpoint = load_checkpoint(out / "last.pt")
    cut = checkpoint["probability_cut"]
    assert cut in PROBABILITY_CUTS and summary["probability_cut"]["last.pt"]["probability_cut"] == cut
    table = checkpoint["probability_cut_choice"]["table"]
    assert min(table, key=lambda r: r["chamfer_median_m"] + r["mhd_median_m"])["cut"] == cut
    runner = CliRunner()
    for flags, expect_cut in (([], cut), (["--raw"], None)):
        pred = tmp_path / ("raw" if flags else "cut")
        result = runner.invoke(app, ["predict", "--ckpt", str(out / "last.pt"), "--data", str(tiny_dataset),
                                     "--trajs", "12", "--every", "20", "--out", str(pred), *flags])
        assert result.exit_code == 0, result.output
        model = model_from_checkpoint(checkpoint).eval()
        ds = RadarHDDataset.open(tiny_dataset)
        from radarcore.data import history_stack

        x = history_stack(ds.radar_stack("12"), 4, 4)[None]
        expected = predict_images(model, x, "cpu", expect_cut)[0]
        written = np.asarray(Image.open(pred / prediction_filename(checkpoint["epoch"], "12", 4)))
        assert np.array_equal(written, expected)
        if expect_cut:
            assert written[written > 0].min(initial=255) > int(expect_cut * 255)


def test_metrics_also_go_to_tensorboard(tiny_dataset, tmp_path):
    pytest.importorskip("tensorboard")
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    out = tmp_path / "run"
    train(TrainConfig(data=[str(tiny_dataset)], out=str(out), batch_size=2, val_trajectories=["12"], val_every=5,
                      max_samples=24, **TINY), progress=False)
    events = EventAccumulator(str(out / "tensorboard"))
    events.Reload()
    assert {"loss/train", "lr", "loss/validation"} <= set(events.Tags()["scalars"])
    csv_rows = [r.split(",") for r in (out / "loss.csv").read_text().splitlines()[1:] if r.split(",")[4] == ""]
    logged = events.Scalars("loss/train")
    assert len(logged) == len(csv_rows)
    assert logged[0].value == pytest.approx(float(csv_rows[0][3]), rel=1e-5)


def test_lite_preset_has_no_normalisation_in_the_width_head():
    model = build_model(PRESETS["cpu_lite"])
    head = [model.up5, model.up6, model.up7]
    assert not any(isinstance(m, torch.nn.BatchNorm2d) for block in head for m in block.modules())
    assert any(isinstance(m, torch.nn.BatchNorm2d) for m in model.up4.modules())  # the U-Net itself keeps it
    assert model(torch.zeros(1, 41, 256, 64)).shape == (1, 1, 256, 512)
    assert UNetConfig().head_norm and build_model(UNetConfig(width=4, history=2)).up7.conv.double_conv[1].eps > 0
