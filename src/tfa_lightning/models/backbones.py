"""Visual backbones of the teacher: a frame -> phi [B, k, d_phi] on a grid of k regions.

- ``regions`` (default): the frame is cut into g x g regions and the *same* small
  CNN processes each region on its own (the paper: "we divide the visual input
  into k spatial regions and individually process them"), so a region's
  feature cannot see its neighbours and attention can only find the commanded
  object by looking at it. No position embedding is added: the words to
  reconstruct do not depend on where the object is, and a position code would
  only let the attention learn where targets usually are instead of what they
  look like.
- ``vgg19``: the paper's VGG19 last conv layer (14 x 14 x 512 for a 224 x 224
  input), defined here with torchvision's state-dict keys (``features.N.weight``)
  so torchvision's ``vgg19`` weight file loads as is. Nothing is downloaded.
"""

from __future__ import annotations

import math
from pathlib import Path

import torch
import torch.nn.functional as F
from torch import Tensor, nn

# torchvision's VGG19 "E" configuration; "M" = 2x2 max-pool.
_VGG19 = (64, 64, "M", 128, 128, "M", 256, 256, 256, 256, "M", 512, 512, 512, 512, "M", 512, 512, 512, 512, "M")
_IMAGENET_MEAN = (0.485, 0.456, 0.406)
_IMAGENET_STD = (0.229, 0.224, 0.225)


class RegionBackbone(nn.Module):
    """k = grid x grid regions, each encoded on its own by one shared local CNN.

    Fully convolutional with a bounded receptive field: the feature of a region is
    computed from its own pixels plus ``context`` pixels around it (zero padding at
    the frame border), then average-pooled over the region. ``context=0`` uses 1 x 1
    convolutions, so a region sees nothing else; a little context (2 px at 64 x 64)
    lets a 2 px region tell a bowl's rim from a box's edge. Computing the regions as
    one convolution over the frame costs (region + 2 context)^2 / region^2 times less
    than cutting out overlapping patches.
    """

    def __init__(self, grid: int = 8, d_phi: int = 512, width: int = 32, context: int = 0) -> None:
        super().__init__()
        if grid < 1:
            raise ValueError(f"model.grid must be >= 1, got {grid}")
        if context < 0:
            raise ValueError(f"model.region_context must be >= 0 pixels, got {context}")
        self.grid = grid
        self.d_phi = d_phi
        self.context = context
        # max(2, context) convs; each 3 x 3 one adds a pixel of context a side (1 x 1 ones add none).
        n = max(2, context)
        kernels = [3] * context + [1] * (n - context)
        widths = [3] + [width] * (n - 1) + [2 * width]
        layers: list[nn.Module] = []
        for k, cin, cout in zip(kernels, widths[:-1], widths[1:]):
            layers += [nn.Conv2d(cin, cout, k, padding=k // 2), nn.BatchNorm2d(cout), nn.ReLU(inplace=True)]
        self.local = nn.Sequential(*layers)
        # Average, not max, over a region: a region half covered by the object then looks
        # less like it than one fully covered, which pulls attention onto the object.
        self.head = nn.Sequential(nn.Conv2d(2 * width, d_phi, 1), nn.ReLU(inplace=True))

    def forward(self, x: Tensor) -> tuple[Tensor, tuple[int, int]]:
        g = self.grid
        ph, pw = math.ceil(x.shape[-2] / g), math.ceil(x.shape[-1] / g)
        if x.shape[-2:] != (g * ph, g * pw):
            x = F.interpolate(x, size=(g * ph, g * pw), mode="bilinear", align_corners=False)
        phi = self.head(F.avg_pool2d(self.local(x), (ph, pw)))  # [B, d_phi, g, g]
        return phi.flatten(2).transpose(1, 2), (g, g)


def vgg19_features() -> nn.Sequential:
    """VGG19 conv layers with torchvision's module indices (``features.N``)."""
    layers: list[nn.Module] = []
    c = 3
    for v in _VGG19:
        if v == "M":
            layers.append(nn.MaxPool2d(2, 2))
        else:
            layers += [nn.Conv2d(c, int(v), 3, padding=1), nn.ReLU(inplace=True)]
            c = int(v)
    return nn.Sequential(*layers)


class VGG19Backbone(nn.Module):
    """The paper's visual features: VGG19's last conv layer on a 224 x 224 input (k = 14 x 14, d_phi = 512).

    ``weights``: a local torchvision-style VGG19 state dict (``features.N.weight``
    keys; classifier keys are ignored). ``pretrained=False`` skips the file (used
    when a teacher checkpoint supplies the weights itself).
    """

    grid = 14
    d_phi = 512

    def __init__(self, weights: str | None = None, pretrained: bool = True, trainable: bool = False) -> None:
        super().__init__()
        self.features = vgg19_features()[:36]  # up to conv5_4 + ReLU, before the last pool
        if pretrained:
            self.load_weights(weights)
        self.features.requires_grad_(trainable)  # the paper uses fixed pre-trained features
        self.register_buffer("mean", torch.tensor(_IMAGENET_MEAN).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("std", torch.tensor(_IMAGENET_STD).view(1, 3, 1, 1), persistent=False)

    def load_weights(self, weights: str | None) -> None:
        if not weights:
            raise FileNotFoundError(
                "backbone=vgg19 needs pre-trained VGG19 weights and nothing is downloaded: set "
                "model.vgg19_weights=/path/to/vgg19.pth, a local torchvision VGG19 state dict "
                "(e.g. torchvision's vgg19-dcbb9e9d.pth, keys 'features.N.weight'), or use backbone=regions"
            )
        path = Path(weights).expanduser()
        if not path.is_file():
            raise FileNotFoundError(
                f"model.vgg19_weights={weights}: no such file. Expected a local torchvision VGG19 state dict "
                "(keys 'features.N.weight'); nothing is downloaded"
            )
        state = torch.load(str(path), map_location="cpu", weights_only=True)
        feats = {k[len("features."):]: v for k, v in state.items() if k.startswith("features.")}
        missing = [f"features.{k}" for k in self.features.state_dict() if k not in feats]
        if missing:
            raise ValueError(f"{path} is not a torchvision VGG19 state dict: it lacks {missing[:4]}")
        try:
            self.features.load_state_dict({k: feats[k] for k in self.features.state_dict()})
        except RuntimeError as e:  # shape mismatches: another network's weights
            raise ValueError(f"{path} is not a torchvision VGG19 state dict: {e}") from None

    def forward(self, x: Tensor) -> tuple[Tensor, tuple[int, int]]:
        x = F.interpolate(x, size=(16 * self.grid, 16 * self.grid), mode="bilinear", align_corners=False)
        x = ((x + 1) / 2 - self.mean) / self.std  # [-1, 1] -> ImageNet statistics
        phi = self.features(x)  # [B, 512, 14, 14]
        return phi.flatten(2).transpose(1, 2), (self.grid, self.grid)


def build_backbone(model: dict, pretrained: bool = True) -> nn.Module:
    """The backbone named by ``model["backbone"]`` with its options from the model config."""
    name = model.get("backbone", "regions")
    if name == "regions":
        return RegionBackbone(grid=int(model.get("grid", 8)), d_phi=int(model.get("d_phi", 512)),
                              width=int(model.get("region_width", 32)),
                              context=int(model.get("region_context", 0)))
    if name == "vgg19":
        return VGG19Backbone(weights=model.get("vgg19_weights"), pretrained=pretrained,
                             trainable=bool(model.get("train_backbone", False)))
    raise ValueError(f"model.backbone={name!r} is unknown: use 'regions' or 'vgg19'")
