"""Figures from plain data: road networks and driving trajectory maps (thesis fig. 2.2).

Callers pass shapes as plain lists (``sumo_nets.load_geometry`` provides them); nothing
here imports SUMO. Lanes are drawn as filled strips of their real width, so the pictures
are to scale.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import LineCollection, PolyCollection  # noqa: E402
from matplotlib.colors import LinearSegmentedColormap  # noqa: E402
from matplotlib.path import Path as MplPath  # noqa: E402

Point = tuple[float, float]
Lane = tuple[Sequence[Point], float]

FIGURE_SUFFIXES = (".png", ".pdf", ".svg")
ROAD = "#8c8c8c"
MARKING = "white"
CENTRE = "#f5d142"
GROUND = "#eef2e6"


_LEGEND = dict(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, framealpha=0.9,
               borderaxespad=0.0)


# Light to dark blue, skipping the near-white start so early steps stay visible on grey.
_TIME_CMAP = LinearSegmentedColormap.from_list(
    "oih_time", plt.get_cmap("Blues")(np.linspace(0.35, 1.0, 256)))


class FigureError(ValueError):
    """Bad input for a figure (unknown format, missing episode)."""


# ---- geometry helpers -------------------------------------------------------------------
def _offset_polyline(points: np.ndarray, offset: float) -> np.ndarray:
    """`points` shifted sideways by `offset` (positive: left of travel), mitred joins."""
    d = np.diff(points, axis=0)
    length = np.hypot(d[:, 0], d[:, 1])
    keep = length > 1e-9
    d, length = d[keep], length[keep]
    pts = np.vstack([points[:1], points[1:][keep]])
    if len(d) == 0:
        return pts
    normals = np.column_stack([-d[:, 1], d[:, 0]]) / length[:, None]  # left normals
    vert = np.empty_like(pts)
    vert[0], vert[-1] = normals[0], normals[-1]
    if len(normals) > 1:
        mid = normals[:-1] + normals[1:]
        mid /= np.maximum(np.hypot(mid[:, 0], mid[:, 1]), 1e-9)[:, None]
        cos_half = np.maximum(np.einsum("ij,ij->i", mid, normals[1:]), 0.3)  # miter limit
        vert[1:-1] = mid / cos_half[:, None]
    return pts + offset * vert


def _lane_polygon(shape: Sequence[Point], width: float) -> np.ndarray | None:
    pts = np.asarray(shape, dtype=float)
    if pts.ndim != 2 or len(pts) < 2:
        return None
    left = _offset_polyline(pts, width / 2)
    right = _offset_polyline(pts, -width / 2)
    return np.vstack([left, right[::-1]])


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
        boundary = _offset_polyline(pts, width / 2)
        beyond = _offset_polyline(pts, width / 2 + 0.5)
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
        raise FigureError(f"{out}: unknown figure format {out.suffix or '(no suffix)'!r}; "
                          f"use {', '.join(FIGURE_SUFFIXES)}")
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


# ---- public -----------------------------------------------------------------------------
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
    polygons = [_lane_polygon(s, w) for s, w in lanes]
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
    from reports.drive_tables import DriveRun, load_drive_run
    from reports.records import RunDirError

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
