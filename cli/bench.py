"""`oih bench drive | nav | train | all`: speed and memory benchmarks that print their
figures.

`bench all` runs `bench drive`, `bench nav` and `bench train` (drive IPPO) one after
another in this process, so the figures are comparable with the single commands' (whose
defaults it uses; `--quick` shrinks every budget for a smoke run whose figures are not for
quoting), and writes them into one Markdown table with the machine described (`machine`,
`write_markdown`).
"""

from __future__ import annotations

import json
import os
import platform
from collections.abc import Callable
from pathlib import Path
from typing import Any

import typer

from cli.errors import UserError, choice, int_list, out_file, positive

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
                method: str = typer.Option(None, help="drive: comma-separated, of ippo | "
                                                      "copo | nepo | ippo-shaped (default "
                                                      "ippo); nav: a3c, gve, savn, ... "
                                                      "(default a3c)"),
                scenario: str = typer.Option("t-intersection", help="scenario to measure"),
                workers: str = typer.Option("2", help="rollout processes; comma-separated "
                                                      "to compare settings"),
                agents: int = typer.Option(None, help="agents (default: the scenario's)"),
                batch: int = typer.Option(2048, help="agent-steps per update"),
                updates: int = typer.Option(10, help="updates run (the first is warm-up)"),
                seed: int = typer.Option(0, help="seed of both runs"),
                overlap: str = typer.Option("off", help="on | off | both: train with "
                                                        "--overlap (collect the next "
                                                        "fragment while learning)"),
                envs: str = typer.Option("32", help="nav: envs per learner process; "
                                                    "comma-separated to compare"),
                rollout: int = typer.Option(20, help="nav: steps per env between updates"),
                threads: str = typer.Option("1", help="nav: torch threads per process; "
                                                      "comma-separated to compare"),
                seconds: float = typer.Option(60.0, help="nav: training seconds per setting"),
                rooms: str = typer.Option("bathroom,kitchen", help="nav: room types trained "
                                                                   "on, comma-separated, or "
                                                                   "'all'"),
                precision: str = typer.Option("fp32", help="fp32 | bf16 (the "
                                                           "learner's products under "
                                                           "bfloat16 autocast); "
                                                           "comma-separated to compare"),
                as_json: bool = typer.Option(False, "--json", help="print one JSON object"),
                ) -> None:
    """Training agent-steps/s against env-only agent-steps/s (random actions), same
    scenario and workers; their ratio train_over_env (goal >= 0.5). Several methods,
    worker counts or both overlap settings are measured one after another in this run,
    one row each, and the fastest setting of each method is printed (goals: ippo >= 8000,
    nepo >= 5000 agent-steps/s). With --world nav: A3C training frames/s on the cached
    env, with the env-only rate beside it (goals on a 2-core machine: a3c >= 10,000,
    gve >= 5,000, savn >= 3,000 frames/s); several methods, worker, thread or env counts
    are measured one after another. Both worlds print the matrix-product roofline beside
    the rate: FLOPs per frame (nav) or per learner agent-step (drive), the machine's best
    one-thread product rate, the rate they allow (bound_...) and the share reached
    (train_over_bound)."""
    choice(world, ["drive", "nav"], "world")
    counts = int_list(workers, "--workers")
    precisions = _precisions(precision)
    if world == "nav":
        from navsim.catalog import parse_rooms

        _train_nav(method or "a3c", counts, int_list(threads, "--threads"),
                   int_list(envs, "--envs"), rollout, seconds, seed, parse_rooms(rooms),
                   precisions, as_json)
        return
    from algos.drive.bench import bench_train
    from algos.drive.train import METHODS, TrainConfig
    from algos.ppo import PPOConfig
    from sumo_nets import SCENARIOS

    methods = [m.strip() for m in (method or "ippo").split(",") if m.strip()]
    for m in methods:
        choice(m, METHODS, "method")
    choice(scenario, SCENARIOS, "scenario")
    choice(overlap, ["on", "off", "both"], "--overlap")
    positive(batch, "--batch")
    if agents is not None:
        positive(agents, "--agents")
    if updates < 2:
        raise ValueError(f"--updates must be at least 2 (the first is warm-up), got {updates}")
    overlaps = {"on": [True], "off": [False], "both": [False, True]}[overlap]
    results = []
    settings = [(w, ov, p) for w in counts for ov in overlaps for p in precisions]
    for m in methods:
        for w, ov, p in settings:
            if len(methods) * len(settings) > 1:
                typer.echo(f"bench train: {m}, {w} workers, overlap {ov}, {p} ...", err=True)
            cfg = TrainConfig(scenario=scenario, method=m, seed=seed, workers=w,
                              batch_size=batch, num_agents=agents, overlap=ov,
                              ppo=PPOConfig(precision=p))
            results.append(bench_train(cfg, updates))
    _print_settings(results, "train_agent_steps_per_s", as_json,
                    lambda r: f"fastest {r['method']}: {r['train_agent_steps_per_s']} "
                              f"agent-steps/s with {r['workers']} workers, overlap "
                              f"{r['overlap']}, {r['precision']} "
                              f"(train_over_env {r['train_over_env']})")


def _print_settings(results: list[dict], rate: str, as_json: bool,
                    line: Callable[[dict], str]) -> None:
    """One measured setting as _print does; several as a table (or JSON rows) and the
    fastest of each method."""
    if len(results) == 1:
        _print(results[0], as_json)
        return
    best = _fastest(results, rate)
    if as_json:
        typer.echo(json.dumps({"rows": results, "best": best}))
        return
    import pandas as pd

    typer.echo(pd.DataFrame(results).to_markdown(index=False))
    for r in best:
        typer.echo(line(r))


def _fastest(results: list[dict], rate: str = "train_agent_steps_per_s") -> list[dict]:
    """Per method, the row of the highest `rate`."""
    best: dict[str, dict] = {}
    for r in results:
        if r["method"] not in best or r[rate] > best[r["method"]][rate]:
            best[r["method"]] = r
    return list(best.values())


def _precisions(text: str) -> list[str]:
    from algos.ppo import PRECISIONS

    names = [p.strip() for p in text.split(",") if p.strip()]
    if not names:
        raise UserError("--precision names no precision")
    for p in names:
        choice(p, PRECISIONS, "--precision")
    return names


def _train_nav(methods: str, workers: list[int], threads: list[int], envs: list[int],
               rollout: int, seconds: float, seed: int, rooms: tuple[str, ...],
               precisions: list[str], as_json: bool) -> None:
    from algos.nav.bench import bench_train_nav
    from algos.nav.config import NavTrainConfig
    from algos.nav.model import METHODS

    names = [m.strip() for m in methods.split(",") if m.strip()]
    for m in names:
        choice(m, METHODS, "method")
        if m == "random":
            raise UserError("random does not train; bench a learning method")
    positive(seconds, "--seconds")
    results = []
    settings = [(w, t, n, p) for n in envs for w in workers for t in threads
                for p in precisions]
    for m in names:
        flops = {}  # per env count: workers, threads and precision do not change it
        for w, t, n, p in settings:
            if len(names) * len(settings) > 1:
                typer.echo(f"bench train: {m}, {w} workers, {t} threads, {n} envs, {p} ...",
                           err=True)
            cfg = NavTrainConfig(method=m, seed=seed, workers=w, envs=n, rollout=rollout,
                                 threads=t, rooms=rooms, precision=p)
            results.append(bench_train_nav(cfg, seconds, flops.get(n)))
            flops[n] = results[-1].pop("flops_per_frame")
    _print_settings(results, "train_frames_per_s", as_json,
                    lambda r: f"fastest {r['method']}: {r['train_frames_per_s']} frames/s "
                              f"with {r['workers']} workers x {r['threads']} threads x "
                              f"{r['envs']} envs, {r['precision']} "
                              f"(env only {r['env_frames_per_s']})")


def _print(res: dict, as_json: bool) -> None:
    """One JSON object, or one `key value` line per figure."""
    if as_json:
        typer.echo(json.dumps(res))
        return
    for key, value in res.items():
        typer.echo(f"{key:26s} {value}")


# ---- bench all --------------------------------------------------------------------------
def machine() -> dict[str, str]:
    """What the figures were measured on."""
    from reports.records import git_commit, package_versions, utc_now

    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    mem = ""
    try:
        kb = int(Path("/proc/meminfo").read_text().split()[1])
        mem = f"{kb / 2**20:.1f} GiB"
    except (OSError, ValueError, IndexError):
        pass
    load = " / ".join(f"{x:.2f}" for x in os.getloadavg()) if hasattr(os, "getloadavg") else ""
    versions = package_versions()
    return {"date (UTC)": utc_now(),
            "system": f"{platform.system()} {platform.release()}", "cpu": cpu,
            "cores": str(os.cpu_count()), "memory": mem, "load average (1/5/15 min)": load,
            "python": platform.python_version(),
            "packages": ", ".join(f"{k} {v}" for k, v in versions.items()),
            "git commit": git_commit() or "-"}


def _rows(name: str, setting: str, res: dict[str, Any], keys: dict[str, str]) -> list[dict]:
    return [{"benchmark": name, "setting": setting, "figure": label, "value": res[k]}
            for k, label in keys.items() if k in res]


def run_all(quick: bool) -> list[dict]:
    from algos.drive.bench import bench_train
    from algos.drive.train import TrainConfig
    from navsim.bench import bench_nav
    from sumo_nets.bench import bench_drive

    rows: list[dict] = []
    counts = [10, 40] if quick else [10, 20, 40, 80]
    typer.echo(f"bench drive (roundabout, agents {counts}) ...", err=True)
    drive = bench_drive("roundabout", counts, decisions=30 if quick else 150,
                        repeats=1 if quick else 5)
    for r in drive["rows"]:
        rows += _rows("drive", f"roundabout, {r['agents']} agents", r, {
            "env_ms": "env.step ms", "raw_ms": "raw libsumo loop ms",
            "env_over_raw": "env / raw", "agent_steps_per_s": "agent-steps/s",
            "peak_rss_mb": "peak RSS MB"})
    typer.echo("bench nav (kitchen_21, 128 px) ...", err=True)
    nav = bench_nav(128, 100 if quick else 600, cached_steps=20_000 if quick else 200_000,
                    repeats=1 if quick else 3)
    rows += _rows("nav", f"{nav['scene']}, {nav['resolution']} px", nav, {
        "live_steps_per_s": "live env steps/s", "raw_renders_per_s": "raw getCameraImage/s",
        "live_over_raw": "live / raw", "own_renders_per_s": "env's own renders/s",
        "live_over_own": "live / own renders", "cached_steps_per_s": "cached env steps/s",
        "cache_build_s_per_scene": "cache build s/scene", "peak_memory_mb": "peak RSS MB"})
    typer.echo("bench train (drive ippo, bottleneck, 1 worker, overlap) ...", err=True)
    cfg = TrainConfig(scenario="bottleneck", method="ippo", seed=0, workers=1,
                      batch_size=512 if quick else 2048, overlap=True)
    train = bench_train(cfg, 2 if quick else 6)
    rows += _rows("train", "drive ippo, bottleneck, 1 worker, overlap", train, {
        "train_agent_steps_per_s": "training agent-steps/s",
        "env_agent_steps_per_s": "env-only agent-steps/s", "train_over_env": "train / env"})
    return rows


def write_markdown(rows: list[dict], about: dict[str, str], quick: bool) -> str:
    import pandas as pd

    lines = ["# oih benchmarks", ""]
    if quick:
        lines += ["**--quick**: shrunken budgets, a smoke run; do not quote these figures.", ""]
    lines += [f"- **{k}**: {v}" for k, v in about.items()] + [""]
    lines.append(pd.DataFrame(rows).to_markdown(index=False, disable_numparse=True))
    return "\n".join(lines) + "\n"


@app.command("all")
def bench_all(out: Path = typer.Option(Path("bench.md"), help="Markdown file to write"),
              quick: bool = typer.Option(False, help="small budgets (a smoke run)")) -> None:
    """Every benchmark (drive, nav, train) into one Markdown table with the machine's
    description."""
    from reports.records import atomic_write_text

    out_file(out, (".md",), "table")
    text = write_markdown(run_all(quick), machine(), quick)
    atomic_write_text(out, text)
    typer.echo(text, nl=False)
    typer.echo(f"wrote {out}", err=True)
