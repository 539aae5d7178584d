"""Eq. 6 input assembly, the reconstruction loss weights, the discriminator inputs (Eq. 7-9)."""

from __future__ import annotations

import pytest
import torch

from retake_train.config import PRESETS
from retake_train.losses import (
    Unroll,
    difference_images,
    discriminator_loss,
    generator_adversarial,
    generator_input,
    reconstruction_loss,
    spatial_d_input,
    temporal_d_input,
)
from retake_train.models import spatial_discriminator, temporal_discriminator


def _seq(b: int = 2, t: int = 3, c: int = 8) -> torch.Tensor:
    # frame k of window j is filled with the constant 10*j + k + 1 (never zero)
    vals = torch.arange(b)[:, None] * 10 + torch.arange(t)[None, :] + 1
    return vals[:, :, None, None, None].float().expand(b, t, 3, c, c).clone()


def test_generator_input_slots_follow_eq6() -> None:
    r = _seq()
    x = -_seq() - 100.0  # transfer images: distinct from every composite and output
    outs = [torch.full((2, 3, 8, 8), -(k + 1.0)) for k in range(3)]
    slot = lambda v, s: v[:, 3 * s : 3 * s + 3]
    c0 = generator_input(r, x, [], 0)
    assert c0.shape == (2, 18, 8, 8)
    assert torch.equal(slot(c0, 2), r[:, 0])  # r_t
    assert torch.equal(slot(c0, 5), x[:, 0])  # x_t
    for s in (0, 1, 3, 4):  # r_{t-2}, r_{t-1}, o_{t-2}, o_{t-1}: zeros
        assert float(slot(c0, s).abs().max()) == 0.0
    c1 = generator_input(r, x, outs[:1], 1)
    assert float(slot(c1, 0).abs().max()) == 0.0
    assert torch.equal(slot(c1, 1), r[:, 0]) and torch.equal(slot(c1, 2), r[:, 1])
    assert float(slot(c1, 3).abs().max()) == 0.0 and torch.equal(slot(c1, 4), outs[0])
    assert torch.equal(slot(c1, 5), x[:, 1])
    c2 = generator_input(r, x, outs[:2], 2)
    for s, want in enumerate([r[:, 0], r[:, 1], r[:, 2], outs[0], outs[1], x[:, 2]]):
        assert torch.equal(slot(c2, s), want)


def test_unroll_feeds_back_its_own_outputs() -> None:
    seen: list[torch.Tensor] = []

    class Probe(torch.nn.Module):
        def forward(self, v: torch.Tensor) -> torch.Tensor:
            seen.append(v.clone())
            return v[:, 6:9] * 2 + v[:, 15:18]  # "output" = 2 r_t + x_t

    r = _seq()
    x = torch.full_like(r, 0.5)
    o = Unroll(Probe())(r, x)
    assert o.shape == r.shape and torch.equal(o, 2 * r + x)
    assert torch.equal(seen[2][:, 9:12], 2 * r[:, 0] + x[:, 0])
    assert torch.equal(seen[2][:, 12:15], 2 * r[:, 1] + x[:, 1])
    assert torch.equal(seen[1][:, 12:15], 2 * r[:, 0] + x[:, 0])
    assert float(seen[1][:, 9:12].abs().max()) == 0.0


def test_detach_history_cuts_the_gradient_through_time() -> None:
    class Chain(torch.nn.Module):
        def forward(self, v: torch.Tensor) -> torch.Tensor:
            return v[:, 6:9] + v[:, 12:15]  # o_t = r_t + o_{t-1}: o_2 = r_2 + r_1 + r_0

    for detach, want in ((False, 1.0), (True, 0.0)):
        r = torch.rand(1, 3, 3, 4, 4, requires_grad=True)
        o = Unroll(Chain(), detach_history=detach)(r, torch.zeros_like(r))
        assert torch.allclose(o[:, 2], r[:, 0] + r[:, 1] + r[:, 2])
        o[:, 2].sum().backward()
        assert r.grad is not None
        assert float(r.grad[:, 0].mean()) == want  # r_0 reaches o_2 only through fed-back o
        assert float(r.grad[:, 2].mean()) == 1.0


def test_reconstruction_loss_weights_1_and_10() -> None:
    o = torch.zeros(1, 3, 3, 4, 4)
    f = torch.zeros(1, 3, 3, 4, 4)
    f[:, :, :, 0, 0] = 0.5  # error 0.5 at one pixel of every step
    w1 = torch.ones(1, 3, 1, 4, 4)
    base = reconstruction_loss(o, f, w1)
    assert float(base) == pytest.approx(3 * 0.5 / 16)  # mean per step, summed over 3 steps
    w10 = w1.clone()
    w10[:, :, :, 0, 0] = 10.0  # the mouth
    assert float(reconstruction_loss(o, f, w10)) == pytest.approx(10 * float(base))
    w10[:, :, :, 3, 3] = 10.0  # weight where there is no error changes nothing
    assert float(reconstruction_loss(o, f, w10)) == pytest.approx(10 * float(base))


def test_difference_images_and_temporal_input() -> None:
    x = _seq(b=1)  # frames valued 1, 2, 3
    x[:, 2] = 7.0
    d = difference_images(x)
    assert d.shape == (1, 2, 3, 8, 8)
    assert float(d[:, 0].min()) == 1.0 == float(d[:, 0].max())  # 2 - 1
    assert float(d[:, 1].min()) == 5.0 == float(d[:, 1].max())  # 7 - 2
    r = -_seq(b=1)
    inp = temporal_d_input(r, x)
    assert inp.shape == (1, 15, 8, 8)
    assert torch.equal(inp[:, :9], r.reshape(1, 9, 8, 8))
    assert torch.equal(inp[:, 9:12], d[:, 0]) and torch.equal(inp[:, 12:15], d[:, 1])


def test_spatial_input_pairs_each_composite_with_its_frame() -> None:
    r, x = _seq(), -_seq()
    s = spatial_d_input(r, x)
    assert s.shape == (6, 6, 8, 8)
    assert torch.equal(s[4, :3], r[1, 1]) and torch.equal(s[4, 3:], x[1, 1])


def test_adversarial_losses_are_finite_and_move_the_right_nets() -> None:
    cfg = PRESETS["tiny"].model
    d_s, d_t = spatial_discriminator(cfg), temporal_discriminator(cfg)
    r, f = torch.rand(2, 3, 3, 32, 32), torch.rand(2, 3, 3, 32, 32)
    o = torch.rand(2, 3, 3, 32, 32, requires_grad=True)
    total, ls, lt = discriminator_loss(d_s, d_t, r, f, o, "bce")
    total.backward()
    assert o.grad is None  # D loss sees the outputs detached
    assert all(p.grad is not None for p in d_s.parameters())
    # untrained D: log-loss near 3 * log 2 (spatial, summed over 3 steps) and log 2 (temporal)
    assert float(ls.detach()) == pytest.approx(3 * 0.693, abs=0.3)
    assert float(lt.detach()) == pytest.approx(0.693, abs=0.3)
    gs, gt = generator_adversarial(d_s, d_t, r, o, "lsgan")
    (gs + gt).backward()
    assert o.grad is not None and float(o.grad.abs().sum()) > 0
