"""The frozen perception encoder: 128 px views in, a (128, 4, 4) feature map out.

No pretrained weights can be downloaded here, so the stand-in for the thesis' ResNet-18 is
trained from scratch on rendered views of training scenes (`navsim.perception`), with the
supervision the renderer gives for free (`navsim.labels`). It keeps the spatial map (SAVN
feeds its policy a 7 x 7 one) instead of pooling it away: at success states the small
targets cover a few dozen pixels, and whether Stop succeeds depends on how far they are.

The map is the last ReLU layer; the heads are 1 x 1 convolutions on it, so what they
predict per cell (which categories, within 1 m / 1.5 m or not, how deep) is a linear
function of the cached features of that cell.
"""

from __future__ import annotations

import hashlib
import math
from pathlib import Path

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from navsim.labels import N_CATEGORIES
from navsim.truth import nav_cache_dir

INPUT = 128
"""The encoder sees views resized to INPUT x INPUT (renders of another size are resized)."""
GRID = 4
"""Cells per side of the feature map (stride 32)."""
CHANNELS = 128
"""Channels of the feature map."""
FEATURE_SHAPE = (CHANNELS, GRID, GRID)
NEAR_DISTANCES = (1.0, 1.5)
"""The near heads: an instance visible by the success rule within these floor distances (m),
the success distances of setups 1 and 2."""


def _conv(cin: int, cout: int, k: int = 3, stride: int = 1) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(cin, cout, k, stride, (k - 1) // 2 if k == 3 else 0,
                                   bias=False),
                         nn.BatchNorm2d(cout), nn.ReLU(inplace=True))


class Encoder(nn.Module):
    """4 x 4 patch stem (128 -> 32 px, so a small object's pixels are seen at full
    resolution), then 3 x 3 convolutions down to 4 x 4 cells; the last three at 4 x 4 give
    every cell the whole view as context (receptive field 220 px). About 28 M
    multiply-adds per view."""

    def __init__(self, n_categories: int = N_CATEGORIES, channels: int = CHANNELS):
        super().__init__()
        self.n_categories = n_categories
        self.body = nn.Sequential(
            _conv(3, 32, 4, 4),
            _conv(32, 64, stride=2),
            _conv(64, 128, stride=2), _conv(128, 128),
            _conv(128, 128, stride=2), _conv(128, 128),
            _conv(128, channels),
        )
        n = n_categories
        self.presence = nn.Conv2d(channels, n, 1)
        self.view = nn.Conv2d(channels, n, 1)
        self.near = nn.Conv2d(channels, n * len(NEAR_DISTANCES), 1)
        self.depth = nn.Conv2d(channels, 1, 1)
        # start every category rare (p = 0.01 per cell, about 0.02 per view after the soft
        # maximum over 16 cells): otherwise the first hundreds of steps only learn biases
        for head in (self.presence, self.view, self.near):
            nn.init.constant_(head.bias, -4.6)
        nn.init.constant_(self.view.bias, -4.6 - math.log(GRID * GRID))
        nn.init.constant_(self.depth.bias, math.log(2.0))
        # channels-last convolutions: encoding 1.7x as fast on this CPU (training alike)
        self.to(memory_format=torch.channels_last)

    def features(self, x: torch.Tensor) -> torch.Tensor:
        """(B, 3, INPUT, INPUT) normalised views -> (B, C, GRID, GRID) map."""
        return self.body(x)

    def heads(self, f: torch.Tensor) -> dict[str, torch.Tensor]:
        """Per-cell logits (presence, near per distance), view-level logits (visible: a soft
        maximum over cells; success: the same over the 1 m near logits) and log depth."""
        B, _, G, _ = f.shape
        near = self.near(f).reshape(B, len(NEAR_DISTANCES), self.n_categories, G, G)
        view = self.view(f)
        return {"presence": self.presence(f), "near": near,
                "visible": _soft_max_cells(view), "success": _soft_max_cells(near[:, 0]),
                "log_depth": self.depth(f)[:, 0]}

    def forward(self, x: torch.Tensor) -> dict[str, torch.Tensor]:
        return self.heads(self.features(x))


def _soft_max_cells(logits: torch.Tensor) -> torch.Tensor:
    """(B, n, G, G) -> (B, n): log-sum-exp over the cells (a smooth maximum)."""
    return torch.logsumexp(logits.flatten(2), dim=2)


def prep(rgb: np.ndarray | torch.Tensor) -> torch.Tensor:
    """uint8 (N, R, R, 3) views -> the encoder's normalised (N, 3, INPUT, INPUT) input,
    channels-last in memory as the encoder's convolutions are."""
    if isinstance(rgb, np.ndarray) and rgb.dtype == np.uint8 and rgb.shape[1:] == (INPUT, INPUT, 3):
        # a byte has 256 values: look them up (the table is the formula below) instead of
        # three passes over the floats; views are channels-last already
        return torch.from_numpy(_NORMALISED[rgb]).permute(0, 3, 1, 2)
    x = torch.as_tensor(np.ascontiguousarray(rgb)).permute(0, 3, 1, 2).float() / 255.0
    if x.shape[-1] > INPUT:
        x = F.interpolate(x, size=(INPUT, INPUT), mode="area")
    elif x.shape[-1] < INPUT:
        x = F.interpolate(x, size=(INPUT, INPUT), mode="bilinear", align_corners=False)
    return _normalise(x).contiguous(memory_format=torch.channels_last)


def _normalise(x: torch.Tensor) -> torch.Tensor:
    return (x - 0.5) / 0.25


_NORMALISED = _normalise(torch.arange(256, dtype=torch.float32) / 255.0).numpy()


def bf16_supported() -> bool:
    """bfloat16 convolutions where the CPU has them natively (about 4x faster here); the map
    is stored as float16 anyway."""
    try:
        return bool(torch.ops.mkldnn._is_mkldnn_bf16_supported())
    except (AttributeError, RuntimeError):
        return False


@torch.no_grad()
def encode_images(model: Encoder, rgb: np.ndarray, batch: int = 256) -> np.ndarray:
    """float32 (N, C, GRID, GRID) feature maps of uint8 (N, R, R, 3) views."""
    model.eval()
    out = []
    for i in range(0, len(rgb), batch):
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16_supported()):
            f = model.features(prep(rgb[i:i + batch]))
        out.append(f.float().contiguous().numpy())
    shape = (0, *FEATURE_SHAPE)
    return np.concatenate(out) if out else np.zeros(shape, np.float32)


def default_encoder_path() -> Path:
    return nav_cache_dir() / "perception" / "encoder.pt"


def encoder_fingerprint(path: str | Path) -> str:
    try:
        return hashlib.sha1(Path(path).read_bytes()).hexdigest()[:16]
    except OSError as exc:
        raise ValueError(f"cannot read encoder {path}: {exc.strerror}") from None


def _blob(path: str | Path) -> dict:
    try:
        blob = torch.load(path, map_location="cpu", weights_only=False)
        blob["meta"]["feature_shape"]  # noqa: B018 - encoders before the map lack it
        return blob
    except (OSError, KeyError, TypeError, RuntimeError, EOFError) as exc:
        raise ValueError(f"encoder {path} is missing or corrupt, or from before the feature "
                         f"map (retrain it: `oih nav perception train`): {exc}") from None


def load_encoder(path: str | Path) -> Encoder:
    blob = _blob(path)
    try:
        model = Encoder(blob["meta"]["n_categories"], blob["meta"]["feature_shape"][0])
        model.load_state_dict(blob["state_dict"])
    except (KeyError, RuntimeError) as exc:
        raise ValueError(f"encoder {path} is corrupt: {exc}") from None
    model.eval()
    for p in model.parameters():
        p.requires_grad_(False)
    return model


def encoder_feature_shape(path: str | Path) -> tuple[int, ...]:
    """The (C, H, W) of the maps the encoder at `path` produces (from its metadata)."""
    return tuple(int(v) for v in _blob(path)["meta"]["feature_shape"])
