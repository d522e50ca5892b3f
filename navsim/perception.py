"""Training the perception encoder (`navsim.encoder`) on views of training scenes.

Supervision comes from the renderer (`navsim.labels`): per cell of the 4 x 4 map, which
categories it shows, whether a visible instance of each is within 1 m / 1.5 m of the agent
(the success rule of setups 1 and 2), and its mean depth; per view, which categories are
visible (today's multi-label task, scored as mAP on val scenes) and for which Stop would
succeed. Views are sampled from training scenes only; the held-out views of val scenes
give the mAP. A share of the training views is drawn from states within 1.5 m of a
target (the success states of setup 2), where the distance heads have positives.
"""

from __future__ import annotations

import os
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch
from torch.nn import functional as F

from navsim import truth
from navsim.catalog import CATEGORIES, ROOM_TYPES, SPLITS, STRUCTURE, TARGETS
from navsim.encoder import (
    FEATURE_SHAPE,
    GRID,
    INPUT,
    NEAR_DISTANCES,
    Encoder,
    bf16_supported,
    default_encoder_path,
    encode_images,
    encoder_fingerprint,
    load_encoder,
    prep,
)
from navsim.generator import generate_scene
from navsim.labels import N_CATEGORIES, render_labelled
from navsim.visibility import VisibilityConfig, pixel_counts
from navsim.world import RENDERER, World
from reports.records import atomic_write

__all__ = ["OBJECTS", "Encoder", "PerceptionConfig", "ViewSet", "average_precision",
           "default_encoder_path", "encode_images", "encoder_fingerprint", "load_encoder",
           "sample_labelled_views", "sample_views", "train_encoder"]

OBJECTS = tuple(c for c in CATEGORIES if c not in STRUCTURE)
OBJECT_IDS = np.flatnonzero([c not in STRUCTURE for c in CATEGORIES])
# The held-out views are drawn with the seed + this, apart from the training views.
VAL_VIEWS_OFFSET = 1


@dataclass
class PerceptionConfig:
    """How the encoder is trained."""

    views_per_scene: int = 400
    """Sampled training views per training scene (150 views and 12 epochs: held-out mAP
    70.2 %; 400 and 20: 73.3 %, at 4.4 times the view-epochs)."""
    val_views_per_scene: int = 40
    """Held-out views per val scene (for mAP)."""
    epochs: int = 20
    """Passes over the training views (each view also seen mirrored, at random)."""
    batch: int = 64
    """Minibatch size."""
    lr: float = 2e-3
    """Peak Adam learning rate (one-cycle schedule)."""
    weight_decay: float = 1e-4
    """AdamW weight decay."""
    seed: int = 0
    """View sampling and initialisation."""
    rooms: tuple[str, ...] = ROOM_TYPES
    """Room types whose scenes are used."""
    train_scenes: tuple[int, ...] = tuple(SPLITS["train"])
    """Scene indices trained on."""
    val_scenes: tuple[int, ...] = tuple(SPLITS["val"])
    """Scene indices for held-out mAP."""
    threads: int = 0
    """Torch CPU threads while training (0: one per core)."""
    workers: int = 0
    """Processes rendering the views (0: one per core; 1: in this process)."""
    render_resolution: int = INPUT
    """Views are rendered at this size (the cache's), then resized to the encoder input
    exactly as cached views are."""
    near_fraction: float = 0.25
    """Share of the training views drawn from states within 1.5 m of a visible target."""
    depth_weight: float = 1.0
    """Weight of the per-cell log-depth loss."""
    colour_jitter: float = 0.15
    """Per view, brightness and each channel's gain are scaled by U(1 - j, 1 + j): instances
    of new scenes differ in colour."""
    bf16: bool = True
    """Train with bfloat16 convolutions where the CPU has them (about 2.5x faster here)."""


# ---- data ---------------------------------------------------------------------------
def sample_views(scenes: list[tuple[str, int]], per_scene: int, seed: int,
                 vis: VisibilityConfig = VisibilityConfig(), progress=None,
                 rgb_resolution: int | None = None):
    """Random views of `scenes`: (rgb, labels, room ids), where labels[i, j] = 1 when object
    category OBJECTS[j] is visible in view i (the segmentation mask at the visibility
    resolution). RGB is rendered at `rgb_resolution` (default: the visibility one). The
    co-location prior counts these labels."""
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


@dataclass
class ViewSet:
    """Rendered views with their labels (`navsim.labels.ViewLabels`, stacked)."""

    rgb: np.ndarray
    """(N, R, R, 3) uint8."""
    counts: np.ndarray
    """(N, N_CATEGORIES, G, G) uint16 pixels per category and cell."""
    distance: np.ndarray
    """(N, N_CATEGORIES, G, G) float16 floor distance of the nearest visible instance."""
    depth: np.ndarray
    """(N, G, G) float16 mean z-depth (m)."""
    visible: np.ndarray
    """(N, N_CATEGORIES) uint8 visible by the success rule."""
    rooms: np.ndarray
    """(N,) room type index."""
    scenes: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int16))
    """(N,) scene index."""

    @staticmethod
    def concat(parts: list[ViewSet]) -> ViewSet:
        return ViewSet(**{k: np.concatenate([getattr(p, k) for p in parts])
                          for k in ViewSet.__dataclass_fields__})


def _scene_views(room: str, index: int, n: int, seed: int, resolution: int, grid: int,
                 near_fraction: float) -> ViewSet:
    """`n` labelled views of one scene: a `near_fraction` share from states within 1.5 m of
    a visible target, the rest uniform over the other states."""
    scene = generate_scene(room, index)
    g = scene.grid()
    rng = np.random.default_rng([seed, ROOM_TYPES.index(room), index])
    n = min(n, g.n_states)
    near = np.zeros(0, np.int64)
    if near_fraction > 0:
        truth.precompute_success(room, index)  # both setups: the cache reads them later
        sets = truth.scene_success(room, index, max(NEAR_DISTANCES))
        pool = np.unique(np.concatenate([sets[t] for t in TARGETS[room]]))
        near = rng.choice(pool, min(len(pool), round(near_fraction * n)), replace=False)
    rest = np.setdiff1d(np.arange(g.n_states), near)
    states = np.concatenate([near, rng.choice(rest, n - len(near), replace=False)])
    world = World()
    world.load(scene)
    rgbs, labs = [], []
    for s in states:
        rgb, lab = render_labelled(world, g.pose(int(s)), resolution, grid)
        rgbs.append(rgb)
        labs.append(lab)
    world.close()
    return ViewSet(rgb=np.stack(rgbs), counts=np.stack([v.counts for v in labs]),
                   distance=np.stack([v.distance for v in labs]),
                   depth=np.stack([v.depth for v in labs]),
                   visible=np.stack([v.visible for v in labs]),
                   rooms=np.full(n, ROOM_TYPES.index(room), np.int8),
                   scenes=np.full(n, index, np.int16))


def _scene_views_job(args) -> ViewSet:
    return _scene_views(*args)


def sample_labelled_views(scenes: list[tuple[str, int]], per_scene: int, seed: int,
                          resolution: int = INPUT, grid: int = GRID,
                          near_fraction: float = 0.0, workers: int = 1,
                          progress=None) -> ViewSet:
    """Labelled views of `scenes` (`_scene_views`), rendered by `workers` processes."""
    jobs = [(r, i, per_scene, seed, resolution, grid, near_fraction) for r, i in scenes]
    out: list[ViewSet | None] = [None] * len(jobs)
    if workers <= 1 or len(jobs) <= 1:
        for k, job in enumerate(jobs):
            out[k] = _scene_views_job(job)
            if progress:
                progress(k + 1)
    else:
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor, as_completed

        with ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn")) as ex:
            futs = {ex.submit(_scene_views_job, j): k for k, j in enumerate(jobs)}
            for done, fut in enumerate(as_completed(futs), 1):
                out[futs[fut]] = fut.result()
                if progress:
                    progress(done)
    return ViewSet.concat(out)


# ---- metrics ------------------------------------------------------------------------
def average_precision(scores: np.ndarray, labels: np.ndarray) -> np.ndarray:
    """Per-column AP: the mean, over a column's positives, of the precision among the
    samples ranked at or above it (ties broken by order); NaN for columns without
    positives."""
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


def presence_threshold(resolution: int, vis: VisibilityConfig = VisibilityConfig()) -> int:
    """Pixels a category needs in a cell to count as present there: one pixel of the
    visibility mask, scaled to the view's resolution."""
    return max(1, round((resolution / vis.resolution) ** 2))


# ---- training -----------------------------------------------------------------------
def _targets(v: ViewSet, resolution: int) -> dict[str, torch.Tensor]:
    dist = torch.from_numpy(v.distance.astype(np.float32))
    return {
        "presence": torch.from_numpy(v.counts >= presence_threshold(resolution)).float(),
        "near": torch.stack([dist <= d for d in NEAR_DISTANCES], dim=1).float(),
        "visible": torch.from_numpy(v.visible).float(),
        "success": (dist <= NEAR_DISTANCES[0]).flatten(2).any(dim=2).float(),
        "log_depth": torch.from_numpy(np.log(v.depth.astype(np.float32))),
    }


def _flip(t: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    """Labels of the mirrored views: cell columns reversed; view-level labels unchanged."""
    return {k: (v.flip(-1) if v.dim() >= 3 else v) for k, v in t.items()}


def _jitter(x: torch.Tensor, amount: float, gen: torch.Generator) -> torch.Tensor:
    """Scale each view's brightness and channel gains by U(1 - amount, 1 + amount), in the
    normalised space of `prep` (x_n = (x - 0.5) / 0.25, so x * g becomes g x_n + 2 (g - 1))."""
    B = x.shape[0]
    g = 1 + amount * (2 * torch.rand(B, 1, 1, 1, generator=gen) - 1)
    g = g * (1 + amount * (2 * torch.rand(B, 3, 1, 1, generator=gen) - 1))
    return g * x + 2 * (g - 1)


def losses(out: dict[str, torch.Tensor], tgt: dict[str, torch.Tensor],
           depth_weight: float = 1.0) -> dict[str, torch.Tensor]:
    """Each BCE is summed over categories (rare positives keep their weight) and averaged
    over views and cells."""
    B = out["visible"].shape[0]
    cells = out["presence"].shape[-1] * out["presence"].shape[-2]

    def bce(a, b, per):
        return F.binary_cross_entropy_with_logits(a, b, reduction="sum") / per

    return {
        "presence": bce(out["presence"], tgt["presence"], B * cells),
        "near": bce(out["near"], tgt["near"], B * cells),
        "visible": bce(out["visible"], tgt["visible"], B),
        "success": bce(out["success"], tgt["success"], B),
        "depth": depth_weight * _masked_smooth_l1(out["log_depth"], tgt["log_depth"]),
    }


def _masked_smooth_l1(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Smooth L1 over the cells that have a depth label (NaN: none)."""
    ok = torch.isfinite(target)
    if not ok.any():
        return pred.sum() * 0.0
    return F.smooth_l1_loss(pred[ok], target[ok])


@torch.no_grad()
def predict(model: Encoder, rgb: np.ndarray, batch: int = 256) -> dict[str, np.ndarray]:
    model.eval()
    parts = []
    for i in range(0, len(rgb), batch):
        out = model(prep(rgb[i:i + batch]))
        parts.append({k: v.float().numpy() for k, v in out.items()})
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


def evaluate(model: Encoder, views: ViewSet, resolution: int) -> dict:
    """Held-out figures: view-level mAP over object categories (the goal), per-cell presence
    mAP, AP of the view-level success head per target, depth error."""
    pred = predict(model, views.rgb)
    ap = average_precision(pred["visible"][:, OBJECT_IDS], views.visible[:, OBJECT_IDS])
    t = _targets(views, resolution)
    cell = lambda a: a.transpose(0, 2, 3, 1).reshape(-1, a.shape[1])  # noqa: E731
    cell_ap = average_precision(cell(pred["presence"])[:, OBJECT_IDS],
                                cell(t["presence"].numpy())[:, OBJECT_IDS])
    targets = sorted({CATEGORIES.index(x) for r in ROOM_TYPES for x in TARGETS[r]})
    succ = average_precision(pred["success"][:, targets], t["success"].numpy()[:, targets])
    depth_err = np.abs(np.exp(pred["log_depth"]) - views.depth.astype(np.float32))
    depth_err = depth_err[np.isfinite(depth_err)]
    return {"val_map": float(np.nanmean(ap)),
            "ap": {OBJECTS[j]: float(v) for j, v in enumerate(ap) if not np.isnan(v)},
            "cell_map": float(np.nanmean(cell_ap)),
            "success_ap": {CATEGORIES[c]: float(v) for c, v in zip(targets, succ, strict=True)
                           if not np.isnan(v)},
            "depth_mae_m": float(depth_err.mean())}


def _check_scenes(cfg: PerceptionConfig) -> None:
    leaked = set(cfg.train_scenes) & (set(SPLITS["val"]) | set(SPLITS["test"]))
    if leaked:
        raise ValueError(f"the encoder may only train on training scenes; {min(leaked)} is "
                         "not one")


def train_encoder(cfg: PerceptionConfig, out: Path, progress=None) -> dict:
    """Train on views of training scenes, report held-out figures on val scenes, save to
    `out`. `progress(stage, done, total)` follows rendering and epochs."""
    _check_scenes(cfg)
    t0 = time.perf_counter()
    workers = cfg.workers or os.cpu_count() or 1
    train = [(r, i) for r in cfg.rooms for i in cfg.train_scenes]
    val = [(r, i) for r in cfg.rooms for i in cfg.val_scenes]
    res = cfg.render_resolution

    def stage(name, total):
        return (lambda n: progress(name, n, total)) if progress else None

    tr = sample_labelled_views(train, cfg.views_per_scene, cfg.seed, res, GRID,
                               cfg.near_fraction, workers, stage("render train views",
                                                                 len(train)))
    va = sample_labelled_views(val, cfg.val_views_per_scene, cfg.seed + VAL_VIEWS_OFFSET, res,
                               GRID, 0.0, workers, stage("render val views", len(val)))
    t_render = time.perf_counter() - t0
    model, stats = fit(tr, cfg, stage("train encoder (epochs)", cfg.epochs))
    n_train = len(tr.rgb)
    del tr
    t_train = time.perf_counter() - t0 - t_render
    result = evaluate(model, va, res)
    t_eval = time.perf_counter() - t0 - t_render - t_train
    result.update(train_views=n_train, val_views=len(va.rgb), config=asdict(cfg),
                  input=INPUT, feature_shape=list(FEATURE_SHAPE), n_categories=N_CATEGORIES,
                  renderer=RENDERER,
                  labels=list(CATEGORIES), train_loss=stats,
                  seconds={"render": round(t_render, 1), "train": round(t_train, 1),
                           "evaluate": round(t_eval, 1)})
    save_encoder(model, result, out)
    return result


def save_encoder(model: Encoder, meta: dict, out: Path) -> None:
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    blob = {"state_dict": model.state_dict(), "meta": meta}
    atomic_write(out, lambda tmp: torch.save(blob, tmp))


def fit(views: ViewSet, cfg: PerceptionConfig, progress=None) -> tuple[Encoder, list[dict]]:
    """Minibatch AdamW on the summed losses, one-cycle learning rate, random mirroring."""
    threads = cfg.threads or os.cpu_count() or 1
    before = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        torch.manual_seed(cfg.seed)
        model = Encoder()
        gen = torch.Generator().manual_seed(cfg.seed)
        x_all = torch.from_numpy(views.rgb)  # uint8, normalised per batch
        t_all = _targets(views, views.rgb.shape[1])
        n = len(x_all)
        steps = max(1, (n + cfg.batch - 1) // cfg.batch)
        opt = torch.optim.AdamW(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
        sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=cfg.lr,
                                                    total_steps=steps * cfg.epochs,
                                                    pct_start=0.15)
        stats = []
        fast = cfg.bf16 and bf16_supported()
        for epoch in range(cfg.epochs):
            model.train()
            perm = torch.randperm(n, generator=gen)
            sums: dict[str, float] = {}
            for b in range(steps):
                idx = perm[b * cfg.batch:(b + 1) * cfg.batch]
                x = prep(x_all[idx].numpy())
                tgt = {k: v[idx] for k, v in t_all.items()}
                if torch.rand(1, generator=gen).item() < 0.5:
                    x, tgt = x.flip(-1), _flip(tgt)
                if cfg.colour_jitter > 0:
                    x = _jitter(x, cfg.colour_jitter, gen)
                with torch.autocast("cpu", dtype=torch.bfloat16, enabled=fast):
                    out = model(x)
                parts = losses({k: v.float() for k, v in out.items()}, tgt, cfg.depth_weight)
                loss = sum(parts.values())
                opt.zero_grad()
                loss.backward()
                opt.step()
                sched.step()
                for k, v in parts.items():
                    sums[k] = sums.get(k, 0.0) + float(v.detach()) / steps
            stats.append({k: round(v, 4) for k, v in sums.items()})
            if progress:
                progress(epoch + 1)
    finally:
        torch.set_num_threads(before)
    model.eval()
    for p in model.parameters():
        p.requires_grad_(False)
    return model, stats
