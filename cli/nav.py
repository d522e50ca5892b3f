"""`oih nav ...`: the house world (scenes, rollouts, offline cache, perception, prior)."""

from __future__ import annotations

import time
from pathlib import Path

import typer

from cli.errors import UserError, positive

app = typer.Typer(no_args_is_help=True, help="The house world: scenes, rollouts, cache, prior.")
scenes_app = typer.Typer(no_args_is_help=True, help="The procedural rooms: list and draw.")
app.add_typer(scenes_app, name="scenes")


def _writable(path: Path) -> Path:
    path = Path(path)
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise UserError(f"cannot write {path}: folder {parent} does not exist")
    try:
        with open(path, "ab"):
            pass
    except OSError as exc:
        raise UserError(f"cannot write {path}: {exc.strerror}") from None
    return path


def _rooms(rooms: str | None) -> tuple[str, ...]:
    from navsim.catalog import parse_rooms

    return parse_rooms(rooms)


@scenes_app.command("list")
def scenes_list(
    rooms: str = typer.Option("all", help="room types, comma-separated, or 'all'"),
) -> None:
    """List every scene: split, size, furniture and small-object counts, target instances."""
    from navsim.catalog import SCENES_PER_ROOM, TARGETS, split_of
    from navsim.generator import generate_scene

    typer.echo(f"{'scene':15s} {'split':5s} {'size (m)':>11s} {'furn':>4s} {'objs':>4s} "
               f"{'free':>4s}  target instances")
    for room in _rooms(rooms):
        for index in range(1, SCENES_PER_ROOM + 1):
            s = generate_scene(room, index)
            furniture = sum(1 for it in s.items if it.blocks)
            objects = sum(1 for it in s.items if it.parent >= 0)
            counts = " ".join(f"{t}:{len(s.instances(t))}" for t in TARGETS[room])
            typer.echo(f"{s.name:15s} {split_of(index):5s} {s.width:5.2f}x{s.depth:<5.2f} "
                       f"{furniture:4d} {objects:4d} {len(s.grid().cells):4d}  {counts}")


@scenes_app.command("show")
def scenes_show(
    room: str = typer.Argument(..., help="room type"),
    index: int = typer.Argument(..., help="scene index 1..30"),
    out: Path = typer.Option(Path("scene.png"), help="output image (.png, .pdf, .svg)"),
    resolution: int = typer.Option(256, help="egocentric view size (px)"),
) -> None:
    """Draw a labelled top-down map of a scene and two egocentric views."""
    import numpy as np

    from navsim.catalog import TARGETS, check_index, check_room
    from navsim.generator import generate_scene
    from navsim.world import World
    from reports.nav_report import save_scene_figure

    check_room(room)
    check_index(index)
    if not 16 <= resolution <= 512:
        raise UserError(f"resolution must be within 16..512, got {resolution}")
    out = _writable(out)
    scene = generate_scene(room, index)
    grid = scene.grid()
    world = World()
    world.load(scene)
    rng = np.random.default_rng(index)
    scored = []
    for s in rng.choice(grid.n_states, min(64, grid.n_states), replace=False):
        x, y, yaw, hor = grid.pose(int(s))
        _, seg = world.render(x, y, yaw, hor, 64)
        cats = {scene.items[k].category for k in np.unique(seg) if k >= 0}
        scored.append((len(cats & set(TARGETS[room])), len(cats), int(s)))
    scored.sort(reverse=True)
    views, used_cells = [], set()
    for _, _, s in scored:
        cell = grid.unpack(s)[0]
        if cell in used_cells:
            continue
        used_cells.add(cell)
        pose = grid.pose(s)
        rgb, _ = world.render(*pose, resolution, seg=False)
        views.append((pose, rgb, f"view {len(views) + 1}: x={pose[0]:.2f} y={pose[1]:.2f} "
                                 f"yaw={pose[2]:.0f}° down={pose[3]:.0f}°"))
        if len(views) == 2:
            break
    world.close()
    save_scene_figure(scene, TARGETS[room], grid, views, out,
                      f"{scene.name} ({scene.width:.2f} x {scene.depth:.2f} m)")
    typer.echo(f"wrote {out}")


@app.command("rollout")
def rollout(
    policy: str = typer.Option("random", help="random | oracle"),
    split: str = typer.Option("val", help="train | val | test"),
    episodes: int = typer.Option(250, help="episodes per room type (val/test: first N of "
                                           "the fixed list)"),
    seed: int = typer.Option(0, help="seed of the policy and of training-episode draws"),
    out: Path = typer.Option(..., help="run directory to write"),
    rooms: str = typer.Option("all", help="room types, comma-separated, or 'all'"),
    setup: int = typer.Option(1, help="1: success within 1.0 m; 2: within 1.5 m"),
    resolution: int = typer.Option(128, help="observation size (px)"),
    max_steps: int = typer.Option(None, help="step limit (default 50 train, 200 val/test)"),
    cached: bool = typer.Option(False, help="use the offline cache"),
    video: bool = typer.Option(False, help="write a GIF of the first episode(s)"),
    video_episodes: int = typer.Option(1, help="how many episodes --video records"),
    force: bool = typer.Option(False, help="overwrite a complete run directory"),
) -> None:
    """Run a reference policy and write a run directory (run.json, episodes.csv)."""
    from rich.progress import Progress

    from cli.errors import choice
    from navsim.env import NavConfig
    from navsim.rollout import POLICIES, RolloutConfig, episode_list, run_episodes
    from reports.records import RunDir

    choice(policy, POLICIES, "policy")
    positive(episodes, "episodes")
    positive(video_episodes, "video episodes")
    env_cfg = NavConfig(split=split, rooms=_rooms(rooms), setup=setup, resolution=resolution,
                        max_steps=max_steps, cached=cached)
    cfg = RolloutConfig(policy=policy, episodes=episodes, seed=seed,
                        video=video_episodes if video else 0)
    total = len(episode_list(env_cfg, episodes, seed))
    run = RunDir.create(out, world="nav", command="nav rollout", seed=seed, force=force,
                        config={"method": policy, "env": env_cfg.to_dict(),
                                "rollout": cfg.__dict__})
    frames: dict[int, list] = {}

    def on_frame(i, obs, info):
        frames.setdefault(i, []).append((info["position"], obs.get("rgb"), info))

    t0, n = time.perf_counter(), 0
    try:
        with Progress(transient=True) as bar:
            task = bar.add_task(f"{policy} on {split}", total=total)
            for row in run_episodes(env_cfg, cfg, on_frame if video else None):
                run.append_rows("episodes.csv", [row])
                n += 1
                bar.advance(task)
                if video and row["episode"] in frames:
                    _write_video(run.path, row, frames.pop(row["episode"]))
    except KeyboardInterrupt:
        run.set_status("interrupted", episodes_done=n)
        raise
    except BaseException:
        run.set_status("failed", episodes_done=n)
        raise
    run.set_status("complete", episodes_done=n, wall_s=round(time.perf_counter() - t0, 2))
    df = run.read_table("episodes.csv")
    typer.echo(f"{n} episodes -> {run.path}: SR {100 * df.success.mean():.2f}  "
               f"SPL {100 * df.spl.mean():.2f}")


def _write_video(path: Path, row: dict, frames: list) -> None:
    from PIL import Image

    from navsim.generator import generate_scene
    from reports.nav_report import episode_frames

    if frames[0][1] is None:
        return
    scene = generate_scene(row["room_type"], row["scene"])
    title = f"{scene.name}: find {row['target']}"
    images = episode_frames(scene, (row["target"],), [f[0] for f in frames],
                            [f[1] for f in frames], title)
    (path / "videos").mkdir(exist_ok=True)
    gif = path / "videos" / f"episode_{row['episode']:04d}.gif"
    pics = [Image.fromarray(im) for im in images]
    pics[0].save(gif, save_all=True, append_images=pics[1:], duration=400, loop=0)
