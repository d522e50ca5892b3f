"""Maps: road networks and trajectories (drive), top-down houses and episodes (nav).

- `draw_network`, `plot_trajectories`: a road network to scale, and one drive episode's
  trajectories, crashes and off-route ends on it (thesis figure 2.2).
- `draw_topdown`, `nav_topdown`: a house scene from above, and the first episodes of a
  nav run on their scenes.
- `save_scene_figure`, `episode_frames`: a scene beside egocentric views, and the frames
  of an episode video (`oih nav scenes show`, `oih nav rollout --video`).
- `map_runs`, `map_name`, `MAX_MAPS`: which runs of a sweep get a map, and its file name.

Callers pass the worlds' data in: road shapes as plain lists (``sumo_nets.load_geometry``
provides them) and scenes as objects or a function that generates them; nothing here
imports SUMO or PyBullet. Lanes are drawn as filled strips of their real width
(`sumo_nets.lanes`, the pure-numpy lane geometry the env's own frames use too), so the
pictures are to scale.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.patches as mpatches  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import LineCollection, PolyCollection  # noqa: E402
from matplotlib.colors import LinearSegmentedColormap  # noqa: E402
from matplotlib.path import Path as MplPath  # noqa: E402

from reports.records import RunDirError, check_suffix  # noqa: E402
from reports.runs import (  # noqa: E402
    DriveRun,
    FoundRuns,
    first_per_group,
    load_drive_run,
    load_nav_run,
)
from sumo_nets.lanes import GROUND, ROAD, Point, lane_polygon, offset_polyline  # noqa: E402

Lane = tuple[Sequence[Point], float]

FIGURE_SUFFIXES = (".png", ".pdf", ".svg")
MAX_MAPS = 12  # trajectory maps on one page: the first run of each group, at most this many
MARKING = "white"
CENTRE = "#f5d142"


_LEGEND = dict(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, framealpha=0.9,
               borderaxespad=0.0)


# Light to dark blue, skipping the near-white start so early steps stay visible on grey.
_TIME_CMAP = LinearSegmentedColormap.from_list(
    "oih_time", plt.get_cmap("Blues")(np.linspace(0.35, 1.0, 256)))


class FigureError(ValueError):
    """Bad input for a figure (unknown format, missing episode)."""


# ---- geometry helpers -------------------------------------------------------------------
def _direction_near(points: np.ndarray, probe: np.ndarray) -> np.ndarray:
    """Unit direction of the segment of `points` nearest to `probe`."""
    a, b = points[:-1], points[1:]
    d = b - a
    t = np.clip(np.einsum("ij,ij->i", probe - a, d) / np.maximum((d * d).sum(1), 1e-9), 0, 1)
    k = int(np.argmin(np.hypot(*(a + t[:, None] * d - probe).T)))
    return d[k] / max(float(np.hypot(*d[k])), 1e-9)


def _lane_markings(lanes: Sequence[Lane], polygons: list[np.ndarray | None]):
    """Left boundaries of lanes that have another lane just beyond them.

    Returns (dashed, solid): boundaries between lanes of the same direction (dashed lane
    lines) and between opposite directions (solid centre lines).
    """
    paths = [MplPath(p) if p is not None else None for p in polygons]
    dashed, solid = [], []
    for i, (shape, width) in enumerate(lanes):
        if polygons[i] is None:
            continue
        pts = np.asarray(shape, dtype=float)
        boundary = offset_polyline(pts, width / 2)
        beyond = offset_polyline(pts, width / 2 + 0.5)
        k = max(len(beyond) // 2, 1)
        probe = (beyond[k - 1] + beyond[k]) / 2
        own = _direction_near(pts, probe)
        for j, path in enumerate(paths):
            if path is None or j == i or not path.contains_point(probe):
                continue
            other = _direction_near(np.asarray(lanes[j][0], dtype=float), probe)
            (dashed if float(own @ other) > 0 else solid).append(boundary)
            break
    return dashed, solid


def _save(fig, out: str | Path) -> Path:
    out = Path(out)
    if out.suffix.lower() not in FIGURE_SUFFIXES:
        plt.close(fig)
        check_suffix(out, FIGURE_SUFFIXES, "figure", error=FigureError)
    if not out.parent.is_dir():
        plt.close(fig)
        raise FigureError(f"{out}: folder {out.parent} does not exist")
    fig.savefig(out, dpi=150, bbox_inches="tight", facecolor=fig.get_facecolor())
    plt.close(fig)
    return out


def _new_axes(lanes: Sequence[Lane], junctions: Iterable[Sequence[Point]]):
    pts = [np.asarray(s, dtype=float) for s, _ in lanes if len(s)]
    pts += [np.asarray(j, dtype=float) for j in junctions if len(j)]
    if pts:
        allp = np.vstack(pts)
        span = np.ptp(allp, axis=0) + 1.0
        ratio = float(np.clip(span[0] / span[1], 0.5, 4.0))
    else:
        ratio = 1.0
    width = 10.0 if ratio >= 1 else 7.0
    height = max(3.0, min(10.0, width / ratio + 1.2))
    fig, ax = plt.subplots(figsize=(width, height), layout="constrained")
    return fig, ax


# ---- drive ------------------------------------------------------------------------------
def draw_network(lanes: Sequence[Lane], out: str | Path | None = None, *, ax=None,
                 junctions: Iterable[Sequence[Point]] = (), spawn_xy: Iterable[Point] = (),
                 destinations: Mapping[str, Point] | None = None, title: str = "",
                 markings: bool = True):
    """Draw a road network to scale.

    `lanes`: (centre-line shape [(x, y), ...], width in m) per lane; `junctions`: polygons;
    `spawn_xy`: spawn points (small markers); `destinations`: name -> (x, y) (stars with
    labels). With `out` the figure is saved (format by suffix: .png, .pdf, .svg) and the
    path returned; otherwise the Axes is returned (a new figure unless `ax` is given).
    """
    lanes = [(list(s), float(w)) for s, w in lanes]
    junctions = [list(j) for j in junctions if len(j) >= 3]
    fig = None
    if ax is None:
        fig, ax = _new_axes(lanes, junctions)
    ax.set_facecolor(GROUND)
    polygons = [lane_polygon(s, w) for s, w in lanes]
    road = [p for p in polygons if p is not None] + [np.asarray(j, float) for j in junctions]
    ax.add_collection(PolyCollection(road, facecolors=ROAD, edgecolors=ROAD, linewidths=0.3,
                                     zorder=1, label="road"))
    if markings and lanes:
        dashed, solid = _lane_markings(lanes, polygons)
        if dashed:
            ax.add_collection(LineCollection(dashed, colors=MARKING, linewidths=0.6,
                                             linestyles=(0, (4, 4)), zorder=2))
        if solid:  # drawn once per side, so the two copies overlap into one line
            ax.add_collection(LineCollection(solid, colors=CENTRE, linewidths=0.9, zorder=2))
    spawn = np.asarray(list(spawn_xy), dtype=float).reshape(-1, 2)
    if len(spawn):
        ax.scatter(spawn[:, 0], spawn[:, 1], s=6, marker="s", color="#1f5fbf", zorder=4,
                   linewidths=0, label="spawn points")
    if destinations:
        dest = np.asarray(list(destinations.values()), dtype=float).reshape(-1, 2)
        ax.scatter(dest[:, 0], dest[:, 1], s=140, marker="*", color="#f2b01e",
                   edgecolors="black", linewidths=0.6, zorder=5, label="destinations")
        for name, (x, y) in destinations.items():
            ax.annotate(name, (x, y), xytext=(4, 6), textcoords="offset points", fontsize=7,
                        zorder=6, bbox=dict(boxstyle="round,pad=0.15", fc="white", ec="none",
                                            alpha=0.8))
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.margins(0.03)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    if title:
        ax.set_title(title)
    ax.legend(**_LEGEND)
    if out is not None:
        return _save(fig if fig is not None else ax.figure, out)
    return ax


def _segments_by_life(traj, lives):
    """Polylines of one agent id in one episode, split at respawns (ids can be reused)."""
    traj = traj.sort_values("step")
    steps = traj["step"].to_numpy()
    xy = traj[["x", "y"]].to_numpy(dtype=float)
    if lives is not None and len(lives):
        starts = np.sort(lives.to_numpy())
        life = np.searchsorted(starts, steps, side="right")
    else:
        life = np.zeros(len(steps), dtype=int)
    out = []
    for k in np.unique(life):
        sel = life == k
        if sel.sum() >= 2:
            out.append((xy[sel], steps[sel]))
    return out


def plot_trajectories(run_dir, lanes: Sequence[Lane], out: str | Path, *,
                      junctions: Iterable[Sequence[Point]] = (), episode: int | None = None,
                      spawn_xy: Iterable[Point] = (),
                      destinations: Mapping[str, Point] | None = None) -> Path:
    """Trajectory map of one env episode (default: the first) of a drive run.

    The network, every agent's path coloured by decision step (light to dark blue),
    crash points (end_x, end_y of crash rows) as red dots and off-route ends as orange
    crosses. Title: scenario, method, emotion and the episode's success rate.
    """
    run = run_dir if isinstance(run_dir, DriveRun) else load_drive_run(run_dir)
    episodes = run.episodes
    traj = run.trajectories()
    missing = [c for c in ("episode", "agent", "step", "x", "y") if c not in traj.columns]
    if missing:
        raise RunDirError(f"{run.path / 'trajectories.csv'} lacks column(s) {', '.join(missing)}")
    available = sorted(episodes["episode"].unique())
    if episode is None:
        episode = int(available[0])
    elif episode not in set(available):
        raise FigureError(f"{run.path} has no episode {episode}; it has episodes "
                          f"{available[0]}..{available[-1]}")
    ep_rows = episodes[episodes["episode"] == episode]
    ep_traj = traj[traj["episode"] == episode]

    ax = draw_network(lanes, None, junctions=junctions, spawn_xy=spawn_xy,
                      destinations=destinations)
    fig = ax.figure
    lines, colours = [], []
    spawn_steps = ep_rows.groupby("agent")["spawn_step"] if "spawn_step" in ep_rows else None
    for agent, group in ep_traj.groupby("agent", sort=False):
        lives = None
        if spawn_steps is not None and agent in spawn_steps.groups:
            lives = spawn_steps.get_group(agent)
        for xy, steps in _segments_by_life(group, lives):
            lines.extend(np.stack([xy[:-1], xy[1:]], axis=1))
            colours.extend((steps[:-1] + steps[1:]) / 2)
    # episodes run past the horizon (agents finish after respawning stops): scale to the data
    last_step = max(run.horizon, int(ep_traj["step"].max()) if len(ep_traj) else 0)
    if lines:
        lc = LineCollection(lines, array=np.asarray(colours, float), cmap=_TIME_CMAP,
                            norm=plt.Normalize(0, last_step), linewidths=0.9, alpha=0.8,
                            zorder=3)
        ax.add_collection(lc)
        bar = fig.colorbar(lc, ax=ax, location="bottom", fraction=0.05, pad=0.02, aspect=50,
                           shrink=0.6)
        bar.set_label("decision step")
        ax.plot([], [], color="#2b6cb0", lw=1.2, label="trajectories")  # legend entry
    outcome = ep_rows["outcome"].astype(str)
    has_end = {"end_x", "end_y"} <= set(ep_rows.columns)
    if has_end:
        crash = ep_rows[outcome == "crash"]
        off = ep_rows[outcome == "off_route"]
        ax.scatter(crash["end_x"], crash["end_y"], s=22, color="#d62728", edgecolors="white",
                   linewidths=0.4, zorder=7, label=f"crashes ({len(crash)})")
        ax.scatter(off["end_x"], off["end_y"], s=28, marker="x", color="#ff7f0e",
                   linewidths=1.3, zorder=7, label=f"off-route ({len(off)})")
    n = len(ep_rows)
    sr = float((outcome == "success").sum()) / n if n else float("nan")
    ax.set_title(f"{run.key('scenario')} · {run.key('method')} · emotion {run.key('emotion')}"
                 f" — episode {episode}: success rate {sr:.2f} ({n} agents)")
    ax.legend(**_LEGEND)
    return _save(fig, out)


# ---- nav --------------------------------------------------------------------------------
_SKIP = {"floor", "ceiling", "wall"}  # the room shell: drawn as floor and outline instead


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


def nav_topdown(run_dir: str | Path, out: str | Path, scene_of: Callable[[str, int], Any],
                episodes: int = 4) -> Path:
    """Top-down maps of the first episodes of a nav run: the scene, the target instances
    (red outline), the start pose and, where the run recorded one (trajectories.csv with
    episode, x, y), the path; titled with target, outcome and L*. `scene_of(room, index)`
    gives the scene (navsim.generator.generate_scene)."""
    run = load_nav_run(run_dir)
    df = run.episodes.head(episodes)
    traj = None
    if (run.path / "trajectories.csv").is_file():
        traj = run.trajectories()
    fig, axes = plt.subplots(1, len(df), figsize=(4.2 * len(df), 4.4), squeeze=False,
                             constrained_layout=True)
    for ax, (_, row) in zip(axes[0], df.iterrows(), strict=True):
        scene = scene_of(str(row["room_type"]), int(row["scene"]))
        grid = scene.grid()
        path = None
        if traj is not None and {"episode", "x", "y"} <= set(traj.columns):
            sel = traj[traj["episode"] == row["episode"]]
            path = sel[["x", "y"]].to_numpy(float) if len(sel) else None
        pose = grid.pose(int(row["start_state"])) if "start_state" in row else None
        draw_topdown(ax, scene, targets=(str(row["target"]),), path=path, pose=pose,
                     labels=False)
        outcome = "success" if int(row["success"]) else "failure"
        ax.set_title(f"{scene.name}: {str(row['target']).replace('_', ' ')}\n{outcome}, "
                     f"{int(row['steps'])} steps, L* {row['shortest_path']}", fontsize=9)
    out = Path(out)
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out


# ---- which runs get a map -----------------------------------------------------------------
def map_runs(found: FoundRuns) -> list[tuple[str, Path]]:
    """(world, run) of the runs that get a map: the first evaluation run of each (scenario,
    method, emotion) or (nav method, setup), at most `MAX_MAPS`."""
    drive = first_per_group(found.table["drive"], lambda r: (
        r.config.get("scenario"), r.config.get("method", r.config.get("policy")),
        r.config.get("emotion")))
    nav = first_per_group(found.table["nav"], lambda r: (
        r.config.get("method"), str((r.config.get("env") or {}).get("setup"))))
    return ([("drive", p) for p in drive] + [("nav", p) for p in nav])[:MAX_MAPS]


def map_name(roots: Iterable[str | Path], run_dir: Path) -> str:
    """The image name of a run's map: map-<path below the first root holding it>.png."""
    for root in roots:
        try:
            rel = run_dir.resolve().relative_to(Path(root).resolve())
            return "map-" + ("-".join(rel.parts) or run_dir.name) + ".png"
        except ValueError:
            continue
    return f"map-{run_dir.name}.png"
