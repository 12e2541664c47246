"""`SegNet`: a small U-Net that labels every pixel of an RGB frame with one of `CLASSES`, and `Segmenter`,
which loads a checkpoint and labels images of any size.

    rgb (B, 3, H, W) -> enc 1/2, 1/4, 1/8, 1/16 -> dec with skips -> logits (B, C, H, W)

Trained on our houses' labels (`frames`): procedural geometry and textures, not photographs.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F

from pixnav_cli.errors import InputError
from pixnav_cli.nets import UNet
from pixnav_cli.segmentation.frames import FLOOR_CLASS
from pixnav_cli.sim.semantics import CATEGORIES
from pixnav_cli.weights import read_weights

#: class id -> name: 0 the rest of the structure (walls, ceiling), 1-16 the object categories, 17 the floor
CLASSES: tuple[str, ...] = ("structure", *CATEGORIES, "floor")
assert CLASSES[FLOOR_CLASS] == "floor"
FORMAT = "pixnav-segmenter"
#: the default input size (width, height): frames are resized to the network's size, its logits back to the
#: frame's. Half the camera's 160x120: a training step costs a quarter (measured 0.1 s for 16 frames on one
#: core at 80x60, 0.4 s at 160x120). A checkpoint records its own (`SegNet.input_size`).
INPUT_SIZE = (80, 60)


class SegNet(UNet):
    """The segmenter: a `UNet` with one logit plane per class of `CLASSES`."""

    def __init__(self, width: int = 16, classes: int = len(CLASSES), input_size: tuple[int, int] = INPUT_SIZE):
        super().__init__(width, classes, input_size)


@torch.no_grad()
def predict(model: SegNet, rgb: np.ndarray) -> np.ndarray:
    """(N, H, W, 3) uint8 -> (N, H, W) uint8 class ids at the frames' own size (logits resized, then argmax)."""
    logits = model(to_input(rgb, model.input_size))
    logits = F.interpolate(logits, size=rgb.shape[1:3], mode="bilinear", align_corners=False)
    return logits.argmax(1).to(torch.uint8).numpy()


def to_input(rgb: np.ndarray, size: tuple[int, int] = INPUT_SIZE) -> torch.Tensor:
    """(N, H, W, 3) uint8 -> (N, 3, h, w) float at `size` (width, height)."""
    import cv2

    if rgb.shape[2:0:-1] != tuple(size):
        rgb = np.stack([cv2.resize(im, tuple(size), interpolation=cv2.INTER_AREA) for im in rgb])
    return torch.from_numpy(np.ascontiguousarray(rgb)).permute(0, 3, 1, 2).float()


def to_target(label: np.ndarray, size: tuple[int, int] = INPUT_SIZE) -> torch.Tensor:
    """(N, H, W) uint8 classes -> (N, h, w) long at `size` (width, height; nearest)."""
    import cv2

    if label.shape[2:0:-1] != tuple(size):
        label = np.stack([cv2.resize(im, tuple(size), interpolation=cv2.INTER_NEAREST) for im in label])
    return torch.from_numpy(label.astype(np.int64))


def save_segmenter(path: str | Path, model: SegNet, meta: dict) -> Path:
    from safetensors.torch import save_file

    from pixnav_cli.interrupts import replace_atomically

    tensors = {k: v.detach().contiguous() for k, v in model.state_dict().items()}
    header = {"format": FORMAT, "classes": json.dumps(CLASSES), "width": str(model.width),
              "input_size": json.dumps(list(model.input_size)), "meta": json.dumps(meta)}
    return replace_atomically(path, lambda tmp: save_file(tensors, str(tmp), metadata=header), f"segmenter {path}")


def read_segmenter(path: str | Path) -> tuple[SegNet, dict]:
    """A checkpoint written by `save_segmenter` (refused with the fix when it is not one)."""
    path = Path(path)
    header, state = read_weights(path, "segmenter", "build one with `make perception`, or give its path")
    if header.get("format") != FORMAT or json.loads(header.get("classes", "[]")) != list(CLASSES):
        raise InputError(f"{path} is not a pixnav segmenter for these {len(CLASSES)} classes: rebuild it with `make perception`")
    try:
        size = tuple(int(v) for v in json.loads(header.get("input_size", json.dumps(INPUT_SIZE))))
        model = SegNet(width=int(header["width"]), input_size=size)
        model.load_state_dict(state)
    except (ValueError, TypeError, KeyError, RuntimeError) as exc:
        raise InputError(f"{path} has a damaged segmenter header or weights ({str(exc).splitlines()[0]}): rebuild it with "
                         "`make perception`") from None
    return model.eval(), json.loads(header.get("meta", "{}"))


class Segmenter:
    """Labels RGB images with a trained `SegNet`."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.model, self.meta = read_segmenter(path)

    def labels(self, rgb: np.ndarray) -> np.ndarray:
        """(H, W, 3) uint8 -> (H, W) uint8 class ids at the image's own size."""
        return predict(self.model, rgb[None])[0]


#: the shipped segmenter (`make perception` builds it; docs/perception.md is its model card)
SHIPPED = Path(__file__).resolve().parents[1] / "assets" / "perception.safetensors"


def segmenter_path(configured: str = "") -> Path:
    """`planner.segmenter`, or the shipped file when it is empty."""
    return Path(configured).expanduser() if configured else SHIPPED


_LOADED: dict[Path, Segmenter] = {}


def load_segmenter(configured: str = "") -> Segmenter:
    """The segmenter of `planner.segmenter` (the shipped one when empty), loaded once per process."""
    path = segmenter_path(configured).resolve()
    if path not in _LOADED:
        if not path.is_file():
            where = "this install lacks the shipped segmenter" if not configured else f"no segmenter at {path}"
            raise InputError(f"{where}: build it with `make perception`, or set planner.segmenter to a .safetensors "
                             "file it wrote")
        _LOADED[path] = Segmenter(path)
    return _LOADED[path]
