"""Conditional 1D U-Net over action sequences with FiLM conditioning (Diffusion Policy's denoiser).

`blocks_per_level` residual blocks per resolution (Diffusion Policy uses 2); at batch 1 on a
CPU every Conv1d costs about 60 us whatever its size, so one block per level nearly halves the
latency of a denoising step.

Input (B, T, A) noisy actions, the diffusion step k (B,) and a global condition (B, C) (the
observation features); output (B, T, A), the predicted noise (or sample). Every residual block
modulates its features as h <- gamma(c) * h + beta(c), with c = [embed(k), condition].
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
from torch import Tensor, nn


class SinusoidalEmbedding(nn.Module):
    """k -> [sin(k w_i), cos(k w_i)], w_i = 10000^(-i / (d/2 - 1)), (B,) -> (B, d)."""

    def __init__(self, dim: int):
        super().__init__()
        self.dim = dim

    def forward(self, k: Tensor) -> Tensor:
        half = self.dim // 2
        freqs = torch.exp(-math.log(10000.0) * torch.arange(half, device=k.device) / (half - 1))
        angles = k.float()[:, None] * freqs[None]
        return torch.cat([angles.sin(), angles.cos()], dim=-1)


class ConvBlock(nn.Sequential):
    """Conv1d -> GroupNorm -> Mish, length preserved."""

    def __init__(self, in_ch: int, out_ch: int, kernel: int, groups: int):
        super().__init__(nn.Conv1d(in_ch, out_ch, kernel, padding=kernel // 2), nn.GroupNorm(groups, out_ch), nn.Mish())


class FiLMResidualBlock(nn.Module):
    """Two conv blocks; FiLM (scale and bias from the condition) after the first; residual."""

    def __init__(self, in_ch: int, out_ch: int, cond_dim: int, kernel: int, groups: int):
        super().__init__()
        self.first = ConvBlock(in_ch, out_ch, kernel, groups)
        self.second = ConvBlock(out_ch, out_ch, kernel, groups)
        self.film = nn.Sequential(nn.Mish(), nn.Linear(cond_dim, 2 * out_ch))
        self.skip = nn.Conv1d(in_ch, out_ch, 1) if in_ch != out_ch else nn.Identity()

    def forward(self, x: Tensor, cond: Tensor) -> Tensor:
        h = self.first(x)
        scale, bias = self.film(cond).unsqueeze(-1).chunk(2, dim=1)
        h = self.second(scale * h + bias)
        return h + self.skip(x)


class ConditionalUnet1D(nn.Module):
    def __init__(
        self, action_dim: int, cond_dim: int, down_dims: Sequence[int], kernel: int = 5, groups: int = 8,
        step_embed_dim: int = 128, blocks_per_level: int = 2,
    ):  # fmt: skip
        super().__init__()
        self.step_embed = nn.Sequential(
            SinusoidalEmbedding(step_embed_dim), nn.Linear(step_embed_dim, 4 * step_embed_dim), nn.Mish(),
            nn.Linear(4 * step_embed_dim, step_embed_dim),
        )  # fmt: skip
        self.cond_dim = cond_dim
        c = step_embed_dim + cond_dim
        widths = [action_dim, *down_dims]
        def blocks(w_in: int, w_out: int) -> nn.ModuleList:
            return nn.ModuleList(
                [FiLMResidualBlock(w_in, w_out, c, kernel, groups)]
                + [FiLMResidualBlock(w_out, w_out, c, kernel, groups) for _ in range(blocks_per_level - 1)]
            )

        self.down = nn.ModuleList()
        self.downsample = nn.ModuleList()
        for i, (w_in, w_out) in enumerate(zip(widths[:-1], widths[1:])):
            self.down.append(blocks(w_in, w_out))
            last = i == len(down_dims) - 1
            self.downsample.append(nn.Identity() if last else nn.Conv1d(w_out, w_out, 3, stride=2, padding=1))
        mid = down_dims[-1]
        self.mid = blocks(mid, mid)
        self.up = nn.ModuleList()
        self.upsample = nn.ModuleList()
        reversed_dims = list(reversed(down_dims))
        for w_in, w_out in zip(reversed_dims[:-1], reversed_dims[1:]):
            self.up.append(blocks(2 * w_in, w_out))
            self.upsample.append(nn.ConvTranspose1d(w_out, w_out, 4, stride=2, padding=1))
        self.out = nn.Sequential(ConvBlock(down_dims[0], down_dims[0], kernel, groups), nn.Conv1d(down_dims[0], action_dim, 1))

    def forward(self, x: Tensor, k: Tensor, condition: Tensor) -> Tensor:
        """x (B, T, A), k (B,) diffusion steps, condition (B, C) -> (B, T, A)."""
        cond = torch.cat([self.step_embed(k), condition], dim=-1)
        h = x.transpose(1, 2)
        skips = []
        for level, downsample in zip(self.down, self.downsample):
            for block in level:
                h = block(h, cond)
            skips.append(h)
            h = downsample(h)
        for block in self.mid:
            h = block(h, cond)
        for level, upsample in zip(self.up, self.upsample):
            h = torch.cat([h, skips.pop()], dim=1)
            for block in level:
                h = block(h, cond)
            h = upsample(h)
        return self.out(h).transpose(1, 2)
