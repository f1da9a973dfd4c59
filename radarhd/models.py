"""The RadarHD asymmetric U-Net (``UNet1``) and a family of cheaper variants from the same code.

With the default ``UNetConfig`` the network is the published one exactly (41 × 256 × 64 →
1 × 256 × 512, 17,511,617 parameters), with the original module names except the output layer:
the original wraps it (``outc.conv.weight`` / ``outc.conv.bias``), here it is ``outc`` itself, so
the published ``state_dict`` loads through ``radarhd.train.load_checkpoint``, which renames those
two keys (``radarhd predict --ckpt 120.pt_gen``). The variants change the width, the history
length and the cost of the three width-upsampling blocks ("head") that dominate the FLOPs at
256 × 512.

The network returns **logits**; apply ``torch.sigmoid`` for the original's output (the loss
uses the numerically stable logits form of the same BCE).
"""

from __future__ import annotations

import functools
import math
import sys
from dataclasses import asdict, dataclass

import torch
import torch.nn.functional as F
from torch import nn

from radarcore.data import DEFAULT_HISTORY
from radarcore.geometry import LIDAR_AZIMUTH_BINS, RADAR_AZIMUTH_BINS, RANGE_BINS

#: Subnormal floats flushed to zero in every process that builds a network, before PyTorch starts
#: its thread pool (threads inherit the setting; setting it later reaches only the calling thread).
#: Adam with weight decay leaves most unused weights of a trained network subnormal (976k of the
#: 1.09 M weights of a 45-minute ``cpu`` run), and x86 computes on subnormals ~10× slower: fp32
#: inference of that network ran at 2.5 frames/s, 25 with flushing. A flushed value is below
#: 1.2e-38 and changes no uint8 image.
FLUSH_DENORMAL = torch.set_flush_denormal(True)


@dataclass(frozen=True)
class UNetConfig:
    """Architecture of a RadarHD U-Net. Defaults = the published UNet1."""

    history: int = DEFAULT_HISTORY  #: earlier radar frames stacked with the current one
    width: int = 64  #: channels of the first block; the encoder doubles them per level (max 8×)
    head_width: int | None = None  #: channels of the width-upsampling blocks; None → width
    head_convs: int = 2  #: 3×3 convs per width-upsampling block (2 in the original)
    bilinear: bool = True
    #: how 64 azimuth columns become 512: ``bilinear`` (the original: three ×2 bilinear + conv blocks at
    #: 128, 256 and 512 columns) or ``shuffle`` (one conv at 64 columns to 8× the channels, rearranged
    #: into 8 columns each — sub-pixel convolution in width — then one conv at 512 columns)
    head: str = "bilinear"
    #: BatchNorm after the convolutions of the width-upsampling head (the original); False: conv +
    #: ReLU only there, so no normalisation runs on the full-resolution tensors
    head_norm: bool = True
    #: initialise the output bias to logit(prior), the label occupancy (≈ 0.009 in dataset_5);
    #: None keeps PyTorch's default init, as the original. Short CPU budgets need it: Adam moves a
    #: bias by about lr per step, so from logit 0 the output takes ~10⁵ steps to reach 1 %.
    output_prior: float | None = None

    def __post_init__(self) -> None:
        if self.history < 0:
            raise ValueError(f"history must be >= 0, got {self.history}")
        if self.width < 2 or self.width % 2:
            raise ValueError(f"width must be an even number >= 2, got {self.width}")
        if self.head_convs not in (1, 2):
            raise ValueError(f"head_convs must be 1 or 2, got {self.head_convs}")
        if self.head_width is not None and self.head_width < 1:
            raise ValueError(f"head_width must be >= 1, got {self.head_width}")
        if self.head not in ("bilinear", "shuffle"):
            raise ValueError(f"head must be 'bilinear' or 'shuffle', got {self.head!r}")
        if self.output_prior is not None and not 0 < self.output_prior < 1:
            raise ValueError(f"output_prior must be in (0, 1), got {self.output_prior}")

    @property
    def in_channels(self) -> int:
        return self.history + 1

    def to_dict(self) -> dict:
        return asdict(self)


#: Named variants. ``unet1`` is the published network; ``cpu`` is the recommended CPU variant.
PRESETS: dict[str, UNetConfig] = {
    "unet1": UNetConfig(),
    "half": UNetConfig(width=32),
    "cpu": UNetConfig(width=16, head_width=16, head_convs=1, output_prior=0.01),
    "cpu_shuffle": UNetConfig(width=16, head_width=8, head_convs=1, head="shuffle", output_prior=0.01),
    "cpu_lite": UNetConfig(width=16, head_width=8, head_convs=1, head_norm=False, output_prior=0.01),
    "tiny": UNetConfig(history=20, width=8, head_width=8, head_convs=1, output_prior=0.01),
}


def model_config(preset: str = "unet1", **overrides) -> UNetConfig:
    """A preset with optional field overrides (``None`` values are ignored)."""
    if preset not in PRESETS:
        raise ValueError(f"unknown model preset {preset!r}; choose one of {', '.join(PRESETS)}")
    fields = PRESETS[preset].to_dict()
    fields.update({k: v for k, v in overrides.items() if v is not None})
    return UNetConfig(**fields)


class DoubleConv(nn.Module):
    """(3×3 conv → BatchNorm → ReLU) × ``convs``; ``norm=False`` drops the BatchNorm."""

    def __init__(self, in_channels: int, out_channels: int, mid_channels: int | None = None,
                 convs: int = 2, norm: bool = True):
        super().__init__()
        mid_channels = mid_channels or out_channels
        layers: list[nn.Module] = []
        channels = [in_channels] + ([mid_channels] if convs == 2 else []) + [out_channels]
        for c_in, c_out in zip(channels[:-1], channels[1:], strict=True):
            layers += [nn.Conv2d(c_in, c_out, kernel_size=3, padding=1)]
            layers += [nn.BatchNorm2d(c_out)] if norm else []
            layers += [nn.ReLU(inplace=True)]
        self.double_conv = nn.Sequential(*layers)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.double_conv(x)


class Down(nn.Module):
    """Max-pool ×2 then DoubleConv."""

    def __init__(self, in_channels: int, out_channels: int):
        super().__init__()
        self.maxpool_conv = nn.Sequential(nn.MaxPool2d(2), DoubleConv(in_channels, out_channels))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.maxpool_conv(x)


class Up(nn.Module):
    """Upsample ×2, pad to the skip's size, concatenate (skip first), DoubleConv."""

    def __init__(self, in_channels: int, out_channels: int, bilinear: bool = True):
        super().__init__()
        if bilinear:
            self.up = nn.Upsample(scale_factor=2, mode="bilinear", align_corners=True)
            self.conv = DoubleConv(in_channels, out_channels, in_channels // 2)
        else:
            self.up = nn.ConvTranspose2d(in_channels, in_channels // 2, kernel_size=2, stride=2)
            self.conv = DoubleConv(in_channels, out_channels)

    def forward(self, x1: torch.Tensor, x2: torch.Tensor) -> torch.Tensor:
        x1 = self.up(x1)
        diff_y = x2.size(2) - x1.size(2)
        diff_x = x2.size(3) - x1.size(3)
        x1 = F.pad(x1, [diff_x // 2, diff_x - diff_x // 2, diff_y // 2, diff_y - diff_y // 2])
        return self.conv(torch.cat([x2, x1], dim=1))


class UpNoCat(nn.Module):
    """Bilinear ×2 in width only (range resolution is kept), then DoubleConv: the asymmetric head
    that turns 64 azimuth columns into 512. (The original's ``Up_nocat``.)"""

    def __init__(self, in_channels: int, out_channels: int, convs: int = 2, norm: bool = True):
        super().__init__()
        self.up = nn.Upsample(scale_factor=(1, 2), mode="bilinear", align_corners=True)
        self.conv = DoubleConv(in_channels, out_channels, in_channels, convs=convs, norm=norm)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.conv(self.up(x))


class WidthShuffle(nn.Module):
    """Sub-pixel convolution in width: a 3×3 conv to ``factor × out`` channels at the input's
    columns, each group of ``factor`` channels laid out as ``factor`` neighbouring columns, then a
    3×3 conv (BatchNorm, ReLU) at the full width. Range resolution is kept."""

    def __init__(self, in_channels: int, out_channels: int, factor: int = 8, norm: bool = True):
        super().__init__()
        self.factor = factor
        self.expand = nn.Sequential(nn.Conv2d(in_channels, out_channels * factor, kernel_size=3, padding=1),
                                    *([nn.BatchNorm2d(out_channels * factor)] if norm else []),
                                    nn.ReLU(inplace=True))
        self.conv = DoubleConv(out_channels, out_channels, convs=1, norm=norm)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        b, _, h, w = x.shape
        x = self.expand(x)
        x = x.reshape(b, -1, self.factor, h, w).permute(0, 1, 3, 4, 2).reshape(b, -1, h, w * self.factor)
        return self.conv(x)


class RadarHDUNet(nn.Module):
    """Radar history ``[B, history+1, 256, 64]`` in [0, 1] → logits ``[B, 1, 256, 512]``."""

    def __init__(self, config: UNetConfig = UNetConfig()):
        super().__init__()
        self.config = config
        w = config.width
        factor = 2 if config.bilinear else 1
        head = config.head_width or w
        self.inc = DoubleConv(config.in_channels, w)
        self.down1 = Down(w, 2 * w)
        self.down2 = Down(2 * w, 4 * w)
        self.down3 = Down(4 * w, 8 * w)
        self.down4 = Down(8 * w, 16 * w // factor)
        self.up1 = Up(16 * w, 8 * w // factor, config.bilinear)
        self.up2 = Up(8 * w, 4 * w // factor, config.bilinear)
        self.up3 = Up(4 * w, 2 * w // factor, config.bilinear)
        self.up4 = Up(2 * w, w, config.bilinear)
        if config.head == "shuffle":
            self.up5 = WidthShuffle(w, head, LIDAR_AZIMUTH_BINS // RADAR_AZIMUTH_BINS, config.head_norm)
        else:
            self.up5 = UpNoCat(w, head, config.head_convs, config.head_norm)
            self.up6 = UpNoCat(head, head, config.head_convs, config.head_norm)
            self.up7 = UpNoCat(head, head, config.head_convs, config.head_norm)
        self.outc = nn.Conv2d(head, 1, kernel_size=1)
        if config.output_prior is not None:
            nn.init.constant_(self.outc.bias, math.log(config.output_prior / (1 - config.output_prior)))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if x.dim() != 4 or x.shape[1:] != (self.config.in_channels, RANGE_BINS, RADAR_AZIMUTH_BINS):
            raise ValueError(f"expected input [B, {self.config.in_channels}, {RANGE_BINS}, "
                             f"{RADAR_AZIMUTH_BINS}], got {list(x.shape)}")
        x1 = self.inc(x)
        x2 = self.down1(x1)
        x3 = self.down2(x2)
        x4 = self.down3(x3)
        x5 = self.down4(x4)
        x = self.up1(x5, x4)
        x = self.up2(x, x3)
        x = self.up3(x, x2)
        x = self.up4(x, x1)
        x = self.up5(x) if self.config.head == "shuffle" else self.up7(self.up6(self.up5(x)))
        return self.outc(x)  # (B, 1, 256, 512) logits


@functools.cache
def cpu_supports_bf16() -> bool:
    """Whether this CPU runs bf16 matrix maths natively (AVX-512-BF16 or AMX-BF16, via oneDNN);
    asked once per process (``predict_images`` asks per batch)."""
    try:
        native = bool(torch.ops.mkldnn._is_mkldnn_bf16_supported())
    except (AttributeError, RuntimeError):
        return False
    return native and bool(_cpu_flags() & {"avx512_bf16", "amx_bf16"})


@functools.cache
def note_fp32_fallback() -> None:
    """One line on stderr, once per process, when a bf16 fast path was asked for and this CPU runs
    bf16 only by emulation (6–8× slower than fp32 on AVX2-only CPUs): fp32 is used instead."""
    print("note: this CPU has no native bf16 (AVX-512-BF16 or AMX-BF16); running fp32 (bf16 would be emulated, "
          "several times slower)", file=sys.stderr, flush=True)


def _cpu_flags() -> set[str]:
    try:
        with open("/proc/cpuinfo") as f:
            text = f.read()
    except OSError:
        return set()
    line = next((line for line in text.splitlines() if line.startswith("flags")), "")
    return set(line.partition(":")[2].split())


def build_model(config: UNetConfig) -> RadarHDUNet:
    return RadarHDUNet(config)


def count_parameters(model: nn.Module) -> int:
    return sum(p.numel() for p in model.parameters())


def conv_macs_per_frame(model: RadarHDUNet) -> int:
    """Multiply–accumulates of the convolutions for one input frame (the cost that matters)."""
    macs = 0

    def hook(module: nn.Conv2d, _inputs, output: torch.Tensor) -> None:
        nonlocal macs
        kh, kw = module.kernel_size
        macs += output[0].numel() * (module.in_channels // module.groups) * kh * kw

    handles = [m.register_forward_hook(hook) for m in model.modules() if isinstance(m, nn.Conv2d)]
    try:
        was_training = model.training
        model.eval()
        with torch.no_grad():
            model(torch.zeros(1, model.config.in_channels, RANGE_BINS, RADAR_AZIMUTH_BINS))
        model.train(was_training)
    finally:
        for h in handles:
            h.remove()
    return macs


OUTPUT_SHAPE = (1, RANGE_BINS, LIDAR_AZIMUTH_BINS)
