"""Networks with a leading *member* dimension: R independent runs in one computation.

The RL grid is hundreds of runs of tiny networks, where per-call overhead dominates: one
Adam step of a 64-64 MLP on 32 samples costs about as much for one run as for ten stacked
ones. Every module here therefore holds the weights of ``n_members`` independent networks,
stacked on dimension 0, and maps inputs of shape ``(n_members, batch, ...)`` with batched
matrix products (``torch.baddbmm``) or grouped convolutions. Members never mix: the loss of
a batch is a sum of per-member losses, so each member's gradient (and Adam update) is what
it would be alone. Each member is initialised from its own :class:`torch.Generator`, so a
run's initial weights depend only on its own seed.

Adam is elementwise, so Adam on the stacked parameters (:class:`Adam`) updates each member
as if alone; gradient clipping, which is not, is done per member
(:func:`clip_grad_norm_per_member`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import torch
from torch import nn


def _uniform(shape: Sequence[int], bound: float, generator: torch.Generator) -> torch.Tensor:
    return (torch.rand(tuple(shape), generator=generator) * 2.0 - 1.0) * bound


def _orthogonal(shape: tuple[int, int], gain: float, generator: torch.Generator) -> torch.Tensor:
    """A (fan_in, fan_out) matrix with orthonormal rows or columns, times ``gain``
    (Saxe et al. 2014; what ``nn.init.orthogonal_`` draws, from a given generator)."""
    rows, cols = shape
    flat = torch.randn(max(rows, cols), min(rows, cols), generator=generator)
    q, r = torch.linalg.qr(flat)
    q = q * torch.sign(torch.diagonal(r)).unsqueeze(0)
    if rows < cols:
        q = q.T
    return gain * q[:rows, :cols].contiguous()


class BatchedLinear(nn.Module):
    """``n_members`` linear layers ``x @ W + b``.

    Parameters
    ----------
    n_members : int
    in_features, out_features : int
    generators : sequence of torch.Generator, length n_members
        One per member.
    init : str
        ``"orthogonal"``: orthogonal weights with gain ``gain`` and zero biases (the ReLU
        networks of SB3 and CleanRL); ``"default"``: ``nn.Linear``'s
        ``U(-1/sqrt(in), 1/sqrt(in))`` weights and biases.
    gain : float
        Orthogonal init only.
    """

    def __init__(
        self,
        n_members: int,
        in_features: int,
        out_features: int,
        generators: Sequence[torch.Generator],
        init: str = "default",
        gain: float = 1.0,
    ) -> None:
        super().__init__()
        if len(generators) != n_members:
            raise ValueError("need one generator per member")
        if init == "orthogonal":
            weight = torch.stack(
                [_orthogonal((in_features, out_features), gain, g) for g in generators]
            )
            bias = torch.zeros(n_members, 1, out_features)
        elif init == "default":
            bound = 1.0 / math.sqrt(in_features)
            weight = torch.stack(
                [_uniform((in_features, out_features), bound, g) for g in generators]
            )
            bias = torch.stack([_uniform((1, out_features), bound, g) for g in generators])
        else:
            raise ValueError(f"init must be 'orthogonal' or 'default', got {init!r}")
        self.weight = nn.Parameter(weight)  # (R, in, out)
        self.bias = nn.Parameter(bias)  # (R, 1, out)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """``x``: (R, B, in) -> (R, B, out)."""
        return torch.baddbmm(self.bias, x, self.weight)


class BatchedMLP(nn.Module):
    """``n_members`` MLPs ``in -> hidden... -> out`` with ReLU between layers.

    Parameters
    ----------
    n_members : int
    sizes : sequence of int
        ``(in, h1, ..., out)``.
    generators : sequence of torch.Generator
    final_activation : bool
        ReLU after the last layer too (a feature network); False for a head with real outputs.
    init : str
        See :class:`BatchedLinear`; orthogonal layers get gain sqrt(2) (ReLU).
    """

    def __init__(
        self,
        n_members: int,
        sizes: Sequence[int],
        generators: Sequence[torch.Generator],
        final_activation: bool = False,
        init: str = "default",
    ) -> None:
        super().__init__()
        if len(sizes) < 2:
            raise ValueError("sizes needs at least (in, out)")
        self.layers = nn.ModuleList(
            BatchedLinear(n_members, a, b, generators, init=init, gain=math.sqrt(2.0))
            for a, b in zip(sizes[:-1], sizes[1:], strict=True)
        )
        self.final_activation = final_activation
        self.out_features = int(sizes[-1])

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """``x``: (R, B, in) -> (R, B, out)."""
        last = len(self.layers) - 1
        for i, layer in enumerate(self.layers):
            x = layer(x)
            if i < last or self.final_activation:
                x = torch.relu(x)
        return x


class BatchedConvEncoder(nn.Module):
    """``n_members`` small CNNs on ``(C, H, W)`` frames, as one grouped convolution per layer.

    Each layer is a 3x3 convolution with stride 2 and ReLU; the output is flattened per member.
    Inputs are ``(R, B, C, H, W)`` floats in [0, 1].
    """

    def __init__(
        self,
        n_members: int,
        in_shape: tuple[int, int, int],
        channels: Sequence[int],
        generators: Sequence[torch.Generator],
    ) -> None:
        super().__init__()
        self.n_members = n_members
        c, h, w = in_shape
        self.weights = nn.ParameterList()
        self.biases = nn.ParameterList()
        for out in channels:
            fan_in = c * 9
            bound = 1.0 / math.sqrt(fan_in)
            self.weights.append(
                nn.Parameter(torch.cat([_uniform((out, c, 3, 3), bound, g) for g in generators]))
            )
            self.biases.append(
                nn.Parameter(torch.cat([_uniform((out,), bound, g) for g in generators]))
            )
            c = out
            h, w = (h - 3) // 2 + 1, (w - 3) // 2 + 1
        self.out_features = c * h * w

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """``x``: (R, B, C, H, W) -> (R, B, features)."""
        r, b = x.shape[:2]
        y = x.transpose(0, 1).reshape(b, r * x.shape[2], *x.shape[3:])
        for weight, bias in zip(self.weights, self.biases, strict=True):
            y = torch.relu(nn.functional.conv2d(y, weight, bias, stride=2, groups=self.n_members))
        return y.reshape(b, r, -1).transpose(0, 1)


class FeatureNet(nn.Module):
    """The BDQN feature network phi(x): an MLP on vectors, or CNN + MLP on frames.

    Parameters
    ----------
    n_members : int
    obs_shape : tuple of int
        ``(n,)`` for vector observations, ``(C, H, W)`` for frames.
    hidden : sequence of int
        MLP widths; the last is the feature dimension.
    generators : sequence of torch.Generator
    conv_channels : sequence of int
        CNN channels (frames only).
    init : str
        Initialisation of the MLP layers (see :class:`BatchedLinear`).
    """

    def __init__(
        self,
        n_members: int,
        obs_shape: tuple[int, ...],
        hidden: Sequence[int],
        generators: Sequence[torch.Generator],
        conv_channels: Sequence[int] = (16, 32),
        init: str = "orthogonal",
    ) -> None:
        super().__init__()
        self.conv: BatchedConvEncoder | None = None
        if len(obs_shape) == 3:
            self.conv = BatchedConvEncoder(n_members, obs_shape, conv_channels, generators)
            n_in = self.conv.out_features
        elif len(obs_shape) == 1:
            n_in = int(obs_shape[0])
        else:
            raise ValueError(f"observations must be vectors or (C, H, W) frames, got {obs_shape}")
        self.mlp = BatchedMLP(
            n_members, (n_in, *hidden), generators, final_activation=True, init=init
        )
        self.out_features = int(hidden[-1])

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """``x``: (R, B, *obs_shape) -> features (R, B, d)."""
        if self.conv is not None:
            x = self.conv(x)
        return self.mlp(x)


def select_members_(module: nn.Module, n_members: int, keep: torch.Tensor) -> None:
    """Keep only members ``keep`` (indices) of every parameter of ``module``, in place.

    Parameters have the member on dimension 0 (grouped-conv weights ``(R * out, ...)`` are
    viewed as ``(R, out, ...)``); modules with an ``n_members`` attribute are updated.
    """
    for sub in module.modules():
        for name, p in list(sub.named_parameters(recurse=False)):
            data = p.data.reshape(n_members, -1, *p.shape[1:])[keep]
            data = data.reshape(len(keep) * (p.shape[0] // n_members), *p.shape[1:])
            setattr(sub, name, nn.Parameter(data.contiguous(), requires_grad=p.requires_grad))
        if hasattr(sub, "n_members"):
            sub.n_members = len(keep)


def select_member_tensors(
    tensors: Sequence[torch.Tensor], n_members: int, keep: torch.Tensor
) -> list[torch.Tensor]:
    """The same selection for plain tensors shaped like parameters (optimizer state)."""
    out = []
    for t in tensors:
        if t.dim() == 0:
            out.append(t.clone())
            continue
        data = t.reshape(n_members, -1, *t.shape[1:])[keep]
        out.append(data.reshape(len(keep) * (t.shape[0] // n_members), *t.shape[1:]).contiguous())
    return out


def clip_grad_norm_per_member(
    params: Sequence[nn.Parameter], n_members: int, max_norm: float
) -> None:
    """Clip each member's gradient (over all ``params``) to ``max_norm`` in L2, in place.

    A global clip (``torch.nn.utils.clip_grad_norm_``) would couple the members; this one
    scales member r's gradients only by member r's norm. Parameters must have the member on
    dimension 0 (grouped-conv weights, ``(R * out, ...)``, are viewed as ``(R, ...)``).
    """
    grads = [p.grad for p in params if p.grad is not None]
    if not grads:
        return
    sq = torch.zeros(n_members)
    for g in grads:
        sq += g.reshape(n_members, -1).pow(2).sum(dim=1)
    scale = (max_norm / (sq.sqrt() + 1e-6)).clamp(max=1.0)
    for g in grads:
        g.view(n_members, -1).mul_(scale[:, None])


class Adam:
    """Adam (Kingma & Ba 2015) with PyTorch's defaults, without ``torch.optim``.

    Constructing any ``torch.optim`` optimizer imports ``torch._dynamo`` (about 10 s on the
    project's machine), which would dominate a short run and every worker process. This is
    the same update through PyTorch's fused CPU kernel (``torch._fused_adam_``, what
    ``torch.optim.Adam(fused=True)`` calls), or through ``torch._foreach_*`` ops where that
    kernel is missing. Adam is elementwise, so on stacked parameters each member moves as if
    alone. ``weight_decay`` is classic L2 (added to the gradient), as ``torch.optim.Adam``.
    """

    def __init__(
        self,
        params,
        lr: float = 1e-3,
        betas: tuple[float, float] = (0.9, 0.999),
        eps: float = 1e-8,
        weight_decay: float = 0.0,
    ) -> None:
        self.params = [p for p in params if p.requires_grad]
        self.lr, self.betas, self.eps, self.weight_decay = (
            float(lr),
            betas,
            float(eps),
            float(weight_decay),
        )
        self.exp_avg = [torch.zeros_like(p) for p in self.params]
        self.exp_avg_sq = [torch.zeros_like(p) for p in self.params]
        self.steps = [torch.zeros((), dtype=torch.float32) for _ in self.params]
        self._fused = hasattr(torch, "_fused_adam_")

    def zero_grad(self) -> None:
        for p in self.params:
            p.grad = None

    @torch.no_grad()
    def step(self) -> None:
        params = [p for p in self.params if p.grad is not None]
        if len(params) != len(self.params):
            raise RuntimeError("every parameter needs a gradient before Adam.step()")
        grads = [p.grad for p in self.params]
        b1, b2 = self.betas
        torch._foreach_add_(self.steps, 1.0)
        if self._fused:
            torch._fused_adam_(
                self.params,
                grads,
                self.exp_avg,
                self.exp_avg_sq,
                [],
                self.steps,
                lr=self.lr,
                beta1=b1,
                beta2=b2,
                weight_decay=self.weight_decay,
                eps=self.eps,
                amsgrad=False,
                maximize=False,
            )
            return
        if self.weight_decay:  # pragma: no cover - only without the fused kernel
            grads = torch._foreach_add(grads, self.params, alpha=self.weight_decay)
        t = float(self.steps[0])
        torch._foreach_lerp_(self.exp_avg, grads, 1.0 - b1)
        torch._foreach_mul_(self.exp_avg_sq, b2)
        torch._foreach_addcmul_(self.exp_avg_sq, grads, grads, 1.0 - b2)
        denom = torch._foreach_sqrt(self.exp_avg_sq)
        torch._foreach_div_(denom, math.sqrt(1.0 - b2**t))
        torch._foreach_add_(denom, self.eps)
        torch._foreach_addcdiv_(self.params, self.exp_avg, denom, -self.lr / (1.0 - b1**t))


def member_generators(seeds: Sequence[int], stream: int) -> list[torch.Generator]:
    """One :class:`torch.Generator` per member, from (seed, stream) so streams never collide."""
    gens = []
    for seed in seeds:
        g = torch.Generator()
        g.manual_seed(int(np.random.SeedSequence([int(seed), int(stream)]).generate_state(1)[0]))
        gens.append(g)
    return gens
