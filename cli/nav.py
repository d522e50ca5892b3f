"""`oih nav ...`: the house world and its agents.

- `scenes list | show`: the procedural rooms;
- `rollout`: reference policies (random, oracle) into a run directory, `--video` GIFs;
- `prepare`: the encoder, the caches of every split and the prior in one go;
- `cache build`, `perception train | probe`, `prior build`: the offline cache, the encoder
  and its success probe, the co-location prior;
- `train`, `eval`, `value-error`: the learning agents (`algos.nav`).
"""

from __future__ import annotations

import time
from pathlib import Path

import typer

from cli.errors import (
    UserError,
    choice,
    int_list,
    non_negative,
    out_file,
    positive,
    writable_folder,
)
from reports.records import check_suffix

app = typer.Typer(no_args_is_help=True,
                  help="The house world: scenes, rollouts, cache, encoder, prior; "
                       "training, evaluation, value error.")
scenes_app = typer.Typer(no_args_is_help=True, help="The procedural rooms: list and draw.")
app.add_typer(scenes_app, name="scenes")


def _rooms(rooms: str | None) -> tuple[str, ...]:
    from navsim.catalog import parse_rooms

    return parse_rooms(rooms)


START_RULE_HELP = ("where episodes start: uniform (SAVN's: any state, horizon 0) | far "
                   "(farther than the success distance from every target instance)")


def _start_rule(rule: str | None) -> str | None:
    from navsim.episodes import START_RULES

    return rule if rule is None else choice(rule, START_RULES, "start rule")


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
    from reports.maps import FIGURE_SUFFIXES, save_scene_figure

    check_room(room)
    check_index(index)
    if not 16 <= resolution <= 512:
        raise UserError(f"resolution must be within 16..512, got {resolution}")
    out = out_file(out, FIGURE_SUFFIXES, "figure")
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
    start_rule: str = typer.Option("uniform", help=START_RULE_HELP),
    resolution: int = typer.Option(128, help="observation size (px)"),
    max_steps: int = typer.Option(None, help="step limit (default 50 train, 200 val/test)"),
    cached: bool = typer.Option(False, help="use the offline cache"),
    cache_dir: Path = typer.Option(None, help="cache folder (default under the oih cache)"),
    video: bool = typer.Option(False, help="write a GIF of the first episode(s)"),
    video_episodes: int = typer.Option(1, help="how many episodes --video records"),
    force: bool = typer.Option(False, help="overwrite a complete run directory"),
) -> None:
    """Run a reference policy and write a run directory (run.json, episodes.csv)."""
    from rich.progress import Progress

    from navsim.env import NavConfig
    from navsim.rollout import POLICIES, RolloutConfig, episode_list, run_episodes
    from reports.records import RunDir

    choice(policy, POLICIES, "policy")
    _start_rule(start_rule)
    positive(episodes, "episodes")
    positive(video_episodes, "video episodes")
    env_cfg = NavConfig(split=split, rooms=_rooms(rooms), setup=setup, start_rule=start_rule,
                        resolution=resolution, max_steps=max_steps, cached=cached,
                        cache_dir=str(cache_dir) if cache_dir else None)
    cfg = RolloutConfig(policy=policy, episodes=episodes, seed=seed,
                        video=video_episodes if video else 0)
    from navsim.env import ObjectNavEnv

    probe = ObjectNavEnv(env_cfg)  # a missing or mismatched cache fails before the run starts
    if video and "rgb" not in probe.observation_space.spaces:
        typer.echo("warning: the cache holds no RGB views (built without --images); "
                   "--video is skipped", err=True)
        video, cfg.video = False, 0
    probe.close()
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
    from reports.maps import episode_frames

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


# ---- offline cache, perception, prior ---------------------------------------------------
cache_app = typer.Typer(no_args_is_help=True, help="The offline view cache.")
app.add_typer(cache_app, name="cache")
perception_app = typer.Typer(no_args_is_help=True, help="The frozen perception encoder.")
app.add_typer(perception_app, name="perception")
prior_app = typer.Typer(no_args_is_help=True, help="The object co-location prior.")
app.add_typer(prior_app, name="prior")


def _split_indices(split: str, scenes: str | None) -> tuple[int, ...]:
    """The scene indices of `split` (all, or the comma list `scenes`, checked)."""
    from navsim.catalog import SPLITS, check_index, check_split

    check_split(split)
    if not scenes:
        return tuple(SPLITS[split])
    indices = [check_index(i) for i in int_list(scenes, "scenes")]
    bad = [i for i in indices if i not in SPLITS[split]]
    if bad:
        r = SPLITS[split]
        raise UserError(f"scene {bad[0]} is not in the {split} split ({r.start}..{r.stop - 1})")
    return tuple(indices)


def _scene_list(split: str, rooms: str, scenes: str | None) -> list[tuple[str, int]]:
    indices = _split_indices(split, scenes)
    return [(room, i) for room in _rooms(rooms) for i in indices]


@cache_app.command("build")
def cache_build(
    split: str = typer.Option(..., help="train | val | test"),
    rooms: str = typer.Option("all", help="room types, comma-separated, or 'all'"),
    scenes: str = typer.Option(None, help="scene indices, comma-separated (default: the split)"),
    resolution: int = typer.Option(128, help="view size (px)"),
    images: bool = typer.Option(False, help="also store the RGB views (large)"),
    encoder: str = typer.Option("auto", help="encoder file, 'none', or 'auto' (the trained "
                                             "default if present)"),
    workers: int = typer.Option(0, help="processes (0: one per core)"),
    cache_dir: Path = typer.Option(None, help="cache folder (default under the oih cache)"),
    force: bool = typer.Option(False, help="rebuild these scenes; a cache built with other "
                                           "settings is wiped first"),
) -> None:
    """Render every discrete state of each scene once and store graph, visibility, features."""
    import os

    from rich.progress import Progress

    from navsim.cache import build, default_dir, settings_for
    from navsim.encoder import default_encoder_path

    jobs = _scene_list(split, rooms, scenes)
    if not 16 <= resolution <= 300:
        raise UserError(f"resolution must be within 16..300, got {resolution}")
    if encoder == "auto":
        path = default_encoder_path()
        encoder = str(path) if path.is_file() else "none"
    enc_path = None if encoder == "none" else encoder
    if enc_path is not None and not Path(enc_path).is_file():
        raise UserError(f"encoder {enc_path} does not exist; train one with "
                        "`oih nav perception train` or pass --encoder none")
    settings = settings_for(resolution, enc_path)
    folder = cache_dir or default_dir(resolution)
    workers = workers or os.cpu_count() or 1
    t0 = time.perf_counter()
    with Progress() as bar:
        task = bar.add_task(f"cache {split} ({len(jobs)} scenes, {workers} processes)",
                            total=len(jobs))
        built: list[dict] = []

        def advance(entry: dict) -> None:
            built.append(entry)
            bar.advance(task)

        build(folder, settings, jobs, images, enc_path, workers, force, progress=advance)
    wall = time.perf_counter() - t0
    # the rate counts the scenes rendered now, not those an earlier build left in place
    rate = (f"{sum(e['seconds'] for e in built) / len(built):.1f} s per scene per process"
            if built else "nothing to render")
    typer.echo(f"cached {len(jobs)} scenes in {folder}, {len(built)} rendered now, "
               f"{len(jobs) - len(built)} already there ({wall:.1f} s wall, {rate}; encoder "
               f"{'none' if enc_path is None else enc_path})")


def _stage_bar(bar):
    """progress(stage, done, total) onto one rich task per stage."""
    tasks: dict[str, int] = {}

    def progress(stage, n, total):
        if stage not in tasks:
            tasks[stage] = bar.add_task(stage, total=total)
        bar.update(tasks[stage], completed=n)

    return progress


@perception_app.command("train")
def perception_train(
    views_per_scene: int = typer.Option(400, help="training views per training scene"),
    val_views_per_scene: int = typer.Option(40, help="held-out views per val scene"),
    epochs: int = typer.Option(20, help="training epochs"),
    rooms: str = typer.Option("all", help="room types, comma-separated, or 'all'"),
    seed: int = typer.Option(0, help="seed"),
    threads: int = typer.Option(0, help="torch CPU threads (0: one per core)"),
    workers: int = typer.Option(0, help="processes rendering views (0: one per core)"),
    render_resolution: int = typer.Option(128, help="views are rendered at this size, then "
                                          "resized to the encoder input (match the cache)"),
    out: Path = typer.Option(None, help="encoder file (default under the oih cache)"),
) -> None:
    """Train the encoder on training-scene views (per-cell categories, distances and depth);
    print held-out figures on val scenes (goal: mAP >= 80 %)."""
    from rich.progress import Progress

    from navsim.encoder import default_encoder_path
    from navsim.perception import PerceptionConfig, train_encoder

    for v, what in ((views_per_scene, "views per scene"), (val_views_per_scene,
                    "val views per scene"), (epochs, "epochs")):
        positive(v, what)
    non_negative(threads, "threads")
    non_negative(workers, "workers")
    if not 16 <= render_resolution <= 300:
        raise UserError(f"render resolution must be within 16..300, got {render_resolution}")
    out = out or default_encoder_path()
    writable_folder(out.parent)
    cfg = PerceptionConfig(views_per_scene=views_per_scene, val_views_per_scene=val_views_per_scene,
                           epochs=epochs, seed=seed, threads=threads, workers=workers,
                           rooms=_rooms(rooms), render_resolution=render_resolution)
    with Progress() as bar:
        result = train_encoder(cfg, out, _stage_bar(bar))
    typer.echo(perception_summary(result, out))


def perception_summary(result: dict, out: Path) -> str:
    goal = "met" if result["val_map"] >= 0.8 else "NOT met"
    worst = sorted(result["ap"].items(), key=lambda kv: kv[1])[:3]
    succ = result["success_ap"]
    secs = result["seconds"]
    return (f"held-out mAP on val scenes: {100 * result['val_map']:.1f} % over "
            f"{len(result['ap'])} categories (goal >= 80 %: {goal}; lowest "
            + ", ".join(f"{k} {100 * v:.0f}" for k, v in worst)
            + f"); per-cell mAP {100 * result['cell_map']:.1f} %; success AP over "
            f"{len(succ)} targets {100 * sum(succ.values()) / max(len(succ), 1):.1f} %; depth "
            f"error {result['depth_mae_m']:.2f} m ({result['train_views']} training views, "
            f"{result['val_views']} val views; render {secs['render']:.0f} s, train "
            f"{secs['train']:.0f} s) -> {out}")


@perception_app.command("probe")
def perception_probe(
    rooms: str = typer.Option("all", help="room types, comma-separated, or 'all'"),
    setup: int = typer.Option(1, help="1: success within 1.0 m; 2: within 1.5 m"),
    resolution: int = typer.Option(128, help="view size of the cache (px)"),
    cache_dir: Path = typer.Option(None, help="cache folder (default under the oih cache)"),
    out: Path = typer.Option(None, help="also write the per-target table (.csv)"),
) -> None:
    """Fit a linear probe of "Stop would succeed here for target t" on the cached features
    of the training scenes; print its AUC on the val scenes (goal >= 0.9)."""
    from rich.progress import Progress

    from navsim.probe import ProbeConfig, run_probe
    from navsim.truth import setup_distance

    setup_distance(setup)
    out = out_file(out, (".csv",), "table")
    cfg = ProbeConfig(rooms=_rooms(rooms), setup=setup, resolution=resolution,
                      cache_dir=str(cache_dir) if cache_dir else None)
    with Progress(transient=True) as bar:
        task = bar.add_task("fit probes", total=None)
        result = run_probe(cfg, lambda n, total: bar.update(task, completed=n, total=total))
    typer.echo(f"{'target':14s} {'rooms':20s} {'train AUC':>9s} {'val AUC':>8s} "
               f"{'val pos %':>9s}")
    for r in result["rows"]:
        typer.echo(f"{r['target']:14s} {r['rooms']:20s} {r['train_auc']:9.3f} "
                   f"{r['val_auc']:8.3f} {100 * r['val_positive']:9.2f}")
    goal = "met" if result["mean_val_auc"] >= 0.9 else "NOT met"
    typer.echo(f"probe on {tuple(result['feature_shape'])} maps, setup {setup}: mean val AUC "
               f"{result['mean_val_auc']:.3f} (lowest {result['min_val_auc']:.3f}; goal >= "
               f"0.9: {goal}), mean train AUC {result['mean_train_auc']:.3f}")
    if out is not None:
        import pandas as pd

        from reports.records import atomic_write_text

        atomic_write_text(out, pd.DataFrame(result["rows"]).to_csv(index=False))
        typer.echo(f"wrote {out}")


@app.command("prepare")
def prepare(
    rooms: str = typer.Option("all", help="room types, comma-separated, or 'all'"),
    resolution: int = typer.Option(128, help="cache and encoder view size (px)"),
    views_per_scene: int = typer.Option(400, help="encoder training views per training scene"),
    epochs: int = typer.Option(20, help="encoder training epochs"),
    prior_views: int = typer.Option(200, help="prior: sampled views per training scene"),
    train_scenes: str = typer.Option(None, help="training scene indices (default: all 20)"),
    val_scenes: str = typer.Option(None, help="val scene indices (default: all 5)"),
    test_scenes: str = typer.Option(None, help="test scene indices (default: all 5)"),
    workers: int = typer.Option(0, help="processes (0: one per core)"),
    seed: int = typer.Option(0, help="seed of the encoder's views and initialisation"),
    images: bool = typer.Option(False, help="also store the RGB views in the cache (large)"),
    cache_dir: Path = typer.Option(None, help="cache folder (default under the oih cache)"),
    encoder_out: Path = typer.Option(None, help="encoder file (default under the oih cache)"),
    prior_out: Path = typer.Option(None, help="prior .npz (default under the oih cache)"),
    force: bool = typer.Option(False, help="rebuild cached scenes; wipe a cache built with "
                                           "other settings"),
) -> None:
    """Prepare the house world in one go: train the encoder, then build the caches of every
    split and the co-location prior, on every core; prints the figures and stage times."""
    from rich.progress import Progress

    from navsim.perception import PerceptionConfig
    from navsim.prepare import PrepareConfig
    from navsim.prepare import prepare as run_prepare
    from navsim.prior import PriorConfig

    for v, what in ((views_per_scene, "views per scene"), (epochs, "epochs"),
                    (prior_views, "prior views")):
        positive(v, what)
    non_negative(workers, "workers")
    if not 16 <= resolution <= 300:
        raise UserError(f"resolution must be within 16..300, got {resolution}")
    chosen = {}
    for split, text in (("train", train_scenes), ("val", val_scenes), ("test", test_scenes)):
        chosen[split] = _split_indices(split, text)
    if prior_out is not None:
        check_suffix(prior_out, (".npz",), "prior", label=f"--prior-out {prior_out}",
                     error=UserError)
    for path in (encoder_out, prior_out):
        if path is not None:
            writable_folder(path.parent)
    cfg = PrepareConfig(
        rooms=_rooms(rooms), resolution=resolution,
        perception=PerceptionConfig(views_per_scene=views_per_scene, epochs=epochs, seed=seed,
                                    train_scenes=chosen["train"], val_scenes=chosen["val"]),
        prior=PriorConfig(views_per_scene=prior_views, train_scenes=chosen["train"]),
        scenes=chosen, workers=workers, images=images, force=force,
        cache_dir=str(cache_dir) if cache_dir else None,
        encoder_out=str(encoder_out) if encoder_out else None,
        prior_out=str(prior_out) if prior_out else None)
    with Progress() as bar:
        result = run_prepare(cfg, _stage_bar(bar))
    enc = result["encoder"]
    typer.echo(perception_summary(enc, Path(result["encoder_path"])))
    edges = ", ".join(f"{r} {n}" for r, n in result["prior"]["edges"].items())
    typer.echo(f"prior from {result['prior']['views']} training views: edges {edges} -> "
               f"{result['prior']['path']}")
    typer.echo(f"cache: {result['scenes']} scenes, {result['states']} states, "
               f"{tuple(result['feature_shape'])} float16 maps = "
               f"{result['feature_bytes'] / 1e9:.2f} GB -> {result['cache_dir']}")
    s = result["seconds"]
    typer.echo(f"stages on {result['workers']} processes: views {s['views']:.0f} s, encoder "
               f"{s['encoder']:.0f} s, caches + prior {s['caches_and_prior']:.0f} s; total "
               f"{s['total']:.0f} s ({s['total'] / 60:.1f} min)")


@prior_app.command("build")
def prior_build(
    views_per_scene: int = typer.Option(200, help="sampled views per training scene"),
    min_count: int = typer.Option(3, help="co-occurring views needed for an edge"),
    seed: int = typer.Option(0, help="seed of the view sampling"),
    out: Path = typer.Option(None, help="prior file .npz (default beside the cache)"),
) -> None:
    """Build the co-location adjacency (4 room channels + identity) from training views."""
    from rich.progress import Progress

    from navsim.catalog import ROOM_TYPES, SPLITS
    from navsim.prior import PriorConfig, build_prior
    from navsim.truth import nav_cache_dir

    positive(views_per_scene, "views per scene")
    positive(min_count, "min count")
    out = out or nav_cache_dir() / "prior.npz"
    check_suffix(out, (".npz",), "prior", label=f"--out {out}", error=UserError)
    writable_folder(out.parent)
    cfg = PriorConfig(views_per_scene=views_per_scene, min_count=min_count, seed=seed)
    with Progress() as bar:
        task = bar.add_task("render training views", total=len(ROOM_TYPES) * len(SPLITS["train"]))
        result = build_prior(cfg, out, progress=lambda n: bar.update(task, completed=n))
    edges = ", ".join(f"{r} {n}" for r, n in result["edges"].items())
    typer.echo(f"prior from {result['views']} training views: edges {edges} -> {out} "
               f"(picture {result['picture']})")


# ---- learning agents ---------------------------------------------------------------------
def _scene_ints(text: str | None, what: str) -> tuple[int, ...] | None:

    return tuple(int_list(text, what)) if text else None


@app.command("train")
def train(
    method: str = typer.Option("a3c", help="random | a3c | a3c-graph | gve | savn | savn-gve "
                                           "| foresi | savn-foresi | foresi-att | foresi-rnd "
                                           "| foresi-int"),
    seed: int = typer.Option(0, help="seed of the model, episode draws and action sampling"),
    budget: str = typer.Option("2000episodes", help="N followed by episodes, frames or minutes "
                                                   "(e.g. 5000episodes, 1e6frames, 30minutes)"),
    workers: int = typer.Option(2, help="learner processes, their gradients averaged each "
                                        "update (0 or 1: this process only)"),
    envs: int = typer.Option(32, help="envs per learner process, stepped together"),
    rollout: int = typer.Option(20, help="steps per env between updates (at most 50)"),
    algorithm: str = typer.Option("a2c", help="a2c (A3C's loss, synchronous) | ppo"),
    ppo_epochs: int = typer.Option(4, help="ppo: passes over each rollout"),
    ppo_minibatches: int = typer.Option(4, help="ppo: minibatches (of envs) per pass"),
    ppo_clip: float = typer.Option(0.2, help="ppo: clip range of the probability ratio"),
    dropout: float = typer.Option(0.0, help="dropout on the visual embedding in training "
                                            "(the SAVN reference's backbone: 0.25)"),
    sigma2_max: float = typer.Option(0.9, help="ForeSI: the variance of eq. 5.7's noise on the "
                                               "imagined sub-goal when nothing succeeds (0: "
                                               "no noise)"),
    subgoal_interval: int = typer.Option(None, help="foresi-int only: steps between the "
                                                    "sub-goals it imagines in an episode "
                                                    "(default 5)"),
    device: str = typer.Option("cpu", help="cpu | cuda: where the learner runs"),
    threads: int = typer.Option(1, help="torch CPU threads per learner process"),
    precision: str = typer.Option("fp32", help="fp32 | bf16 (bfloat16 autocast of the "
                                               "rollout's forward; fast with AMX)"),
    out: Path = typer.Option(..., help="run directory to write"),
    resume: bool = typer.Option(False, help="continue the run in --out from its latest.pt"),
    rooms: str = typer.Option("all", help="room types, comma-separated, or 'all'"),
    setup: int = typer.Option(1, help="1: success within 1.0 m; 2: within 1.5 m"),
    start_rule: str = typer.Option("uniform", help=START_RULE_HELP),
    features: str = typer.Option("map", help="what the model reads of the cache: map (the "
                                             "encoder's C x H x W map) | pooled (2 x 2 cells, "
                                             "512 values)"),
    scenes: str = typer.Option(None, help="training scene indices (default: all 20)"),
    targets: str = typer.Option(None, help="target categories, comma-separated (default: all)"),
    resolution: int = typer.Option(128, help="view size of the cache (px)"),
    val_scenes: str = typer.Option(None, help="validation scene indices (default: all 5)"),
    val_every: int = typer.Option(500, help="validate every N episodes (0: never; then "
                                            "best.pt is not written)"),
    val_episodes: int = typer.Option(20, help="val episodes per room type"),
    log_every: int = typer.Option(50, help="progress row every N episodes"),
    lr: float = typer.Option(1e-4, help="shared Adam learning rate"),
    cache_dir: Path = typer.Option(None, help="offline cache (default under the oih cache)"),
    prior: Path = typer.Option(None, help="prior graph .npz (default under the oih cache)"),
    force: bool = typer.Option(False, help="overwrite a complete run directory"),
) -> None:
    """Train a navigation agent on the cached house world; writes progress.csv, tb/ and
    checkpoints/ (latest.pt, best.pt by val SR)."""
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    from algos.nav.config import (
        ALGORITHMS,
        DEVICES,
        PRECISIONS,
        A3CParams,
        NavTrainConfig,
        parse_budget,
    )
    from algos.nav.model import INTERVAL_METHODS, METHODS
    from algos.nav.train import train as run_train
    from navsim.cache import FEATURE_VIEWS

    choice(method, METHODS, "method")
    _start_rule(start_rule)
    choice(algorithm, ALGORITHMS, "algorithm")
    choice(device, DEVICES, "device")
    choice(precision, PRECISIONS, "precision")
    choice(features, FEATURE_VIEWS, "features")
    if seed < 0:
        raise UserError(f"seed must not be negative, got {seed}")
    non_negative(workers, "workers")
    positive(envs, "envs")
    positive(rollout, "rollout")
    positive(threads, "threads")
    positive(val_episodes, "val episodes")
    positive(log_every, "log every")
    if not ppo_clip > 0:
        raise UserError(f"ppo clip must be positive, got {ppo_clip}")
    if not sigma2_max >= 0:
        raise UserError(f"sigma2 max must not be negative, got {sigma2_max}")
    if subgoal_interval is not None:
        if method not in INTERVAL_METHODS:
            raise UserError(f"--subgoal-interval is foresi-int's setting; method {method} "
                            "imagines once per episode")
        positive(subgoal_interval, "sub-goal interval")
    value, unit = parse_budget(budget)
    cfg = NavTrainConfig(method=method, seed=seed, budget=budget, workers=workers, envs=envs,
                         rollout=rollout, algorithm=algorithm, ppo_epochs=ppo_epochs,
                         ppo_minibatches=ppo_minibatches, ppo_clip=ppo_clip,
                         hp=A3CParams(dropout=dropout, sigma2_max=sigma2_max,
                                      **({} if subgoal_interval is None else
                                         {"subgoal_interval": subgoal_interval})),
                         device=device,
                         threads=threads,
                         precision=precision, rooms=_rooms(rooms), setup=setup,
                         start_rule=start_rule, features=features,
                         scenes=_scene_ints(scenes, "--scenes"),
                         targets=tuple(targets.split(",")) if targets else None,
                         resolution=resolution,
                         val_scenes=_scene_ints(val_scenes, "--val-scenes"), val_every=val_every,
                         val_episodes=val_episodes, log_every=log_every, lr=lr,
                         checkpoint_every=max(log_every, val_every or log_every),
                         cache_dir=str(cache_dir) if cache_dir else None,
                         prior=str(prior) if prior else None)
    with Progress(TextColumn("{task.description}"), BarColumn(), TextColumn("{task.fields[s]}"),
                  TimeElapsedColumn(), transient=True) as bar:
        task = bar.add_task(f"{method} seed {seed}", total=value, s="")

        def on_row(row):
            done = {"episodes": row["episodes"], "frames": row["frames"],
                    "minutes": row["wall_s"] / 60}[unit]
            val = f" val SR {row['val_sr']:.1f}" if row["val_sr"] == row["val_sr"] else ""
            bar.update(task, completed=done, s=f"ep {row['episodes']} SR {row['sr']:.1f} "
                                               f"{row['fps']:.0f} fps{val}")

        run = run_train(cfg, out, resume=resume, force=force, on_row=on_row)
    c = run.meta
    typer.echo(f"{method}: {c.get('episodes')} episodes, {c.get('frames')} frames -> {run.path}")


@app.command("eval")
def evaluate(
    run_dir: Path = typer.Argument(..., help="a nav training run directory"),
    split: str = typer.Option("test", help="val | test"),
    episodes: int = typer.Option(250, help="episodes per room type (first N of the fixed list)"),
    checkpoint: str = typer.Option("best", help="best (latest when the run has none) | latest"),
    seed: int = typer.Option(None, help="seed of the action sampling (default: the run's)"),
    greedy: bool = typer.Option(False, help="take the most probable action"),
    scenes: str = typer.Option(None, help="scene indices of the split (default: all five)"),
    start_rule: str = typer.Option(None, help="fixed list of this start rule: uniform | far "
                                              "(default: the training run's)"),
    out: Path = typer.Option(None, help="run directory to write (default RUN_DIR/eval/SPLIT)"),
    force: bool = typer.Option(False, help="overwrite a complete evaluation"),
) -> None:
    """Evaluate a trained agent on the fixed val/test episodes (records for oih report nav)."""
    from rich.progress import Progress

    from algos.nav.config import NavEvalConfig
    from algos.nav.eval import evaluate as run_eval

    choice(split, ("val", "test"), "split")
    _start_rule(start_rule)
    positive(episodes, "episodes")
    cfg = NavEvalConfig(split=split, episodes=episodes, checkpoint=checkpoint, seed=seed,
                        greedy=greedy, scenes=_scene_ints(scenes, "--scenes"),
                        start_rule=start_rule)
    with Progress(transient=True) as bar:
        task = bar.add_task(f"eval on {split}", total=None)
        run = run_eval(run_dir, cfg, out, force=force, on_episode=lambda i: bar.advance(task))
    df = run.read_table("episodes.csv")
    typer.echo(f"{len(df)} episodes -> {run.path}: SR {100 * df.success.mean():.2f}  "
               f"SPL {100 * df.spl.mean():.2f}")


@app.command("value-error")
def value_error(
    run_dir: Path = typer.Argument(..., help="a nav training run directory"),
    episodes: int = typer.Option(250, help="test episodes per room type (>= 1000 in all "
                                           "with the four room types)"),
    checkpoint: str = typer.Option("best", help="best | latest"),
    seed: int = typer.Option(0, help="seed of the action sampling"),
    scenes: str = typer.Option(None, help="test scene indices (default: all five)"),
    min_trajectories: int = typer.Option(1000, help="replay the episode list with new action "
                                                    "seeds until this many trajectories"),
    out: Path = typer.Option(None, help="CSV to write (default RUN_DIR/value_error.csv)"),
) -> None:
    """Per-step |V(s_t) - G_t| of the critic over test trajectories (thesis figure 4.3)."""
    from rich.progress import Progress

    from algos.nav.eval import value_error as measure
    from reports.records import atomic_write_text

    positive(episodes, "episodes")
    positive(min_trajectories, "min trajectories")
    out = out_file(out or Path(run_dir) / "value_error.csv", None, "table")
    with Progress(transient=True) as bar:
        task = bar.add_task("test trajectories", total=None)
        table, n = measure(run_dir, episodes, checkpoint, seed, lambda i: bar.advance(task),
                           _scene_ints(scenes, "--scenes"), min_trajectories)
    atomic_write_text(out, table.to_csv(index=False))
    first = table.iloc[: min(len(table), 50)]
    typer.echo(f"{n} trajectories -> {out}: mean |V - G| {first.mean_error.mean():.3f} over "
               f"the first {len(first)} steps")
