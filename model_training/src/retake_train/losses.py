"""The recurrent unroll (Eq. 6), the discriminator inputs (Eq. 7-9) and the losses (Eq. 5).

Shapes: a batch of windows is ``r, x, f: [B, T, 3, C, C]`` in [-1, 1] (composite, transfer
image, target) and ``w: [B, T, 1, C, C]``
(the mouth weight), with ``T = L + 1 = 3`` steps; step ``l`` renders frame ``i - L + l``.

Adversarial losses use the paper's log-loss as BCE-with-logits, the generator side in its
non-saturating form (``-log D(fake)``); ``gan_mode="lsgan"`` switches to least squares.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from .config import HISTORY


def generator_input(r: Tensor, x: Tensor, outputs: list[Tensor], step: int,
                    history: int = HISTORY) -> Tensor:
    """The 18-channel input c_{i,l} of step ``step`` (CONTRACT §2 layout, Eq. 6 plus x_t).

    Slots ``r_{t-k}`` for ``k = history..0`` hold ``r[:, step - k]`` when ``step - k >= 0``,
    zeros otherwise; slots ``o_{t-k}`` for ``k = history..1`` hold ``outputs[step - k]`` when it
    exists, zeros otherwise; the last slot holds the current transfer image ``x[:, step]``.
    Future composites never appear.
    """
    zeros = torch.zeros_like(r[:, 0])
    slots = [r[:, step - k] if step - k >= 0 else zeros for k in range(history, -1, -1)]
    slots += [outputs[step - k] if step - k >= 0 else zeros for k in range(history, 0, -1)]
    slots.append(x[:, step])
    return torch.cat(slots, dim=1)


class Unroll(nn.Module):
    """Runs the shared generator over the T steps of a window: r, x [B,T,3,C,C] -> [B,T,3,C,C].

    One module (one forward call) so that DistributedDataParallel sees a single forward per
    backward. With ``detach_history`` the fed-back outputs carry no gradient.
    """

    def __init__(self, generator: nn.Module, detach_history: bool = False) -> None:
        super().__init__()
        self.generator = generator
        self.detach_history = detach_history

    def forward(self, r: Tensor, x: Tensor) -> Tensor:
        outputs: list[Tensor] = []
        for step in range(r.shape[1]):
            fed = [o.detach() for o in outputs] if self.detach_history else outputs
            outputs.append(self.generator(generator_input(r, x, fed, step)))
        return torch.stack(outputs, dim=1)


def reconstruction_loss(o: Tensor, f: Tensor, w: Tensor) -> Tensor:
    """L_r (Eq. 6): mouth-weighted L1, the mean over pixels of each step summed over steps."""
    per_step = (w * (o - f).abs()).mean(dim=(0, 2, 3, 4))
    return per_step.sum()


def spatial_d_input(r: Tensor, x: Tensor) -> Tensor:
    """D_s input for every step: concat(r_l, x_l) per frame, [B*T, 6, C, C] (Eq. 7)."""
    b, t = r.shape[:2]
    return torch.cat([r, x], dim=2).reshape(b * t, 6, *r.shape[-2:])


def difference_images(x: Tensor) -> Tensor:
    """Δ(x) = x_{i-L+1..i} - x_{i-L..i-1} (Eq. 9): [B, T-1, 3, C, C]."""
    return x[:, 1:] - x[:, :-1]


def temporal_d_input(r: Tensor, x: Tensor) -> Tensor:
    """D_t input: the T composites and the T-1 difference images of x, [B, 3T + 3(T-1), C, C]."""
    b = r.shape[0]
    size = r.shape[-2:]
    return torch.cat([r.reshape(b, -1, *size), difference_images(x).reshape(b, -1, *size)], dim=1)


def gan_loss(logits: Tensor, real: bool, mode: str = "bce") -> Tensor:
    """Mean adversarial loss of patch logits against an all-real or all-fake label."""
    target = torch.full_like(logits, 1.0 if real else 0.0)
    if mode == "bce":
        return F.binary_cross_entropy_with_logits(logits, target)
    if mode == "lsgan":
        return F.mse_loss(logits, target)
    raise ValueError(f"unknown gan_mode {mode!r} (expected bce or lsgan)")


def discriminator_loss(
    d_s: nn.Module, d_t: nn.Module, r: Tensor, f: Tensor, o: Tensor, mode: str
) -> tuple[Tensor, Tensor, Tensor]:
    """(total, spatial, temporal) loss of the discriminators; ``o`` is detached here.

    The spatial term is summed over the T steps (one shared D_s, Eq. 7); real and fake go
    through each discriminator in one batched call.
    """
    o = o.detach()
    b, t = r.shape[:2]
    s_logits = d_s(torch.cat([spatial_d_input(r, f), spatial_d_input(r, o)], dim=0))
    real_s, fake_s = s_logits[: b * t], s_logits[b * t :]
    loss_s = t * 0.5 * (gan_loss(real_s, True, mode) + gan_loss(fake_s, False, mode))
    t_logits = d_t(torch.cat([temporal_d_input(r, f), temporal_d_input(r, o)], dim=0))
    real_t, fake_t = t_logits[:b], t_logits[b:]
    loss_t = 0.5 * (gan_loss(real_t, True, mode) + gan_loss(fake_t, False, mode))
    return loss_s + loss_t, loss_s, loss_t


def generator_adversarial(
    d_s: nn.Module, d_t: nn.Module, r: Tensor, o: Tensor, mode: str
) -> tuple[Tensor, Tensor]:
    """(L_s, L_t) for the generator: the discriminators should call its outputs real."""
    t = r.shape[1]
    loss_s = t * gan_loss(d_s(spatial_d_input(r, o)), True, mode)
    loss_t = gan_loss(d_t(temporal_d_input(r, o)), True, mode)
    return loss_s, loss_t
