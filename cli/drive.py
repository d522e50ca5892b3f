"""`oih drive`: the driving world's commands.

- ``rollout``: a reference policy (random, SUMO's drivers) into a run directory, with
  ``--video`` GIFs of the first episodes;
- ``plot``: the network with one episode's trajectories and crash points;
- ``train``: IPPO, CoPO, NePO or IPPO with reward shaping into a run directory;
- ``eval``: a training run's checkpoint, records for ``oih report drive``;
- ``curves``: training curves of several runs, mean ± std over seeds per method;
- ``emotion``: the emotion of a run's irrational agents over time, waiting vs moving.
"""

from __future__ import annotations

import math
from pathlib import Path

import typer

from cli.errors import choice, non_negative, out_file, positive

RESPAWN_HELP = ("where agents respawn: entry (each lane's first slot, as MetaDrive) | any "
                "(every free slot)")
DELAY_HELP = ("decisions an agent that ended without success (crash, off route, timeout) "
              "stays stopped on the road, an obstacle (MetaDrive: 25)")
LIFE_HELP = ("decisions an agent may live before it times out, as MetaDrive's per-agent "
             "cap (default: 1000, or what the episode cut leaves an agent spawned at the "
             "horizon)")

app = typer.Typer(no_args_is_help=True,
                  help="The driving world: reference-policy rollouts, trajectory maps, "
                       "training, evaluation, training curves and emotion pictures.")


def _warn_short_life(env_cfg) -> None:
    """One warning line when the protocol's agents cannot live as long as a short trip."""
    warning = env_cfg.short_life_warning()
    if warning:
        typer.echo(f"warning: {warning}", err=True)


def scenario_names() -> list[str]:
    from sumo_nets import SCENARIOS

    return list(SCENARIOS)


@app.command()
def rollout(
    scenario: str = typer.Option("bottleneck", help="bottleneck | t-intersection | roundabout"),
    policy: str = typer.Option("sumo", help="random | sumo (SUMO's driver model)"),
    episodes: int = typer.Option(1, help="env episodes"),
    seed: int = typer.Option(0, help="seed of episode 0 (episode k uses seed + k)"),
    emotion: str = typer.Option("off", help="off | obs | act | both"),
    emotion_model: str = typer.Option("stall", help="stall | peak-drop | sa-level (how "
                                                    "emotion follows SA)"),
    agents: int = typer.Option(None, help="agents on the road (default: the scenario's)"),
    horizon: int = typer.Option(1000, help="decisions during which agents respawn"),
    end_factor: int = typer.Option(5, help="episode cut at end_factor x horizon decisions"),
    life_cap: int = typer.Option(None, help=LIFE_HELP),
    respawn_slots: str = typer.Option(None, help=RESPAWN_HELP + " (default: entry)"),
    delay_done: int = typer.Option(0, help=DELAY_HELP),
    irrational: float = typer.Option(0.3, help="fraction of irrational agents"),
    background: int = typer.Option(0, help="SUMO-driven background vehicles"),
    out: Path = typer.Option(Path("runs/drive-rollout"), help="run directory to write"),
    video: bool = typer.Option(False, help="write GIFs of the first episode(s) into "
                                           "OUT/videos"),
    video_episodes: int = typer.Option(1, help="how many episodes --video records"),
    force: bool = typer.Option(False, help="overwrite a complete run directory"),
) -> None:
    """Run a reference policy and write a run directory (run.json, episodes.csv, ...)."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn

    from algos.drive.rollout import POLICIES, RolloutConfig, run_drive_rollout
    from reports.metrics import run_metrics
    from sumo_nets.config import EMOTION_MODELS, EMOTION_MODES, RESPAWN_SLOTS

    choice(scenario, scenario_names(), "scenario")
    choice(policy, POLICIES, "policy")
    choice(emotion, EMOTION_MODES, "emotion mode")
    choice(emotion_model, EMOTION_MODELS, "emotion model")
    positive(episodes, "--episodes")
    positive(video_episodes, "--video-episodes")
    non_negative(seed, "--seed")
    positive(horizon, "--horizon")
    positive(end_factor, "--end-factor")
    non_negative(background, "--background")
    non_negative(delay_done, "--delay-done")
    if agents is not None:
        positive(agents, "--agents")
    options = {"emotion": emotion, "horizon": horizon, "irrational_fraction": irrational,
               "background_vehicles": background, "emotion_model": emotion_model,
               "delay_done": delay_done, "end_factor": end_factor}
    if life_cap is not None:
        positive(life_cap, "--life-cap")
        options["life_cap"] = life_cap
    if respawn_slots is not None:
        choice(respawn_slots, RESPAWN_SLOTS, "respawn slots")
        options["respawn_slots"] = respawn_slots
    if agents is not None:
        options["num_agents"] = agents
    cfg = RolloutConfig(scenario=scenario, policy=policy, episodes=episodes, seed=seed,
                        video=min(video_episodes, episodes) if video else 0)
    with Progress(TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
                  TextColumn("episodes  {task.fields[decision]}"), transient=True) as bar:
        task = bar.add_task(f"{scenario} / {policy}", total=episodes, decision="")

        def tick(ep: int, t: int) -> None:
            # an episode ends when its last agent leaves, somewhere after the horizon
            bar.update(task, completed=ep + min(t / (horizon + 1), 0.99),
                       decision=f"decision {t}")

        run = run_drive_rollout(cfg, out, options, force=force, on_step=tick)
    from sumo_nets import resolve_config

    # after the run: input that fails still gets one error line, and nothing else
    _warn_short_life(resolve_config(scenario, **options))
    m = run_metrics(run.read_table("episodes.csv"), horizon)
    typer.echo(f"wrote {out}: {episodes} episode(s) of {scenario} with the {policy} policy, "
               f"emotion {emotion}")
    if cfg.video:
        typer.echo(f"  {cfg.video} video(s) in {out / 'videos'}")
    typer.echo(f"  success {m['success_rate']:.2f}  crash {m['crash_rate']:.2f}  "
               f"off-route {m['off_route_rate']:.2f}  safety {m['safety']:.2f}  "
               f"CV {m['cv']:.2f}  return {m['episode_return']:.1f}  "
               f"velocity {m['avg_velocity_kmh']:.1f} km/h")


@app.command()
def plot(run_dir: Path = typer.Argument(..., help="a drive run directory"),
         out: Path = typer.Option(Path("traj.png"), help="output image (.png, .pdf, .svg)"),
         episode: int = typer.Option(None, help="episode to draw (default: the first)")) -> None:
    """Draw the network with agent trajectories and crash points (thesis figure 2.2)."""
    draw_drive_map(run_dir, out, episode)
    typer.echo(f"wrote {out}")


def draw_drive_map(run_dir: Path, out: Path, episode: int | None = None) -> Path:
    """A drive run's trajectory map on its scenario's network (also `oih report maps`)."""
    from reports.maps import plot_trajectories
    from reports.runs import load_drive_run
    from sumo_nets import load_geometry

    run = load_drive_run(run_dir)
    scenario = choice(str(run.config.get("scenario")), scenario_names(), "scenario")
    geo = load_geometry(scenario)
    return plot_trajectories(run, geo.lane_shapes, out, junctions=geo.junction_shapes,
                             episode=episode, spawn_xy=[s.xy for s in geo.slots],
                             destinations=geo.destination_xy)


# ---- training and evaluation --------------------------------------------------
@app.command()
def train(
    scenario: str = typer.Option("bottleneck", help="bottleneck | t-intersection | roundabout"),
    method: str = typer.Option("ippo", help="ippo | copo | nepo | ippo-shaped"),
    seed: int = typer.Option(0, help="seed of the run"),
    steps: int = typer.Option(200_000, help="training budget in agent-steps"),
    workers: int = typer.Option(2, help="rollout processes (0: in this process)"),
    out: Path = typer.Option(..., help="run directory to write"),
    resume: bool = typer.Option(False, help="continue from OUT/checkpoints/latest.pt up to "
                                            "--steps (other options come from the run)"),
    force: bool = typer.Option(False, help="overwrite a complete run directory"),
    batch: int = typer.Option(2048, help="agent-steps per PPO update"),
    agents: int = typer.Option(None, help="agents on the road (default: the scenario's)"),
    horizon: int = typer.Option(1000, help="decisions during which agents respawn"),
    end_factor: int = typer.Option(5, help="episode cut at end_factor x horizon decisions"),
    life_cap: int = typer.Option(None, help=LIFE_HELP),
    respawn_slots: str = typer.Option(None, help=RESPAWN_HELP + " (default: entry)"),
    delay_done: int = typer.Option(0, help=DELAY_HELP),
    central_critic: bool = typer.Option(False, help="ippo: neighbourhood-mean critic input"),
    lr: float = typer.Option(3e-4, help="Adam learning rate"),
    kl_coef: float = typer.Option(0.0, help="initial coefficient of the adaptive KL(old||new) "
                                            "penalty, steered to 0.01 per update (the CoPO "
                                            "reference's RLlib PPO: 0.2); 0: none"),
    max_grad_norm: float = typer.Option(0.5, help="gradient-norm clip (0: none, as the CoPO "
                                                  "reference)"),
    grad_clip: str = typer.Option("separate", help="separate: clip the actor's and the "
                                                   "critic's gradient norms apart | joint: "
                                                   "one norm over both"),
    lcf_gradient: str = typer.Option("cross-fit", help="copo: the LCF meta-gradient; "
                                     "cross-fit: per-row, g from the other half of the "
                                     "agents | per-sample: g from all rows | reference: "
                                     "the CoPO reference's product of minibatch means"),
    mi_coef: float = typer.Option(0.1, help="nepo: weight of the MI term"),
    mi_horizon: int = typer.Option(50, help="nepo: H, decisions from a_i(t) to the "
                                            "neighbour's SA_j(t+H)"),
    mi_marginal: str = typer.Option("conditional", help="nepo: MINE's marginal actions; "
                                    "conditional: a' ~ pi(.|o) afresh, eq. 6.4's "
                                    "I(a; SA_j | o) | shuffled: the other pairs' actions, "
                                    "I(a; o, SA_j) (ablation)"),
    checkpoint_every: int = typer.Option(10, help="updates between latest.pt writes"),
    snapshot_every: int = typer.Option(100, help="updates between policy snapshots, the "
                                                 "candidates of eval --checkpoint best "
                                                 "(0: none)"),
    overlap: bool = typer.Option(False, help="collect the next fragment while learning "
                                             "(one update of policy lag)"),
    precision: str = typer.Option("fp32", help="fp32 | bf16: the PPO minibatches' hidden "
                                               "layers under bfloat16 autocast (output "
                                               "layers, losses and rollouts float32)"),
) -> None:
    """Train IPPO, CoPO, NePO or IPPO with reward shaping; writes a run directory."""
    import dataclasses

    from algos.copo import LCF_GRADIENTS
    from algos.drive.train import METHODS, TrainConfig
    from algos.drive.train import train as run_training
    from algos.nepo import MARGINALS, NePOConfig
    from algos.ppo import GRAD_CLIPS, PRECISIONS, PPOConfig
    from sumo_nets.config import RESPAWN_SLOTS

    choice(scenario, scenario_names(), "scenario")
    choice(method, METHODS, "method")
    choice(grad_clip, GRAD_CLIPS, "grad clip")
    choice(precision, PRECISIONS, "--precision")
    choice(lcf_gradient, LCF_GRADIENTS, "LCF gradient")
    choice(mi_marginal, MARGINALS, "MI marginal")
    if respawn_slots is not None:
        choice(respawn_slots, RESPAWN_SLOTS, "respawn slots")
    for value, name in ((steps, "--steps"), (batch, "--batch"), (horizon, "--horizon"),
                        (end_factor, "--end-factor"), (lr, "--lr"),
                        (checkpoint_every, "--checkpoint-every")):
        positive(value, name)
    non_negative(workers, "--workers")
    non_negative(delay_done, "--delay-done")
    non_negative(snapshot_every, "--snapshot-every")
    non_negative(mi_coef, "--mi-coef")
    non_negative(kl_coef, "--kl-coef")
    non_negative(max_grad_norm, "--max-grad-norm")
    positive(mi_horizon, "--mi-horizon")
    if agents is not None:
        positive(agents, "--agents")
    if life_cap is not None:
        positive(life_cap, "--life-cap")
    if resume and force:
        raise ValueError("--resume and --force exclude each other")
    cfg = TrainConfig(scenario=scenario, method=method, seed=seed, steps=steps, workers=workers,
                      batch_size=batch, num_agents=agents, horizon=horizon,
                      end_factor=end_factor, central_critic=central_critic,
                      checkpoint_every=checkpoint_every, snapshot_every=snapshot_every,
                      overlap=overlap, lcf_gradient=lcf_gradient, delay_done=delay_done,
                      ppo=PPOConfig(lr=lr, grad_clip=grad_clip, kl_coef=kl_coef,
                                    max_grad_norm=max_grad_norm, precision=precision),
                      nepo=dataclasses.replace(NePOConfig(), mi_coef=mi_coef,
                                               mi_horizon=mi_horizon,
                                               marginal=mi_marginal),
                      env={} if life_cap is None else {"life_cap": life_cap},
                      **({} if respawn_slots is None else {"respawn_slots": respawn_slots}))

    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn

    from algos.drive.train import env_options_for, validate
    from sumo_nets import resolve_config

    env_cfg = None
    if not resume:
        validate(cfg)
        env_cfg = resolve_config(scenario, **env_options_for(cfg))
    with Progress(TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
                  TextColumn("agent-steps  {task.fields[line]}")) as bar:
        task = bar.add_task(f"{method} on {scenario}", total=steps, line="")

        def show(row: dict) -> None:
            if row["update"] == 1 and env_cfg is not None:
                # once training runs: input that fails still gets one error line only
                _warn_short_life(env_cfg)
            line = (f"fps {row['fps']:.0f}  agent return {row['agent_return']:.1f}  "
                    f"episode return {row['episode_return']:.1f}  "
                    f"success {row['success_rate']:.2f}  crash {row['crash_rate']:.2f}")
            if not math.isnan(row.get("mi", math.nan)):
                line += f"  mi {row['mi']:.3f}"
            bar.update(task, completed=min(row["steps"], steps), line=line)
            if row["update"] % 10 == 0:
                bar.console.print(f"update {row['update']:4d}  steps {row['steps']:8d}  {line}")

        run = run_training(cfg, out, resume=resume, force=force, on_update=show)
    typer.echo(f"wrote {run.path} ({run.meta.get('steps_done')} agent-steps, "
               f"{run.meta.get('updates')} updates, status {run.status})")


@app.command("eval")
def eval_(
    run_dir: Path = typer.Argument(..., help="a drive training run directory"),
    episodes: int = typer.Option(20, help="env episodes"),
    emotion: str = typer.Option("off", help="off | obs | act | both"),
    out: Path = typer.Option(None, help="eval run directory (default RUN_DIR/eval/EMOTION)"),
    seed: int = typer.Option(10_000, help="seed of episode 0 (episode k uses seed + k)"),
    checkpoint: str = typer.Option("latest", help="latest | best: the snapshot or latest.pt "
                                                  "with the highest success rate on a "
                                                  "validation run"),
    validation_episodes: int = typer.Option(3, help="best: validation episodes per "
                                                    "candidate (seeds 20000, 20001, ...)"),
    workers: int = typer.Option(1, help="processes running episodes (0: in this process)"),
    irrational: float = typer.Option(None, help="fraction of irrational agents "
                                                 "(default: the training env's)"),
    horizon: int = typer.Option(None, help="decisions during which agents respawn "
                                           "(default: the training env's)"),
    end_factor: int = typer.Option(None, help="episode cut at end_factor x horizon decisions "
                                              "(default: the training env's)"),
    agents: int = typer.Option(None, help="agents on the road (default: the training env's)"),
    life_cap: int = typer.Option(None, help=LIFE_HELP + " (default: the training env's)"),
    respawn_slots: str = typer.Option(None, help=RESPAWN_HELP + " (default: the training "
                                                                "env's)"),
    delay_done: int = typer.Option(None, help=DELAY_HELP + " (default: the training env's)"),
    emotion_model: str = typer.Option(None, help="stall | peak-drop | sa-level: how emotion "
                                                 "follows SA (default: the training env's)"),
    deterministic: bool = typer.Option(
        False, "--deterministic/--stochastic",
        help="act with the mean action tanh(mu) (default: sample, as the thesis evaluates)"),
    force: bool = typer.Option(False, help="overwrite a complete eval directory"),
) -> None:
    """Evaluate a checkpoint: episode records for `oih report drive` (group by method and
    emotion: `oih report drive RUNS/*/eval/*`)."""
    from algos.drive.eval import CHECKPOINTS, EvalConfig, evaluate
    from reports.metrics import run_metrics
    from sumo_nets.config import EMOTION_MODELS, EMOTION_MODES, RESPAWN_SLOTS

    choice(emotion, EMOTION_MODES, "emotion mode")
    choice(checkpoint, CHECKPOINTS, "checkpoint")
    if emotion_model is not None:
        choice(emotion_model, EMOTION_MODELS, "emotion model")
    positive(episodes, "--episodes")
    positive(validation_episodes, "--validation-episodes")
    non_negative(seed, "--seed")
    non_negative(workers, "--workers")
    for value, name in ((horizon, "--horizon"), (end_factor, "--end-factor"),
                        (agents, "--agents"), (life_cap, "--life-cap")):
        if value is not None:
            positive(value, name)
    if delay_done is not None:
        non_negative(delay_done, "--delay-done")
    if respawn_slots is not None:
        choice(respawn_slots, RESPAWN_SLOTS, "respawn slots")
    if irrational is not None and not 0.0 <= irrational <= 1.0:
        raise ValueError(f"--irrational must lie in [0, 1], got {irrational}")
    cfg = EvalConfig(episodes=episodes, emotion=emotion, irrational_fraction=irrational,
                     seed=seed, checkpoint=checkpoint, workers=workers,
                     deterministic=deterministic, horizon=horizon, end_factor=end_factor,
                     num_agents=agents, life_cap=life_cap, respawn_slots=respawn_slots,
                     delay_done=delay_done,
                     emotion_model=emotion_model, validation_episodes=validation_episodes)
    run = evaluate(run_dir, cfg, out, force=force,
                   on_episode=lambda k: typer.echo(f"episode {k + 1}/{episodes} done"))
    from sumo_nets.config import DriveConfig

    env = run.config["env"]
    _warn_short_life(DriveConfig.from_options(**{k: env[k] for k in (
        "horizon", "end_factor", "life_cap", "decision_repeat", "step_length")}))
    m = run_metrics(run.read_table("episodes.csv"), int(run.config["horizon"]))
    typer.echo(f"wrote {run.path}: {episodes} episode(s), {run.config['method']} on "
               f"{run.config['scenario']}, emotion {emotion}")
    typer.echo(f"  success {m['success_rate']:.2f}  crash {m['crash_rate']:.2f}  "
               f"off-route {m['off_route_rate']:.2f}  safety {m['safety']:.2f}  "
               f"CV {m['cv']:.2f}  return {m['episode_return']:.1f}  "
               f"velocity {m['avg_velocity_kmh']:.1f} km/h")


@app.command()
def curves(run_dirs: list[Path] = typer.Argument(..., help="drive training run directories"),
           out: Path = typer.Option(Path("curves.png"), help="output image"),
           metric: str = typer.Option("episode_return", help="a progress.csv column"),
           ) -> None:
    """Training curves: one panel per scenario, mean ± std over seeds per method."""
    from reports.curves import plot_curves
    from reports.maps import FIGURE_SUFFIXES

    out_file(out, FIGURE_SUFFIXES, "figure")  # refused before reading any run
    plot_curves(run_dirs, out, metric)
    typer.echo(f"wrote {out}")


@app.command()
def emotion(run_dir: Path = typer.Argument(..., help="a drive rollout or eval directory "
                                                     "recorded with --emotion"),
            out: Path = typer.Option(Path("emotion.png"), help="output image"),
            ) -> None:
    """The emotion of the run's irrational agents over their lives, for agents that waited
    at least 10 s and agents that never waited 2 s, and emotion per decision while waiting
    and moving (from trajectories.csv)."""
    from reports.emotion import plot_emotion
    from reports.maps import FIGURE_SUFFIXES

    out_file(out, FIGURE_SUFFIXES, "figure")
    for line in plot_emotion(run_dir, out).lines():
        typer.echo(line)
    typer.echo(f"wrote {out}")
