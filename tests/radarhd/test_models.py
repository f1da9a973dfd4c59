import pytest
import torch

from radarhd.models import PRESETS, RadarHDUNet, UNetConfig, build_model, conv_macs_per_frame, count_parameters

UNET1_PARAMETERS = 17_511_617  # the published UNet1(41, 1, bilinear=True)
UNET1_GFLOP = 54.5  # 2 × multiply–accumulates per frame, conventions / brief
GFLOP_TOL = 0.05


def test_unet1_parameter_count_and_flops():
    model = build_model(UNetConfig())
    assert count_parameters(model) == UNET1_PARAMETERS
    assert 2 * conv_macs_per_frame(model) / 1e9 == pytest.approx(UNET1_GFLOP, abs=GFLOP_TOL)


def test_unet1_keeps_original_module_names():
    names = set(build_model(UNetConfig()).state_dict())
    for key in ("inc.double_conv.0.weight", "down4.maxpool_conv.1.double_conv.4.running_var",
                "up1.conv.double_conv.0.weight", "up7.conv.double_conv.3.weight", "outc.weight"):
        assert key in names


@pytest.mark.parametrize("preset", list(PRESETS))
def test_shapes(preset):
    model = build_model(PRESETS[preset]).eval()
    with torch.no_grad():
        y = model(torch.rand(1, model.config.in_channels, 256, 64))
    assert y.shape == (1, 1, 256, 512)


def test_cpu_variant_is_at_least_20x_cheaper():
    ratio = conv_macs_per_frame(build_model(PRESETS["unet1"])) / conv_macs_per_frame(build_model(PRESETS["cpu"]))
    assert ratio >= 20


def test_bad_input_shape_is_an_error():
    model = RadarHDUNet(UNetConfig(history=4, width=4, head_width=4, head_convs=1))
    with pytest.raises(ValueError, match=r"expected input \[B, 5, 256, 64\]"):
        model(torch.rand(1, 41, 256, 64))


def test_bad_config_is_an_error():
    with pytest.raises(ValueError, match="width"):
        UNetConfig(width=3)
    with pytest.raises(ValueError, match="head_convs"):
        UNetConfig(head_convs=3)
