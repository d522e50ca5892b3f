"""The object co-location prior (thesis 4.3.1), from training views instead of Visual Genome.

A ∈ {0,1}^(n×n×C) with C = 4 room types + identity: A[i, j, c] = 1 when object categories
i ≠ j are both visible in at least `min_count` training views of room type c; categories
never seen in a room type have no edges in its channel; the last channel is the identity.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from navsim.catalog import ROOM_TYPES, SPLITS

# The prior's views are drawn with the seed + this, apart from the encoder's.
PRIOR_VIEWS_OFFSET = 101


@dataclass
class PriorConfig:
    """How the prior is built."""

    views_per_scene: int = 200
    """Sampled views per training scene."""
    min_count: int = 3
    """Co-occurrences (views) needed for an edge."""
    seed: int = 0
    """Seed of the view sampling."""
    train_scenes: tuple[int, ...] = tuple(SPLITS["train"])
    """Scenes whose views are counted (training scenes only, never val or test)."""


def cooccurrence(labels: np.ndarray, rooms: np.ndarray) -> np.ndarray:
    """counts[c, i, j] = views of room type c in which i and j are both visible."""
    n = labels.shape[1]
    counts = np.zeros((len(ROOM_TYPES), n, n), np.int64)
    for c in range(len(ROOM_TYPES)):
        y = labels[rooms == c].astype(np.int64)
        counts[c] = y.T @ y
    return counts


def adjacency(counts: np.ndarray, min_count: int) -> np.ndarray:
    """A (n, n, C+1) uint8 from co-occurrence counts, identity channel last."""
    C, n, _ = counts.shape
    A = np.zeros((n, n, C + 1), np.uint8)
    off = ~np.eye(n, dtype=bool)
    for c in range(C):
        A[:, :, c] = (counts[c] >= min_count) & off
    A[:, :, C] = np.eye(n, dtype=np.uint8)
    return A


def build_prior(cfg: PriorConfig, out: Path, progress=None) -> dict:
    """Sample training views, count co-occurrences, save A (npz) and its picture (png)."""
    from navsim.perception import OBJECTS, sample_views

    leaked = [i for i in cfg.train_scenes if i not in SPLITS["train"]]
    if leaked:
        raise ValueError(f"the prior may only use training scenes; {leaked[0]} is not one")
    scenes = [(r, i) for r in ROOM_TYPES for i in cfg.train_scenes]
    _, labels, rooms = sample_views(scenes, cfg.views_per_scene, cfg.seed + PRIOR_VIEWS_OFFSET,
                                    progress=progress)
    counts = cooccurrence(labels, rooms)
    A = adjacency(counts, cfg.min_count)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    np.savez(out, adjacency=A, counts=counts, categories=np.array(OBJECTS),
             channels=np.array([*ROOM_TYPES, "identity"]))
    picture = out.with_suffix(".png")
    draw_prior(A, OBJECTS, picture)
    edges = {r: int(A[:, :, c].sum()) // 2 for c, r in enumerate(ROOM_TYPES)}
    return {"path": str(out), "picture": str(picture), "views": int(len(labels)),
            "edges": edges, "config": asdict(cfg)}


def draw_prior(A: np.ndarray, names, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    seen = np.flatnonzero(A[:, :, :-1].any(axis=(1, 2)))
    names = [names[i].replace("_", " ") for i in seen]
    fig, axes = plt.subplots(1, 4, figsize=(22, 6.2))
    for c, ax in enumerate(axes):
        ax.imshow(A[np.ix_(seen, seen, [c])][:, :, 0], cmap="Greys", vmin=0, vmax=1)
        ax.set_title(f"{ROOM_TYPES[c].replace('_', ' ')}: {int(A[:, :, c].sum()) // 2} edges")
        ax.set_xticks(range(len(seen)), names, rotation=90, fontsize=6)
        ax.set_yticks(range(len(seen)), names if c == 0 else [], fontsize=6)
    fig.suptitle("Co-location prior: objects seen together in >= 3 training views "
                 "(identity channel not shown)")
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)
