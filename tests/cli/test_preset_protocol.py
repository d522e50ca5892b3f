"""With SUMO's own drivers (`--policy sumo`), every driving preset's env settings give
success >= 0.9 on its scenario: the protocol lets agents finish (a spawn at the horizon
keeps its whole life cap). Settings are read from the presets' trial commands, both
scales, and docs/results/drive-small.yaml; the horizon-1000 ones are slow (~30 s each)."""

from __future__ import annotations

import inspect
from pathlib import Path

import pytest

import cli.drive
from algos.drive.rollout import RolloutConfig, run_drive_rollout
from cli.sweeps.preset import load_preset, shipped
from cli.sweeps.trials import plan
from sumo_nets import SCENARIOS
from sumo_nets.config import DEFAULT_RESPAWN_SLOTS

REPO = Path(__file__).resolve().parents[2]


def _cli_default(name: str):
    return inspect.signature(cli.drive.train).parameters[name].default.default


def _env_settings() -> list[tuple[str, str, dict]]:
    """(label, scenario, env options) of every distinct training env of the drive presets
    (both scales) and docs/results/drive-small.yaml, read from their trial commands."""
    sources = [(n, s) for n in shipped() for s in ("mini", "full")]
    sources.append((str(REPO / "docs" / "results" / "drive-small.yaml"), "mini"))
    found: dict[tuple, str] = {}
    for name, scale in sources:
        preset = load_preset(name, scale)
        if preset.world != "drive":
            continue
        for trial in plan(preset, "/r"):
            args = next(s.args for s in trial.steps if s.kind == "train")

            def opt(flag, default, args=args):
                return type(default)(args[args.index(flag) + 1]) if flag in args else default

            key = (opt("--scenario", ""), opt("--horizon", _cli_default("horizon")),
                   opt("--end-factor", _cli_default("end_factor")),
                   opt("--agents", 0) or None, opt("--respawn-slots", DEFAULT_RESPAWN_SLOTS))
            found.setdefault(key, f"{Path(name).stem}:{scale}")
    return [(label, sc, {"horizon": h, "end_factor": f, "respawn_slots": r,
                         **({"num_agents": n} if n else {})})
            for (sc, h, f, n, r), label in sorted(found.items())]


_SETTINGS = _env_settings()


@pytest.mark.parametrize(
    "scenario,options",
    [pytest.param(sc, opts, id=f"{sc}-h{opts['horizon']}-x{opts['end_factor']}",
                  marks=[pytest.mark.slow] if opts["horizon"] > 200 else [])
     for _label, sc, opts in _SETTINGS])
def test_sumo_drivers_finish_under_every_preset(scenario, options, tmp_path):
    # SUMO's drivers gridlock the roundabout's two-lane ring now and then (40 agents, horizon
    # 1000, respawns at the entries: seeds 0 and 1 score 0.91 and 0.75, seeds 2-7 0.92-1.00;
    # 0.93 over seeds 0-5), so its long episodes are judged over six
    episodes_run = 6 if scenario == "roundabout" and options["horizon"] > 200 else 2
    run = run_drive_rollout(RolloutConfig(scenario=scenario, policy="sumo", seed=0,
                                          episodes=episodes_run), tmp_path / "run", options)
    episodes = run.read_table("episodes.csv")
    success = float((episodes["outcome"] == "success").mean())
    print(f"{scenario} {options}: success {success:.3f} over {len(episodes)} agents")
    assert len(episodes) >= episodes_run * SCENARIOS[scenario].num_agents
    assert success >= 0.9, f"{scenario} {options}: success {success:.2f}"


def test_every_driving_preset_setting_is_covered():
    scenarios = {(sc, opts["horizon"]) for _label, sc, opts in _SETTINGS}
    assert {sc for sc, _h in scenarios} == set(SCENARIOS)
    assert {h for _sc, h in scenarios} == {100, 1000}
