"""Small networks more than one part of pixnav trains (below both `policy` and `segmentation`).

`UNet`: the segmenter's U-Net (`segmentation.model.SegNet`) and, with one output plane and the camera as extra input
planes, the depth estimator (`policy.monodepth`):

    rgb (B, 3, H, W) [+ extra planes] -> enc 1/2, 1/4, 1/8, 1/16 -> dec with skips -> (B, classes, H, W)
"""

from __future__ import annotations

import torch
import torch.nn as nn
import torch.nn.functional as F


def block(cin: int, cout: int, stride: int = 1) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(cin, cout, 3, stride, 1, bias=False), nn.BatchNorm2d(cout), nn.ReLU(inplace=True),
                         nn.Conv2d(cout, cout, 3, 1, 1, bias=False), nn.BatchNorm2d(cout), nn.ReLU(inplace=True))


class UNet(nn.Module):
    def __init__(self, width: int, classes: int, input_size: tuple[int, int], extra_planes: int = 0):
        super().__init__()
        self.width, self.input_size = width, tuple(input_size)  # input_size: (width, height) frames are resized to
        self.extra_planes = extra_planes  # planes stacked after the normalised RGB (the depth estimator's camera)
        c = [width, width * 2, width * 4, width * 6]
        self.stem = block(3 + extra_planes, c[0], 2)  # 1/2
        self.enc = nn.ModuleList([block(c[0], c[1], 2), block(c[1], c[2], 2), block(c[2], c[3], 2)])  # 1/4, 1/8, 1/16
        self.dec = nn.ModuleList([block(c[3] + c[2], c[2]), block(c[2] + c[1], c[1]), block(c[1] + c[0], c[0])])
        self.head = nn.Conv2d(c[0], classes, 1)
        self.register_buffer("mean", torch.tensor([0.485, 0.456, 0.406]).view(1, 3, 1, 1) * 255)
        self.register_buffer("std", torch.tensor([0.229, 0.224, 0.225]).view(1, 3, 1, 1) * 255)

    def forward(self, rgb: torch.Tensor, extra: torch.Tensor | None = None) -> torch.Tensor:
        """rgb (B, 3, H, W) float in 0-255, extra (B, extra_planes, H, W) -> logits (B, C, H, W)."""
        x = (rgb - self.mean) / self.std
        if self.extra_planes:
            x = torch.cat([x, extra], dim=1)
        skips = [self.stem(x)]
        for enc in self.enc:
            skips.append(enc(skips[-1]))
        y = skips.pop()
        for dec in self.dec:
            skip = skips.pop()
            y = dec(torch.cat([F.interpolate(y, size=skip.shape[-2:], mode="bilinear", align_corners=False), skip], 1))
        return F.interpolate(self.head(y), size=rgb.shape[-2:], mode="bilinear", align_corners=False)
