"""The success probe: can a linear read-out of the cached features tell where Stop succeeds?

For each target t, a logistic regression on the flattened feature maps of every state of
the training scenes of the room types that have t predicts "Stop would succeed here for
t" (the env's rule: an instance visible and within the setup's distance; the cache holds
the success states). Its AUC on the states of the val scenes is the figure: features
that memorise training scenes score well on training states only.

The L2 strength is chosen per target on training scenes alone (the last quarter of them
held out; with a single training scene, the middle of the grid), then the probe is
refitted on all of them; val scenes are only scored.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from scipy.stats import rankdata

from navsim.cache import CachedViews
from navsim.catalog import ROOM_TYPES, SPLITS, TARGETS


def auc(scores: np.ndarray, labels: np.ndarray) -> float:
    """Area under the ROC curve: the chance that a random positive scores above a random
    negative, ties counting half (Mann-Whitney U); NaN without both classes."""
    y = np.asarray(labels, bool)
    n_pos, n_neg = int(y.sum()), int((~y).sum())
    if n_pos == 0 or n_neg == 0:
        return float("nan")
    ranks = rankdata(scores)
    return float((ranks[y].sum() - n_pos * (n_pos + 1) / 2) / (n_pos * n_neg))


def fit_logistic(x: torch.Tensor, y: torch.Tensor, l2: float, iters: int = 200
                 ) -> tuple[torch.Tensor, torch.Tensor]:
    """Class-balanced L2-regularised logistic regression by L-BFGS on standardised x (the
    caller standardises); returns (w, b)."""
    w = torch.zeros(x.shape[1], requires_grad=True)
    b = torch.zeros((), requires_grad=True)
    pos = y.sum().clamp(min=1)
    weight = torch.where(y > 0, 0.5 / pos, 0.5 / (len(y) - pos).clamp(min=1))
    opt = torch.optim.LBFGS([w, b], lr=1, max_iter=iters, history_size=20,
                            tolerance_grad=1e-6, tolerance_change=1e-9,
                            line_search_fn="strong_wolfe")

    def closure():
        opt.zero_grad()
        loss = (weight * torch.nn.functional.binary_cross_entropy_with_logits(
            x @ w + b, y, reduction="none")).sum() + 0.5 * l2 * (w @ w)
        loss.backward()
        return loss

    opt.step(closure)
    return w.detach(), b.detach()


@dataclass
class ProbeConfig:
    """What the probe reads and how it is fitted."""

    rooms: tuple[str, ...] = ROOM_TYPES
    """Room types whose targets are probed."""
    setup: int = 1
    """Success rule: 1 (within 1.0 m) or 2 (within 1.5 m)."""
    resolution: int = 128
    """Resolution of the cache."""
    cache_dir: str | None = None
    """Cache folder (default under the oih cache)."""
    l2_grid: tuple[float, ...] = (1e-3, 1e-2, 1e-1, 1.0)
    """L2 strengths tried (per target, on held-out training scenes)."""
    train_scenes: tuple[int, ...] = tuple(SPLITS["train"])
    """Scenes the probe is fitted on (training scenes only)."""
    val_scenes: tuple[int, ...] = tuple(SPLITS["val"])
    """Scenes it is scored on."""


def _states(views: CachedViews, room: str, scenes, setup: int):
    """Flattened features (float32), scene index per state and success per target."""
    feats, scene_of, success = [], [], {t: [] for t in TARGETS[room]}
    for i in scenes:
        views.load(room, i)
        f = np.asarray(views.scene_features(), np.float32)
        feats.append(f.reshape(len(f), -1))
        scene_of.append(np.full(len(f), i, np.int16))
        for t in TARGETS[room]:
            hit = np.zeros(len(f), bool)
            hit[views.success_states(t, setup)] = True
            success[t].append(hit)
    return (np.concatenate(feats), np.concatenate(scene_of),
            {t: np.concatenate(v) for t, v in success.items()})


def run_probe(cfg: ProbeConfig, progress=None) -> dict:
    """Fit and score one probe per target; returns per-target train/val AUC and means."""
    leaked = set(cfg.train_scenes) - set(SPLITS["train"])
    if leaked:
        raise ValueError(f"the probe may only be fitted on training scenes; {min(leaked)} is "
                         "not one")
    views = CachedViews(cfg.resolution, cfg.cache_dir, features="map")
    if not views.has_features:
        raise ValueError(f"the cache {views.folder} holds no encoder features; build it with "
                         "an encoder (`oih nav cache build --encoder ...` or `oih nav prepare`)")
    for split, scenes in (("train", cfg.train_scenes), ("val", cfg.val_scenes)):
        views.require([(r, i) for r in cfg.rooms for i in scenes], split)
    data = {}
    for room in cfg.rooms:
        data[room] = (_states(views, room, cfg.train_scenes, cfg.setup),
                      _states(views, room, cfg.val_scenes, cfg.setup))
        views.close()  # the maps are copied; free the memory maps
    targets = sorted({t for r in cfg.rooms for t in TARGETS[r]})
    dev_scenes = set(sorted(cfg.train_scenes)[-max(1, len(cfg.train_scenes) // 4):])
    rows = []
    for n, t in enumerate(targets):
        rooms = [r for r in cfg.rooms if t in TARGETS[r]]
        xtr = np.concatenate([data[r][0][0] for r in rooms])
        str_ = np.concatenate([data[r][0][1] for r in rooms])
        ytr = np.concatenate([data[r][0][2][t] for r in rooms])
        xva = np.concatenate([data[r][1][0] for r in rooms])
        yva = np.concatenate([data[r][1][2][t] for r in rooms])
        mean, std = xtr.mean(0), xtr.std(0) + 1e-3
        xtr_t = torch.from_numpy((xtr - mean) / std)
        ytr_t = torch.from_numpy(ytr.astype(np.float32))
        dev = torch.from_numpy(np.isin(str_, list(dev_scenes)))
        best = (cfg.l2_grid[len(cfg.l2_grid) // 2], -np.inf)
        for l2 in cfg.l2_grid if len(cfg.train_scenes) >= 2 else ():
            w, b = fit_logistic(xtr_t[~dev], ytr_t[~dev], l2)
            score = auc((xtr_t[dev] @ w + b).numpy(), ytr[dev.numpy()])
            if score > best[1]:  # NaN (no positive held out) never wins
                best = (l2, score)
        w, b = fit_logistic(xtr_t, ytr_t, best[0])
        s_va = (torch.from_numpy((xva - mean) / std) @ w + b).numpy()
        dev_auc = best[1] if np.isfinite(best[1]) else float("nan")
        rows.append({"target": t, "rooms": ",".join(rooms), "l2": best[0],
                     "train_auc": auc((xtr_t @ w + b).numpy(), ytr), "dev_auc": dev_auc,
                     "val_auc": auc(s_va, yva), "train_positive": float(ytr.mean()),
                     "val_positive": float(yva.mean()), "train_states": len(ytr),
                     "val_states": len(yva)})
        if progress:
            progress(n + 1, len(targets))
    val = [r["val_auc"] for r in rows if r["val_auc"] == r["val_auc"]]
    return {"rows": rows, "mean_val_auc": float(np.mean(val)), "min_val_auc": float(min(val)),
            "mean_train_auc": float(np.mean([r["train_auc"] for r in rows])),
            "setup": cfg.setup, "feature_shape": list(views.feature_map_shape)}
