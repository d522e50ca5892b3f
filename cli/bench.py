"""`oih bench ...`: speed and memory benchmarks that print their figures."""

from __future__ import annotations

import json

import typer

from cli.errors import choice, int_list, positive

app = typer.Typer(no_args_is_help=True, help="Benchmarks (figures printed, never asserted).")


@app.command("drive")
def drive(scenario: str = typer.Option("roundabout", help="scenario to measure"),
          agents: str = typer.Option("10,20,40,80", help="comma-separated agent counts"),
          decisions: int = typer.Option(150, help="decisions timed per agent count"),
          seed: int = typer.Option(0, help="seed of both runs"),
          as_json: bool = typer.Option(False, "--json", help="print one JSON object")) -> None:
    """env.step against a raw libsumo loop on the same simulation, per agent count."""
    from sumo_nets import SCENARIOS
    from sumo_nets.bench import bench_drive

    choice(scenario, SCENARIOS, "scenario")
    counts = int_list(agents, "--agents")
    positive(decisions, "--decisions")
    res = bench_drive(scenario, counts, decisions=decisions, seed=seed)
    if as_json:
        typer.echo(json.dumps(res))
        return
    import pandas as pd

    table = pd.DataFrame(res["rows"]).rename(columns={
        "agents": "agents", "env_ms": "env.step ms", "raw_ms": "raw loop ms",
        "env_over_raw": "env / raw", "ratio_min": "min", "ratio_max": "max",
        "learning_ms": "env.step ms (learning)", "peak_rss_mb": "peak RSS MB",
        "env_vehicles": "vehicles (env)",
        "raw_vehicles": "vehicles (raw)", "agent_steps_per_s": "agent-steps/s",
        "us_per_agent_step": "us / agent-step"})
    typer.echo(f"scenario {scenario}, {decisions} decisions per count, "
               f"{res['decision_repeat']} SUMO steps per decision, fastest of "
               f"{res['repeats']} alternating repeats (min/max: per-repeat env/raw ratios)")
    typer.echo(table.drop(columns=["decisions"]).to_markdown(index=False))
    typer.echo(f"env_over_raw at 40 agents: {res['env_over_raw']}   "
               f"step-time growth exponent in agents: {res.get('step_time_growth_exponent')}   "
               f"peak RSS: {res['peak_rss_mb']} MB")


@app.command("nav")
def nav(resolution: int = typer.Option(128, help="observation size (px)"),
        steps: int = typer.Option(600, help="live env steps timed"),
        as_json: bool = typer.Option(False, "--json", help="print one JSON object")) -> None:
    """Live env steps/s against raw getCameraImage (same scene, resolution), cached env."""
    from navsim.bench import bench_nav

    positive(steps, "--steps")
    if not 16 <= resolution <= 300:
        raise ValueError(f"resolution must be within 16..300, got {resolution}")
    res = bench_nav(resolution, steps)
    _print(res, as_json)


@app.command("train")
def train_bench(world: str = typer.Option("drive", help="drive | nav"),
                method: str = typer.Option(None, help="drive: ippo | copo | nepo | "
                                                      "ippo-shaped (default ippo); nav: a3c, "
                                                      "gve, savn, ... (default a3c)"),
                scenario: str = typer.Option("bottleneck", help="scenario to measure"),
                workers: int = typer.Option(2, help="rollout processes"),
                agents: int = typer.Option(None, help="agents (default: the scenario's)"),
                batch: int = typer.Option(2048, help="agent-steps per update"),
                updates: int = typer.Option(6, help="updates run (the first is warm-up)"),
                seed: int = typer.Option(0, help="seed of both runs"),
                overlap: bool = typer.Option(False, help="train with --overlap (collect the "
                                                         "next fragment while learning)"),
                as_json: bool = typer.Option(False, "--json", help="print one JSON object"),
                ) -> None:
    """Training agent-steps/s against env-only agent-steps/s (random actions), same
    scenario and workers; their ratio train_over_env (goal >= 0.5). With --world nav:
    A3C training frames/s on the cached env (goal for a3c >= 1000 with 2 workers)."""
    choice(world, ["drive", "nav"], "world")
    if world == "nav":
        _train_nav(method or "a3c", workers, seed, as_json)
        return
    from algos.drive.bench import bench_train
    from algos.drive.train import METHODS, TrainConfig
    from sumo_nets import SCENARIOS

    method = method or "ippo"
    choice(method, METHODS, "method")
    choice(scenario, SCENARIOS, "scenario")
    positive(workers, "--workers")
    positive(batch, "--batch")
    if agents is not None:
        positive(agents, "--agents")
    if updates < 2:
        raise ValueError(f"--updates must be at least 2 (the first is warm-up), got {updates}")
    cfg = TrainConfig(scenario=scenario, method=method, seed=seed, workers=workers,
                      batch_size=batch, num_agents=agents, overlap=overlap)
    res = bench_train(cfg, updates)
    _print(res, as_json)


def _train_nav(method: str, workers: int, seed: int, as_json: bool) -> None:
    from algos.nav.bench import bench_train_nav
    from algos.nav.config import NavTrainConfig
    from algos.nav.model import METHODS

    choice(method, METHODS, "method")
    if method == "random":
        raise ValueError("random does not train; bench a learning method")
    res = bench_train_nav(NavTrainConfig(method=method, seed=seed, workers=workers,
                                         rooms=("bathroom", "kitchen")))
    _print(res, as_json)


def _print(res: dict, as_json: bool) -> None:
    """One JSON object, or one `key value` line per figure."""
    if as_json:
        typer.echo(json.dumps(res))
        return
    for key, value in res.items():
        typer.echo(f"{key:26s} {value}")
