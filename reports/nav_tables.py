"""The nav report: tables (SPL, SR, SPL>5, SR>5, per room) and pictures of the house world."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.patches as mpatches  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

_SKIP = {"floor", "ceiling", "wall"}


def _item_color(item) -> tuple[float, float, float]:
    big = max(item.parts, key=lambda p: np.prod(p.dims))
    return tuple(big.rgba[:3])


def draw_topdown(ax, scene, targets=(), grid=None, path=None, pose=None, labels=True) -> None:
    """Draw `scene` from above on `ax`: footprints coloured like the items, labels, grid."""
    W, D = scene.width, scene.depth
    ax.add_patch(mpatches.Rectangle((0, 0), W, D, color=_item_color(scene.items[0]), zorder=0))
    order = sorted(
        range(len(scene.items)), key=lambda k: scene.items[k].pos[2] + scene.items[k].size[2] * 0.01
    )
    for k in order:
        it = scene.items[k]
        if it.category in _SKIP:
            continue
        x0, y0, x1, y1 = it.footprint
        is_target = it.category in targets
        ax.add_patch(
            mpatches.Rectangle(
                (x0, y0),
                x1 - x0,
                y1 - y0,
                facecolor=_item_color(it),
                edgecolor="red" if is_target else "black",
                lw=1.6 if is_target else 0.5,
                zorder=2 + it.pos[2],
            )
        )
        if labels and (it.parent < 0 or is_target):
            ax.text(
                (x0 + x1) / 2,
                (y0 + y1) / 2,
                it.category.replace("_", " "),
                fontsize=6.5 if is_target else 6,
                ha="center",
                va="center",
                zorder=20,
                color="darkred" if is_target else "black",
                fontweight="bold" if is_target else "normal",
                bbox=dict(boxstyle="round,pad=0.1", fc="white", alpha=0.6, lw=0),
            )
    if grid is not None:
        ax.scatter(grid.xy[:, 0], grid.xy[:, 1], s=2, c="grey", alpha=0.5, zorder=15)
    if path is not None and len(path):
        pts = np.asarray(path)
        ax.plot(pts[:, 0], pts[:, 1], "-", color="royalblue", lw=2, zorder=21)
        ax.plot(pts[0, 0], pts[0, 1], "o", color="green", zorder=22)
    if pose is not None:
        x, y, yaw = pose[:3]
        ax.arrow(
            x,
            y,
            0.3 * np.cos(np.radians(yaw)),
            0.3 * np.sin(np.radians(yaw)),
            width=0.05,
            color="blue",
            zorder=23,
        )
    ax.plot([0, W, W, 0, 0], [0, 0, D, D, 0], color="black", lw=3, zorder=19)
    ax.set_xlim(-0.2, W + 0.2)
    ax.set_ylim(-0.2, D + 0.2)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def save_scene_figure(scene, targets, grid, views, out: Path, title: str) -> None:
    """A top-down labelled map beside egocentric views. `views`: [(pose, rgb, caption)]."""
    n = len(views)
    fig = plt.figure(figsize=(5 + 3.2 * n, 5.2))
    ax = fig.add_axes([0.05, 0.08, 4.4 / (5 + 3.2 * n), 0.82])
    draw_topdown(ax, scene, targets, grid, pose=views[0][0] if views else None)
    ax.set_title(title)
    for i, (_pose, rgb, caption) in enumerate(views):
        left = (5 + 3.2 * i) / (5 + 3.2 * n)
        a = fig.add_axes([left, 0.12, 3.0 / (5 + 3.2 * n), 0.75])
        a.imshow(rgb)
        a.set_title(caption, fontsize=9)
        a.axis("off")
    out = Path(out)
    fig.savefig(out, dpi=110)
    plt.close(fig)


def episode_frames(scene, targets, poses, images, title: str) -> list[np.ndarray]:
    """One RGB frame per step: egocentric view beside the top-down trajectory so far."""
    frames = []
    fig = plt.figure(figsize=(8, 4), dpi=80)
    for t, (pose, rgb) in enumerate(zip(poses, images, strict=True)):
        fig.clf()
        ax = fig.add_axes([0.02, 0.05, 0.46, 0.85])
        ax.imshow(rgb)
        ax.axis("off")
        ax.set_title(f"{title}  step {t}", fontsize=9)
        m = fig.add_axes([0.55, 0.08, 0.42, 0.84])
        draw_topdown(
            m, scene, targets, path=[p[:2] for p in poses[: t + 1]], pose=pose, labels=False
        )
        m.set_xlabel("")
        m.set_ylabel("")
        fig.canvas.draw()
        frames.append(np.asarray(fig.canvas.buffer_rgba())[:, :, :3].copy())
    plt.close(fig)
    return frames


# ---- tables --------------------------------------------------------------------------
ROOM_ORDER = ("bathroom", "bedroom", "kitchen", "living_room")  # the thesis' table 4.4 order
LONG = 5  # SR>5 and SPL>5 use episodes with L* >= LONG


def nav_metrics(df) -> dict[str, float]:
    """SPL, SR, SPL>5, SR>5 (percent) of one run's episodes.csv rows."""
    long = df[df.shortest_path >= LONG]
    nan = float("nan")
    return {
        "SPL": 100 * df.spl.mean(),
        "SR": 100 * df.success.mean(),
        "SPL>5": 100 * long.spl.mean() if len(long) else nan,
        "SR>5": 100 * long.success.mean() if len(long) else nan,
        "episodes": float(len(df)),
    }


def per_room(df) -> dict[str, tuple[float, float]]:
    """room type -> (SPL, SR) in percent."""
    out = {}
    for room in ROOM_ORDER:
        sub = df[df.room_type == room]
        if len(sub):
            out[room] = (100 * sub.spl.mean(), 100 * sub.success.mean())
    return out


def load_runs(paths) -> list[tuple[str, str, object]]:
    """[(method, run path, episodes DataFrame)] for nav run directories."""
    from reports.records import RunDir, RunDirError

    runs = []
    for p in paths:
        run = RunDir.open(p)
        if run.meta.get("world") != "nav":
            raise RunDirError(f"{p} is not a nav run (world={run.meta.get('world')!r})")
        df = run.read_table("episodes.csv")
        missing = {"room_type", "success", "spl", "shortest_path"} - set(df.columns)
        if missing:
            raise RunDirError(f"{p}/episodes.csv lacks columns {', '.join(sorted(missing))}")
        runs.append((_group_key(run.config), str(p), df))
    return runs


def _group_key(config: dict) -> tuple[str, str, str, str]:
    """Runs are averaged together only when they measure the same thing: the same method on
    the same split, success setup and room types."""
    env = config.get("env", {})
    rooms = env.get("rooms") or []
    return (str(config.get("method", "?")), str(env.get("split", "-")),
            str(env.get("setup", "-")),
            "all" if not rooms or len(rooms) == len(ROOM_ORDER) else "+".join(rooms))


def _pm(values) -> str:
    v = np.asarray([x for x in values if x == x], float)
    if not len(v):
        return "-"
    if len(v) == 1:
        return f"{v[0]:.2f}"
    return f"{v.mean():.2f} ± {v.std(ddof=1):.2f}"


def nav_tables(paths):
    """The summary table (mean ± std over runs per method) and the per-room SPL/SR table."""
    import pandas as pd

    runs = load_runs(paths)
    methods: dict[tuple, list] = {}
    for key, _, df in runs:
        methods.setdefault(key, []).append(df)
    summary, rooms = [], []
    for (method, split, setup, room_set), dfs in methods.items():
        ms = [nav_metrics(df) for df in dfs]
        summary.append({"method": method, "split": split, "setup": setup, "rooms": room_set,
                        "runs": len(dfs),
                        **{k: _pm([m[k] for m in ms]) for k in ("SPL", "SR", "SPL>5", "SR>5")},
                        "episodes/run": int(np.mean([m["episodes"] for m in ms]))})
        prs = [per_room(df) for df in dfs]
        row = {"method": method, "split": split, "setup": setup}
        for room in ROOM_ORDER:
            vals = [p[room] for p in prs if room in p]
            if vals:
                row[room] = f"{_pm([v[0] for v in vals])} / {_pm([v[1] for v in vals])}"
        rooms.append(row)
    return pd.DataFrame(summary), pd.DataFrame(rooms).fillna("-")
