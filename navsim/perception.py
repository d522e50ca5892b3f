"""The perception encoder: a small ResNet trained on rendered views of training scenes.

ImageNet weights cannot be downloaded here, so the stand-in for the thesis' ResNet-18 is
pretrained on a multi-label task: which object categories are visible in a view (labels
from the segmentation masks, the visibility rule of `navsim.visibility`). It is then
frozen; its 512-d pooled features feed the offline cache.
"""

from __future__ import annotations

import hashlib
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from navsim.catalog import CATEGORIES, ROOM_TYPES, SPLITS, STRUCTURE
from navsim.generator import generate_scene
from navsim.truth import nav_cache_dir
from navsim.views import OBJECT_CATEGORY
from navsim.visibility import VisibilityConfig, pixel_counts
from navsim.world import World
from reports.records import atomic_write

INPUT = 64  # the encoder sees views resized to INPUT x INPUT
OBJECTS = tuple(c for c in CATEGORIES if c not in STRUCTURE)
# The held-out views are drawn with the seed + this, apart from the training views.
VAL_VIEWS_OFFSET = 1
OBJECT_IDS = np.flatnonzero(OBJECT_CATEGORY)


@dataclass
class PerceptionConfig:
    """How the encoder is trained."""

    views_per_scene: int = 120
    """Sampled training views per training scene."""
    val_views_per_scene: int = 40
    """Held-out views per val scene (for mAP)."""
    epochs: int = 6
    """Passes over the training views."""
    batch: int = 64
    """Minibatch size."""
    lr: float = 1e-3
    """Adam learning rate."""
    seed: int = 0
    """View sampling and initialisation."""
    rooms: tuple[str, ...] = ROOM_TYPES
    """Room types whose scenes are used."""
    train_scenes: tuple[int, ...] = tuple(SPLITS["train"])
    """Scene indices trained on."""
    val_scenes: tuple[int, ...] = tuple(SPLITS["val"])
    """Scene indices for held-out mAP."""
    threads: int = 1
    """Torch CPU threads."""
    render_resolution: int = 128
    """Views are rendered at this size, then area-resized to the encoder input exactly as
    cached views are."""


class _Block(nn.Module):
    def __init__(self, cin: int, cout: int, stride: int):
        super().__init__()
        self.c1 = nn.Conv2d(cin, cout, 3, stride, 1, bias=False)
        self.b1 = nn.BatchNorm2d(cout)
        self.c2 = nn.Conv2d(cout, cout, 3, 1, 1, bias=False)
        self.b2 = nn.BatchNorm2d(cout)
        self.skip = nn.Sequential(nn.Conv2d(cin, cout, 1, stride, bias=False),
                                  nn.BatchNorm2d(cout))

    def forward(self, x):
        y = F.relu(self.b1(self.c1(x)))
        return F.relu(self.b2(self.c2(y)) + self.skip(x))


class Encoder(nn.Module):
    """ResNet-style: strided stem, four residual stages (64 px in, 2 px out), global pool
    -> 512-d. About 37 M multiply-adds per view, so it trains on one CPU core."""

    def __init__(self, n_labels: int = len(OBJECTS)):
        super().__init__()
        self.stem = nn.Sequential(nn.Conv2d(3, 24, 3, 2, 1, bias=False), nn.BatchNorm2d(24),
                                  nn.ReLU())
        self.stages = nn.Sequential(_Block(24, 48, 2), _Block(48, 96, 2), _Block(96, 192, 2),
                                    _Block(192, 512, 2))
        self.head = nn.Linear(512, n_labels)

    def features(self, x: torch.Tensor) -> torch.Tensor:
        return self.stages(self.stem(x)).mean(dim=(2, 3))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.head(self.features(x))


def _prep(rgb: np.ndarray) -> torch.Tensor:
    x = torch.from_numpy(np.ascontiguousarray(rgb)).permute(0, 3, 1, 2).float() / 255.0
    if x.shape[-1] != INPUT:
        x = F.interpolate(x, size=(INPUT, INPUT), mode="area")
    return (x - 0.5) / 0.25


@torch.no_grad()
def encode_images(model: Encoder, rgb: np.ndarray, batch: int = 256) -> np.ndarray:
    """512-d features (float32) of uint8 (N, R, R, 3) views."""
    model.eval()
    out = [model.features(_prep(rgb[i:i + batch])).numpy() for i in range(0, len(rgb), batch)]
    return np.concatenate(out) if out else np.zeros((0, 512), np.float32)


# ---- data ---------------------------------------------------------------------------
def sample_views(scenes: list[tuple[str, int]], per_scene: int, seed: int,
                 vis: VisibilityConfig = VisibilityConfig(), progress=None,
                 rgb_resolution: int | None = None):
    """Random views of `scenes`: (rgb, labels, room ids), where labels[i, j] = 1 when object
    category OBJECTS[j] is visible in view i (the segmentation mask at the visibility
    resolution). RGB is rendered at `rgb_resolution` (default: the visibility one)."""
    world = World()
    rgbs, labels, rooms = [], [], []
    for n, (room, index) in enumerate(scenes):
        scene = generate_scene(room, index)
        grid = scene.grid()
        world.load(scene)
        rng = np.random.default_rng([seed, ROOM_TYPES.index(room), index])
        states = rng.choice(grid.n_states, min(per_scene, grid.n_states), replace=False)
        for s in states:
            pose = grid.pose(int(s))
            rgb, seg = world.render(*pose, vis.resolution)
            if rgb_resolution and rgb_resolution != vis.resolution:
                rgb, _ = world.render(*pose, rgb_resolution, seg=False)
            y = np.zeros(len(CATEGORIES), np.uint8)
            for k, count in pixel_counts(seg).items():
                if count >= vis.min_pixels:
                    y[world.category_of_item[k]] = 1
            rgbs.append(rgb)
            labels.append(y[OBJECT_IDS])
            rooms.append(ROOM_TYPES.index(room))
        if progress:
            progress(n + 1)
    world.close()
    return np.stack(rgbs), np.stack(labels), np.array(rooms, np.int8)


def average_precision(scores: np.ndarray, labels: np.ndarray) -> np.ndarray:
    """Per-column AP (NaN for columns without positives)."""
    out = np.full(labels.shape[1], np.nan)
    for j in range(labels.shape[1]):
        y = labels[:, j].astype(bool)
        if not y.any():
            continue
        order = np.argsort(-scores[:, j], kind="stable")
        hits = y[order]
        precision = np.cumsum(hits) / np.arange(1, len(hits) + 1)
        out[j] = precision[hits].mean()
    return out


# ---- training -----------------------------------------------------------------------
def train_encoder(cfg: PerceptionConfig, out: Path, progress=None) -> dict:
    """Train on views of training scenes, report held-out mAP on val scenes, save to `out`."""
    leaked = set(cfg.train_scenes) & (set(SPLITS["val"]) | set(SPLITS["test"]))
    if leaked:
        raise ValueError(f"the encoder may only train on training scenes; {min(leaked)} is not one")
    torch.set_num_threads(cfg.threads)
    torch.manual_seed(cfg.seed)
    train = [(r, i) for r in cfg.rooms for i in cfg.train_scenes]
    val = [(r, i) for r in cfg.rooms for i in cfg.val_scenes]
    xtr, ytr, _ = sample_views(train, cfg.views_per_scene, cfg.seed,
                               progress=lambda n: progress and progress("render train", n,
                                                                        len(train)),
                               rgb_resolution=cfg.render_resolution)
    xva, yva, _ = sample_views(val, cfg.val_views_per_scene, cfg.seed + VAL_VIEWS_OFFSET,
                               progress=lambda n: progress and progress("render val", n, len(val)),
                               rgb_resolution=cfg.render_resolution)
    model = Encoder()
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr)
    xt = torch.cat([_prep(xtr[i:i + 512]) for i in range(0, len(xtr), 512)])
    yt = torch.from_numpy(ytr).float()
    del xtr
    gen = torch.Generator().manual_seed(cfg.seed)
    steps = (len(xt) + cfg.batch - 1) // cfg.batch
    for epoch in range(cfg.epochs):
        model.train()
        perm = torch.randperm(len(xt), generator=gen)
        for b in range(steps):
            idx = perm[b * cfg.batch:(b + 1) * cfg.batch]
            x = xt[idx]
            if torch.rand(1, generator=gen).item() < 0.5:
                x = x.flip(3)  # mirror views: same visible set
            loss = F.binary_cross_entropy_with_logits(model(x), yt[idx])
            opt.zero_grad()
            loss.backward()
            opt.step()
        if progress:
            progress("train", epoch + 1, cfg.epochs)
    model.eval()
    with torch.no_grad():
        scores = torch.cat([model(_prep(xva[i:i + 256])) for i in range(0, len(xva), 256)])
    ap = average_precision(scores.numpy(), yva)
    result = {"val_map": float(np.nanmean(ap)), "train_views": len(xt), "val_views": len(xva),
              "ap": {OBJECTS[j]: float(v) for j, v in enumerate(ap) if not np.isnan(v)},
              "config": asdict(cfg), "input": INPUT, "labels": list(OBJECTS)}
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    blob = {"state_dict": model.state_dict(), "meta": result}
    atomic_write(out, lambda tmp: torch.save(blob, tmp))
    return result


def default_encoder_path() -> Path:
    return nav_cache_dir() / "perception" / "encoder.pt"


def encoder_fingerprint(path: str | Path) -> str:
    try:
        return hashlib.sha1(Path(path).read_bytes()).hexdigest()[:16]
    except OSError as exc:
        raise ValueError(f"cannot read encoder {path}: {exc.strerror}") from None


def load_encoder(path: str | Path) -> Encoder:
    try:
        blob = torch.load(path, map_location="cpu", weights_only=False)
        model = Encoder(len(blob["meta"]["labels"]))
        model.load_state_dict(blob["state_dict"])
    except (OSError, KeyError, RuntimeError, EOFError) as exc:
        raise ValueError(f"encoder {path} is missing or corrupt: {exc}") from None
    model.eval()
    for p in model.parameters():
        p.requires_grad_(False)
    return model
