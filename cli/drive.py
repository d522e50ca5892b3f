"""`oih drive rollout | plot`: reference-policy rollouts and trajectory maps."""

from __future__ import annotations

from pathlib import Path

import typer

from cli.errors import choice, non_negative, positive

app = typer.Typer(no_args_is_help=True, help="The driving world: rollouts and trajectory maps.")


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
    agents: int = typer.Option(None, help="agents on the road (default: the scenario's)"),
    horizon: int = typer.Option(1000, help="decisions during which agents respawn"),
    irrational: float = typer.Option(0.3, help="fraction of irrational agents"),
    background: int = typer.Option(0, help="SUMO-driven background vehicles"),
    out: Path = typer.Option(Path("runs/drive-rollout"), help="run directory to write"),
    force: bool = typer.Option(False, help="overwrite a complete run directory"),
) -> None:
    """Run a reference policy and write a run directory (run.json, episodes.csv, ...)."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn

    from algos.drive_rollout import POLICIES, RolloutConfig, run_drive_rollout
    from reports.metrics import run_metrics
    from sumo_nets.config import EMOTION_MODES

    choice(scenario, scenario_names(), "scenario")
    choice(policy, POLICIES, "policy")
    choice(emotion, EMOTION_MODES, "emotion mode")
    positive(episodes, "--episodes")
    positive(horizon, "--horizon")
    non_negative(background, "--background")
    if agents is not None:
        positive(agents, "--agents")
    options = {"emotion": emotion, "horizon": horizon, "irrational_fraction": irrational,
               "background_vehicles": background}
    if agents is not None:
        options["num_agents"] = agents
    cfg = RolloutConfig(scenario=scenario, policy=policy, episodes=episodes, seed=seed)
    with Progress(TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
                  TextColumn("episodes  {task.fields[decision]}"), transient=True) as bar:
        task = bar.add_task(f"{scenario} / {policy}", total=episodes, decision="")

        def tick(ep: int, t: int) -> None:
            # an episode ends when its last agent leaves, somewhere after the horizon
            bar.update(task, completed=ep + min(t / (horizon + 1), 0.99),
                       decision=f"decision {t}")

        run = run_drive_rollout(cfg, out, options, force=force, on_step=tick)
    m = run_metrics(run.read_table("episodes.csv"), horizon)
    typer.echo(f"wrote {out}: {episodes} episode(s) of {scenario} with the {policy} policy, "
               f"emotion {emotion}")
    typer.echo(f"  success {m['success_rate']:.2f}  crash {m['crash_rate']:.2f}  "
               f"off-route {m['off_route_rate']:.2f}  safety {m['safety']:.2f}  "
               f"CV {m['cv']:.2f}  return {m['episode_return']:.1f}  "
               f"velocity {m['avg_velocity_kmh']:.1f} km/h")


@app.command()
def plot(run_dir: Path = typer.Argument(..., help="a drive run directory"),
         out: Path = typer.Option(Path("traj.png"), help="output image (.png, .pdf, .svg)"),
         episode: int = typer.Option(None, help="episode to draw (default: the first)")) -> None:
    """Draw the network with agent trajectories and crash points (thesis figure 2.2)."""
    from reports.figures import plot_trajectories
    from reports.tables import load_drive_run
    from sumo_nets import load_geometry

    run = load_drive_run(run_dir)
    scenario = choice(str(run.config.get("scenario")), scenario_names(), "scenario")
    geo = load_geometry(scenario)
    plot_trajectories(run_dir, geo.lane_shapes, out, junctions=geo.junction_shapes,
                      episode=episode, spawn_xy=[s.xy for s in geo.slots],
                      destinations=geo.destination_xy)
    typer.echo(f"wrote {out}")
