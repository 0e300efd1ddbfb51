"""Batched networks: members are independent and match stand-alone networks."""

from __future__ import annotations

import torch

from rl.networks import BatchedMLP, FeatureNet, clip_grad_norm_per_member, member_generators


def test_members_match_standalone_networks():
    seeds = [0, 1, 2]
    batched = BatchedMLP(3, (5, 8, 4), member_generators(seeds, 1))
    alone = BatchedMLP(1, (5, 8, 4), member_generators([1], 1))
    x = torch.randn(3, 7, 5)
    out = batched(x)
    assert out.shape == (3, 7, 4)
    torch.testing.assert_close(out[1:2], alone(x[1:2]))
    assert not torch.allclose(out[0], out[1])


def test_gradients_do_not_mix_members():
    net = BatchedMLP(2, (3, 6, 1), member_generators([0, 1], 1))
    x = torch.randn(2, 4, 3)
    loss = net(x)[0].sum()  # only member 0
    loss.backward()
    for p in net.parameters():
        assert p.grad[1].abs().max() == 0
        assert p.grad[0].abs().max() > 0


def test_per_member_clipping():
    net = BatchedMLP(2, (3, 4, 1), member_generators([0, 1], 1))
    x = torch.randn(2, 4, 3)
    (net(x)[0].sum() * 1000 + net(x)[1].sum() * 1e-3).backward()
    before = [p.grad[1].clone() for p in net.parameters()]
    clip_grad_norm_per_member(list(net.parameters()), 2, 1.0)
    norm0 = torch.sqrt(sum(p.grad[0].pow(2).sum() for p in net.parameters()))
    assert abs(float(norm0) - 1.0) < 1e-4
    for p, b in zip(net.parameters(), before, strict=True):
        torch.testing.assert_close(p.grad[1], b)  # the small one is untouched


def test_conv_feature_net_on_frames():
    net = FeatureNet(2, (3, 20, 20), (16,), member_generators([0, 1], 1), conv_channels=(4, 8))
    x = torch.rand(2, 5, 3, 20, 20)
    out = net(x)
    assert out.shape == (2, 5, 16)
    # Member 1's output does not depend on member 0's input.
    x2 = x.clone()
    x2[0] = 0
    torch.testing.assert_close(net(x2)[1], out[1])


def test_adam_matches_torch_optim_adam():
    from rl.networks import Adam

    torch.manual_seed(0)
    a = torch.randn(3, 4, requires_grad=True)
    b = a.detach().clone().requires_grad_(True)
    ours = Adam([a], lr=0.01, weight_decay=0.1)
    ref = torch.optim.Adam([b], lr=0.01, weight_decay=0.1)
    for step in range(5):
        for p, opt in ((a, ours), (b, ref)):
            opt.zero_grad()
            ((p - step) ** 2).sum().backward()
            opt.step()
    torch.testing.assert_close(a, b)
