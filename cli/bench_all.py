"""`oih bench all --out bench.md`: every benchmark, one table, the machine described.

Runs `bench drive`, `bench nav` and `bench train` (drive IPPO) one after another in this
process, so the figures are comparable with the single commands' (whose defaults it uses;
`--quick` shrinks every budget for a smoke run whose figures are not for quoting).
"""

from __future__ import annotations

import datetime as _dt
import os
import platform
from pathlib import Path
from typing import Any

import typer

from cli.bench import app
from cli.errors import UserError


def machine() -> dict[str, str]:
    """What the figures were measured on."""
    from reports.records import git_commit, package_versions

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
    return {"date (UTC)": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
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
        "live_over_raw": "live / raw", "cached_steps_per_s": "cached env steps/s",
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
    from cli.report import probe_folder
    from reports.records import atomic_write_text

    if out.suffix.lower() != ".md":
        raise UserError(f"--out {out}: must be a .md file")
    if not out.parent.is_dir():
        raise UserError(f"--out {out}: folder {out.parent} does not exist")
    probe_folder(out.parent, f"--out {out}")
    text = write_markdown(run_all(quick), machine(), quick)
    atomic_write_text(out, text)
    typer.echo(text, nl=False)
    typer.echo(f"wrote {out}", err=True)
