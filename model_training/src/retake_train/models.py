"""Generator (U-Net) and the spatial / temporal PatchGAN discriminators (Sec. 3.5).

The generator maps the 18-channel input of CONTRACT §2 (r_{t-2}, r_{t-1}, r_t, o_{t-2},
o_{t-1}, x_t) to a 3-channel frame in [-1, 1]; with ``residual`` it starts as the identity on
the transfer image x_t (a donor's real lower face on the target geometry) and learns what to
correct. It uses only ONNX-friendly ops: Conv, LeakyReLU,
InstanceNormalization / BatchNormalization, nearest Resize, Concat, Tanh, Log, Div, Clip.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

from .config import HISTORY, ModelConfig

IN_CHANNELS = 3 * (HISTORY + 1) + 3 * HISTORY + 3  # 18
OUT_CHANNELS = 3
R_T = slice(3 * HISTORY, 3 * HISTORY + 3)  # channels 6..8: the current composite r_t
X_T = slice(IN_CHANNELS - 3, IN_CHANNELS)  # channels 15..17: the current transfer image x_t
_ATANH_CLAMP = 0.999  # atanh(±1) is infinite; 0.999 still rounds to 0/255 after tanh


def _norm(kind: str, channels: int) -> nn.Module:
    if kind == "instance":
        return nn.InstanceNorm2d(channels, affine=True)
    if kind == "batch":
        return nn.BatchNorm2d(channels)
    if kind == "none":
        return nn.Identity()
    raise ValueError(f"unknown norm {kind!r} (expected instance, batch or none)")


def _conv_block(cin: int, cout: int, norm: str, k: int = 3, stride: int = 1) -> nn.Sequential:
    pad = (k - 1) // 2 if stride == 1 else (k - stride + 1) // 2
    return nn.Sequential(
        nn.Conv2d(cin, cout, k, stride, pad, bias=norm == "none"),
        _norm(norm, cout),
        nn.LeakyReLU(0.2, inplace=True),
    )


def level_channels(cfg: ModelConfig) -> list[int]:
    """Channels at each U-Net level 0..depth (level 0 = full resolution)."""
    return [min(cfg.base_channels * 2**i, cfg.max_channels) for i in range(cfg.depth + 1)]


class _Down(nn.Module):
    def __init__(self, cin: int, cout: int, cfg: ModelConfig) -> None:
        super().__init__()
        layers = [_conv_block(cin, cout, cfg.norm, k=4, stride=2)]
        layers += [_conv_block(cout, cout, cfg.norm) for _ in range(cfg.blocks_per_level)]
        self.body = nn.Sequential(*layers)

    def forward(self, x: Tensor) -> Tensor:
        return self.body(x)


class _Up(nn.Module):
    """Reduce channels with a 1x1 conv at the low resolution (cheap), upsample (nearest, no
    checkerboard), concatenate the skip, merge with 3x3 convs."""

    def __init__(self, cin: int, cskip: int, cfg: ModelConfig) -> None:
        super().__init__()
        self.reduce = _conv_block(cin, cskip, cfg.norm, k=1)
        merge = [_conv_block(2 * cskip, cskip, cfg.norm)]
        merge += [_conv_block(cskip, cskip, cfg.norm) for _ in range(cfg.blocks_per_level - 1)]
        self.merge = nn.Sequential(*merge)

    def forward(self, x: Tensor, skip: Tensor) -> Tensor:
        x = self.reduce(x)
        x = nn.functional.interpolate(x, scale_factor=2.0, mode="nearest")
        return self.merge(torch.cat([x, skip], dim=1))


class Generator(nn.Module):
    """U-Net encoder-decoder with skip connections: [B,18,C,C] -> [B,3,C,C] in [-1,1]."""

    def __init__(self, cfg: ModelConfig) -> None:
        super().__init__()
        self.cfg = cfg
        ch = level_channels(cfg)
        self.stem = nn.Sequential(
            nn.Conv2d(IN_CHANNELS, ch[0], 3, 1, 1), nn.LeakyReLU(0.2, inplace=True)
        )
        self.downs = nn.ModuleList(_Down(ch[i], ch[i + 1], cfg) for i in range(cfg.depth))
        self.ups = nn.ModuleList(_Up(ch[i + 1], ch[i], cfg) for i in reversed(range(cfg.depth)))
        self.head = nn.Conv2d(ch[0], OUT_CHANNELS, 3, 1, 1)
        if cfg.residual:
            # Start as the identity on x_t: outside the lower-face mask x_t equals the target,
            # inside it is the donor's real mouth (the `transfer` renderer).
            nn.init.zeros_(self.head.weight)
            nn.init.zeros_(self.head.bias)

    def forward(self, x: Tensor) -> Tensor:
        skips = [self.stem(x)]
        for down in self.downs:
            skips.append(down(skips[-1]))
        y = skips.pop()
        for up in self.ups:
            y = up(y, skips.pop())
        y = self.head(y)
        if self.cfg.residual:
            x_t = x[:, X_T].clamp(-_ATANH_CLAMP, _ATANH_CLAMP)
            # atanh(x) written with Log: the TorchScript ONNX exporter has no aten::atanh.
            y = y + 0.5 * torch.log((1.0 + x_t) / (1.0 - x_t))
        return torch.tanh(y)


class PatchDiscriminator(nn.Module):
    """PatchGAN (Isola et al. 2017): a grid of real/fake logits, one per overlapping patch."""

    def __init__(self, in_channels: int, cfg: ModelConfig) -> None:
        super().__init__()
        c = cfg.d_base_channels
        layers: list[nn.Module] = [nn.Conv2d(in_channels, c, 4, 2, 1), nn.LeakyReLU(0.2, True)]
        for _ in range(1, cfg.d_layers):
            c_next = min(c * 2, cfg.d_max_channels)
            layers.append(_conv_block(c, c_next, cfg.d_norm, k=4, stride=2))
            c = c_next
        c_next = min(c * 2, cfg.d_max_channels)
        layers += [
            nn.Conv2d(c, c_next, 4, 1, 1, bias=cfg.d_norm == "none"),
            _norm(cfg.d_norm, c_next),
            nn.LeakyReLU(0.2, True),
            nn.Conv2d(c_next, 1, 4, 1, 1),
        ]
        self.body = nn.Sequential(*layers)

    def forward(self, x: Tensor) -> Tensor:
        return self.body(x)


def spatial_discriminator(cfg: ModelConfig) -> PatchDiscriminator:
    """D_s(r_t, x): conditioned on the composite, 3 + 3 = 6 input channels (Eq. 7)."""
    return PatchDiscriminator(6, cfg)


def temporal_discriminator(cfg: ModelConfig) -> PatchDiscriminator:
    """D_t(r_{i-L..i}, Δ(x)): L+1 composites and L difference images, 9 + 6 = 15 ch (Eq. 8)."""
    return PatchDiscriminator(3 * (HISTORY + 1) + 3 * HISTORY, cfg)


def count_parameters(module: nn.Module) -> int:
    """Number of trainable parameters."""
    return sum(p.numel() for p in module.parameters() if p.requires_grad)
