"""Trials of a preset: names, the `oih` commands each runs, and their state on disk.

A trial's state is read from its run directories only (run.json `status`), so a sweep
that was killed is picked up where it stopped: complete steps are skipped, an
interrupted training run continues with `--resume` from its latest checkpoint, and an
unfinished evaluation (minutes at most) is run again from scratch.
"""

from __future__ import annotations

import itertools
import json
import re
import shutil
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from cli.sweeps.preset import AXES, Preset, eval_emotion


@dataclass
class Step:
    """One `oih` command of a trial and the output that tells whether it is done."""

    kind: str
    """train | eval | value-error | rollout."""
    args: list[str]
    """The command line after `oih`."""
    output: str
    """Run directory (or file, for value-error) this step writes."""
    resume_args: list[str] = field(default_factory=list)
    """Extra arguments when an unfinished output can be continued (train: --resume)."""


@dataclass
class Trial:
    """One combination of the grid: a run directory ROOT/<name> and the steps that fill it."""

    name: str
    """The folder name under ROOT, made of the grid values that vary between trials."""
    values: dict[str, Any]
    """Grid axis -> this trial's value."""
    steps: list[Step]
    """The commands that fill the trial, in order (the first writes its run directory)."""

    @property
    def run_dir(self) -> str:
        return self.steps[0].output


def _flag(name: str) -> str:
    return "--" + name.replace("_", "-")


def options_args(options: dict[str, Any]) -> list[str]:
    """Preset options as command-line flags: `true` is a bare flag, `false` its --no- form."""
    out: list[str] = []
    for name, value in options.items():
        if value is True:
            out.append(_flag(name))
        elif value is False:
            out.append("--no-" + _flag(name)[2:])
        else:
            out += [_flag(name), str(value)]
    return out


def _slug(value: Any) -> str:
    text = ",".join(map(str, value)) if isinstance(value, list | tuple) else str(value)
    return re.sub(r"[^A-Za-z0-9.+_-]+", "+", text).strip("+") or "x"


def _combinations(preset: Preset) -> list[dict[str, Any]]:
    seen, out = set(), []
    for grid in preset.grids:
        axes = [a for a in AXES[preset.world] if a in grid]
        for combo in itertools.product(*(grid[a] for a in axes)):
            values = dict(zip(axes, combo, strict=True))
            if values.get("budget") is None and preset.world != "drive-rollout":
                values["budget"] = preset.budget
            key = json.dumps(values, sort_keys=True, default=str)
            if key not in seen:
                seen.add(key)
                out.append(values)
    return out


def _name(values: dict[str, Any], varying: set[str], world: str) -> str:
    parts = []
    for axis in AXES[world]:
        if axis == "seed" or axis not in values:
            continue
        if axis in ("method", "policy", "scenario") or axis in varying:
            value = _slug(values[axis])
            parts.append(f"setup{value}" if axis == "setup" else
                         f"b{value}" if axis == "budget" else value)
    return "-".join(parts + [f"s{values['seed']}"])


EVAL_FOLDER_OPTIONS = {"horizon": ("horizon", int), "end-factor": ("end_factor", int),
                       "agents": ("num_agents", int), "life-cap": ("life_cap", int),
                       "irrational": ("irrational_fraction", float),
                       "respawn-slots": ("respawn_slots", str),
                       "delay-done": ("delay_done", int), "deterministic": ("deterministic", bool)}
"""`oih drive eval` options that name its default folder (`algos.drive.eval.default_out`)
-> the EvalConfig field and its type."""


def _folder_options(opts: dict[str, Any]) -> dict[str, Any]:
    """The EvalConfig fields of a preset's eval options that name the eval's folder (a
    preset may spell them with - or _)."""
    out = {}
    for name, value in opts.items():
        key = str(name).replace("_", "-")
        if key in EVAL_FOLDER_OPTIONS and value is not None:
            field, kind = EVAL_FOLDER_OPTIONS[key]
            out[field] = kind(value)
    return out


def _steps(preset: Preset, v: dict[str, Any], run: Path) -> list[Step]:
    if preset.world == "drive-rollout":
        args = ["drive", "rollout", "--scenario", str(v["scenario"]), "--policy",
                str(v["policy"]), "--seed", str(v["seed"]),
                "--emotion", str(v.get("emotion", "off")),
                *options_args(preset.train), "--out", str(run), "--force"]
        return [Step("rollout", args, str(run))]
    if preset.world == "drive":
        train = ["drive", "train", "--scenario", str(v["scenario"]), "--method", str(v["method"]),
                 "--seed", str(v["seed"]), "--steps", str(v["budget"]),
                 *options_args(preset.train), "--out", str(run)]
        steps = [Step("train", train, str(run), ["--resume"])]
        from algos.drive.eval import EvalConfig, default_out

        opts = preset.eval
        for emotion in preset.emotion:
            mode, model = eval_emotion(emotion)
            chosen = ["--emotion", mode] + (["--emotion-model", model] if model else [])
            # the folder `oih drive eval` writes without --out, so a done step is found
            cfg = EvalConfig(emotion=mode, emotion_model=model,
                             checkpoint=str(opts.get("checkpoint", "latest")),
                             **_folder_options(opts))
            steps.append(Step("eval", ["drive", "eval", str(run), *chosen, *options_args(opts)],
                              str(default_out(run, cfg))))
        return steps
    train = ["nav", "train", "--method", str(v["method"]), "--seed", str(v["seed"]),
             "--budget", str(v["budget"])]
    if "rooms" in v:
        train += ["--rooms", str(v["rooms"])]  # e.g. "all" or "kitchen,bedroom"
    if "setup" in v:
        train += ["--setup", str(v["setup"])]
    train += [*options_args(preset.train), "--out", str(run)]
    steps = [Step("train", train, str(run), ["--resume"])]
    for split in preset.split:
        steps.append(Step("eval", ["nav", "eval", str(run), "--split", split,
                                   *options_args(preset.eval)], str(run / "eval" / split)))
    if preset.value_error and (preset.value_error_methods is None
                               or v["method"] in preset.value_error_methods):
        out = run / "value_error.csv"
        steps.append(Step("value-error", ["nav", "value-error", str(run), "--episodes",
                                          str(preset.value_error),
                                          *options_args(preset.value_error_options),
                                          "--out", str(out)], str(out)))
    return steps


def plan(preset: Preset, root: str | Path) -> list[Trial]:
    """Every trial of the preset, in grid order, with run directories under `root`."""
    combos = _combinations(preset)
    varying = {a for a in AXES[preset.world]
               if len({json.dumps(c.get(a), default=str) for c in combos}) > 1}
    trials, names = [], set()
    for values in combos:
        name = _name(values, varying, preset.world)
        if name in names:  # two grid blocks that differ only in an axis no name shows
            name = f"{name}-{len(names)}"
        names.add(name)
        trials.append(Trial(name, values, _steps(preset, values, Path(root) / name)))
    return trials


# ---- state on disk ----------------------------------------------------------------------
def output_status(step: Step) -> str:
    """missing | running | interrupted | failed | complete (value-error: missing | complete)."""
    path = Path(step.output)
    if step.kind == "value-error":
        return "complete" if path.is_file() and path.stat().st_size > 0 else "missing"
    try:
        status = json.loads((path / "run.json").read_text()).get("status")
    except (OSError, json.JSONDecodeError):
        return "missing"
    return status if status in ("running", "interrupted", "failed", "complete") else "missing"


def trial_status(trial: Trial) -> str:
    """complete when every step is; pending when nothing started; else the first unfinished
    step's status (running, interrupted or failed)."""
    states = [output_status(s) for s in trial.steps]
    if all(s == "complete" for s in states):
        return "complete"
    unfinished = [s for s in states if s not in ("complete", "missing")]
    if unfinished:
        return unfinished[0]
    return "pending" if all(s == "missing" for s in states) else "partial"


def command_for(step: Step) -> list[str] | None:
    """The arguments that bring `step` to complete from its state on disk (None: done).

    A train step continues with --resume when a checkpoint exists, else starts over with
    --force (the run had not written one yet). An unfinished eval directory is removed and
    run again: evaluations are short and have no resume.
    """
    state = output_status(step)
    if state == "complete":
        return None
    path = Path(step.output)
    if step.kind == "train" and state != "missing":
        if (path / "checkpoints" / "latest.pt").is_file():
            return step.args + step.resume_args
        return step.args + ["--force"]
    if step.kind == "eval" and path.exists():
        shutil.rmtree(path)  # ours: an unfinished eval of this trial
    return list(step.args)


def describe(trial: Trial) -> dict[str, Any]:
    return {"name": trial.name, "values": trial.values, "run_dir": trial.run_dir,
            "steps": [asdict(s) for s in trial.steps]}
