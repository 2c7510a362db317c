"""The zero-pad RVQ-VAE baseline: every skeleton's Theta is zero-padded to one canonical
layout of `max_joints` joints (the largest J of the train split; joint k of a skeleton sits
in slot k), flattened per frame, and tokenized by a plain conv RVQ-VAE over time (strided
conv + ResNet1D, the T2M-GPT / MoMask shape) with the same width, downsampling and
quantizer as the NEC model. It sees no skeleton; a skeleton larger than the layout is
refused."""

from __future__ import annotations

import torch
from torch import nn

from .config import QuantizerConfig, TATConfig
from .layers import ResNet1D, Up, down_conv
from .quantizer import ResidualVQ
from .tat import IDENTITY, THETA_SCALE


class ZeroPad(nn.Module):
    def __init__(self, tat: TATConfig, quantizer: QuantizerConfig, max_joints: int):
        super().__init__()
        self.max_joints = max_joints
        self.register_buffer("layout", torch.eye(max_joints), persistent=False)
        self.register_buffer("identity", IDENTITY, persistent=False)
        self.register_buffer("scale", THETA_SCALE, persistent=False)
        self.downsample = tat.downsample
        d = tat.dim
        self.inp = nn.Conv1d(9 * max_joints, d, 3, padding=1)
        self.enc = nn.Sequential(
            *[nn.Sequential(down_conv(d, s), ResNet1D(d, tat.conv_layers)) for s in tat.strides]
        )
        self.quantizer = ResidualVQ(quantizer, d)
        self.dec = nn.Sequential(
            *[nn.Sequential(ResNet1D(d, tat.conv_layers), Up(d, s)) for s in reversed(tat.strides)]
        )
        self.out = nn.Sequential(nn.ReLU(), nn.Conv1d(d, 9 * max_joints, 3, padding=1))

    def check(self, joints: int) -> None:
        if joints > self.max_joints:
            raise ValueError(
                f"skeleton of {joints} joints is larger than the zero-pad layout "
                f"({self.max_joints} joints): the baseline cannot take it"
            )

    def _z(self, theta):
        b, t, j, _ = theta.shape
        # Slot k of the layout <- joint k: a slice of the identity, which exports with a
        # dynamic J (a pad whose width depends on J does not trace).
        place = self.layout[:j]  # (J, Jmax)
        # (B, T, Jmax, 9), zeros beyond J
        x = torch.einsum("btjc,jk->btkc", theta * self.scale, place)
        return self.enc(self.inp(x.flatten(2).transpose(1, 2))).transpose(1, 2)

    def _theta(self, zq, joints):
        y = self.out(self.dec(zq.transpose(1, 2))).transpose(1, 2)  # (B, T, Jmax*9)
        y = y.reshape(y.shape[0], y.shape[1], self.max_joints, 9)[:, :, :joints]
        return y / self.scale + self.identity  # a change from the identity, as TAT's decoder

    def forward(self, theta, src, dst=None):
        """Same signature as NEC.forward; the skeletons give only J."""
        self.check(theta.shape[2])
        zq, codes, commit, ppl = self.quantizer(self._z(theta))
        joints = (dst or src)["parents"].shape[1]
        return self._theta(zq, joints), codes, commit, ppl

    def encode(self, theta):
        """theta (B, T, J, 9) -> codes (B, T/r, R)."""
        return self.quantizer.encode(self._z(theta))

    def decode(self, codes, parents):
        """codes (B, T/r, R), parents (B, J) of the target (only J is used) -> (B, T, J, 9)."""
        return self._theta(self.quantizer.decode(codes), parents.shape[1])
