"""Presets: YAML grids of trials, shipped in `cli/presets/` or given as a path.

A preset names a world and a grid; `scales` override parts of it per `--scale`::

    description: Table 6.1, T-intersection
    world: drive                  # drive | nav | drive-rollout
    thesis: table-6-1             # the thesis numbers beside ours (reports/data/)
    grid:                         # one trial per combination; a list of grids is their union
      scenario: [t-intersection]
      method: [ippo, copo, nepo]
      seed: [0, 1, 2, 3, 4]
    budget: 1000000               # drive: --steps; nav: --budget (e.g. 2000episodes)
    emotion: [off]                # drive: eval modes, all from the same trained policy;
                                  # MODE-MODEL (act-sa-level) also sets the emotion model
    train: {horizon: 1000}        # more options of the train command (names without --)
    eval: {episodes: 20}
    scales:
      mini: {budget: 20000, grid: {seed: [0, 1]}, train: {horizon: 100}}
      full: {}

A scale's `grid` mapping replaces those axes in every block; a list of blocks replaces
the whole grid.

Every key is checked here, so a typo fails before any trial starts, with one line that
names the key (`PresetError`, a ValueError that `oih` prints as `error: ...`).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

WORLDS = ("drive", "nav", "drive-rollout")
SCALES = ("mini", "full")
# Grid axes per world; a trial is one value of each. The runner sets these options itself.
AXES = {
    "drive": ("scenario", "method", "seed", "budget"),
    "nav": ("method", "seed", "budget", "rooms", "setup"),
    "drive-rollout": ("scenario", "policy", "seed", "emotion"),
}
REQUIRED_AXES = {"drive": ("scenario", "method", "seed"), "nav": ("method", "seed"),
                 "drive-rollout": ("scenario", "policy", "seed")}
# Keys that may stand at the top level (and, except world/thesis/scales, inside a scale).
TOP_KEYS = ("description", "world", "thesis", "grid", "budget", "emotion", "split",
            "value_error", "value_error_methods", "value_error_options", "train", "eval",
            "scales")
SCALE_KEYS = ("description", "grid", "budget", "emotion", "split", "value_error",
              "value_error_methods", "value_error_options", "train", "eval")
WORLD_KEYS = {"drive": ("budget", "emotion", "train", "eval"),
              "nav": ("budget", "split", "value_error", "value_error_methods",
                      "value_error_options", "train", "eval"),
              "drive-rollout": ("train",)}
# Options the runner passes itself: a preset may not set them in train/eval.
RESERVED = ("out", "resume", "force", "seed", "scenario", "method", "policy", "steps", "budget",
            "emotion", "emotion-model", "split", "rooms", "setup")


class PresetError(ValueError):
    """A preset that cannot be used; the message names the file and the bad key."""


@dataclass
class Preset:
    """A preset resolved at one scale."""

    name: str
    """Preset name (file stem)."""
    source: str
    """Where it was read from."""
    world: str
    """drive | nav | drive-rollout."""
    scale: str
    """The --scale it was resolved at ("any" for a preset without scales)."""
    grids: list[dict[str, list[Any]]]
    """Grid blocks (axis -> values); the trials are the union of their products."""
    description: str = ""
    """One line on what it reproduces."""
    thesis: str | None = None
    """Thesis table/figure id whose numbers stand beside ours."""
    budget: Any = None
    """Default budget when the grid has no budget axis."""
    emotion: list[str] = field(default_factory=lambda: ["off"])
    """drive: eval emotion modes."""
    split: list[str] = field(default_factory=lambda: ["test"])
    """nav: eval splits."""
    value_error: int | None = None
    """nav: episodes of `oih nav value-error` per trial (None: not run)."""
    value_error_methods: list[str] | None = None
    """nav: the methods whose trials run value-error (None: all; a random policy has no
    value function to measure)."""
    value_error_options: dict[str, Any] = field(default_factory=dict)
    """nav: more options of `oih nav value-error` (e.g. min-trajectories)."""
    train: dict[str, Any] = field(default_factory=dict)
    """Extra options of the train (or rollout) command."""
    eval: dict[str, Any] = field(default_factory=dict)
    """Extra options of the eval command."""


def shipped() -> list[str]:
    """Names of the presets shipped with oih."""
    folder = resources.files("cli") / "presets"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".yaml"))


def _read(name_or_path: str) -> tuple[str, str, Any]:
    path = Path(name_or_path)
    if name_or_path in shipped():
        res = resources.files("cli") / "presets" / f"{name_or_path}.yaml"
        text, where, name = res.read_text(), f"preset {name_or_path}", name_or_path
    elif path.suffix in (".yaml", ".yml") or path.exists():
        if not path.is_file():
            raise PresetError(f"preset file {path} does not exist")
        text, where, name = path.read_text(), f"preset {path}", path.stem
    else:
        raise PresetError(f"unknown preset {name_or_path!r}; shipped presets: "
                          f"{', '.join(shipped())} (or give a path to a .yaml file)")
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        line = getattr(getattr(exc, "problem_mark", None), "line", None)
        at = f" (line {line + 1})" if line is not None else ""
        raise PresetError(f"{where}: not valid YAML{at}: {getattr(exc, 'problem', exc)}") \
            from None
    if not isinstance(data, dict):
        raise PresetError(f"{where}: must be a mapping of keys (world, grid, ...)")
    return name, where, data


def _unknown(where: str, mapping: dict, valid, prefix: str = "") -> None:
    for key in mapping:
        if key not in valid:
            raise PresetError(f"{where}: unknown key {prefix + str(key)!r}; valid keys here: "
                              f"{', '.join(valid)}")


def _options(where: str, value: Any, key: str) -> dict[str, Any]:
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise PresetError(f"{where}: {key!r} must be a mapping of option: value")
    for opt, v in value.items():
        if not isinstance(opt, str) or not opt or not opt.replace("-", "").replace("_", "") \
                .isalnum():
            raise PresetError(f"{where}: {key}.{opt!r} is not an option name")
        if opt.replace("_", "-") in RESERVED:
            raise PresetError(f"{where}: {key}.{opt} is set by the sweep itself (grid axes, "
                              f"budget, --out, --resume); remove it")
        if isinstance(v, dict | list):
            raise PresetError(f"{where}: {key}.{opt} must be a single value")
    return dict(value)


def _grids(where: str, world: str, value: Any, key: str) -> list[dict[str, list[Any]]]:
    blocks = value if isinstance(value, list) else [value]
    out = []
    for i, block in enumerate(blocks):
        at = key if len(blocks) == 1 else f"{key}[{i}]"
        if not isinstance(block, dict) or not block:
            raise PresetError(f"{where}: {at!r} must be a mapping of axis: [values]")
        for axis, values in block.items():
            if axis not in AXES[world]:
                raise PresetError(f"{where}: unknown key {at + '.' + str(axis)!r}; grid axes of "
                                  f"the {world} world: {', '.join(AXES[world])}")
            values = values if isinstance(values, list) else [values]
            if not values:
                raise PresetError(f"{where}: {at}.{axis} is an empty list")
            if axis == "seed" and not all(isinstance(v, int) and v >= 0 for v in values):
                raise PresetError(f"{where}: {at}.seed must be a list of non-negative integers")
            if any(isinstance(v, dict | list) or v is None for v in values):
                raise PresetError(f"{where}: {at}.{axis} must be a list of plain values")
            block = {**block, axis: values}
        out.append(dict(block))
    return out


def _check_layer(where: str, world: str, layer: dict, prefix: str) -> None:
    """Types of the keys a preset and its scales share."""
    for key in layer:
        if key in SCALE_KEYS and key not in ("description", "grid") \
                and key not in WORLD_KEYS[world]:
            raise PresetError(f"{where}: key {prefix + key!r} does not apply to the {world} world")
    for key in ("emotion", "split", "value_error_methods"):
        if key in layer and not (isinstance(layer[key], list) and layer[key]
                                 and all(isinstance(v, str) for v in layer[key])):
            raise PresetError(f"{where}: {prefix + key!r} must be a non-empty list of names")
    if "value_error" in layer and layer["value_error"] is not None and not (
            isinstance(layer["value_error"], int) and layer["value_error"] > 0):
        raise PresetError(f"{where}: {prefix}value_error must be a positive number of episodes")
    for key in ("train", "eval", "value_error_options"):
        if key in layer:
            _options(where, layer[key], prefix + key)


def eval_emotion(entry: str, where: str = "preset") -> tuple[str, str | None]:
    """(mode, model) of a drive preset's eval emotion entry: ``act`` or ``act-sa-level``
    (the mode, then the emotion model, as `oih drive eval` names its default folder)."""
    from sumo_nets.config import EMOTION_MODELS, EMOTION_MODES

    mode, dash, model = entry.partition("-")
    if mode not in EMOTION_MODES or (dash and (model not in EMOTION_MODELS or mode == "off")):
        raise PresetError(f"{where}: unknown eval emotion {entry!r}: a mode "
                          f"({', '.join(EMOTION_MODES)}), optionally '-' and an emotion model "
                          f"({', '.join(EMOTION_MODELS)}) after a mode other than off")
    return mode, model or None


def load_preset(name_or_path: str, scale: str = "mini") -> Preset:
    """Read, check and resolve a preset at `scale` (its `scales.<scale>` merged in)."""
    if scale not in SCALES:
        raise PresetError(f"unknown scale {scale!r}; valid choices: {', '.join(SCALES)}")
    name, where, data = _read(name_or_path)
    _unknown(where, data, TOP_KEYS)
    world = data.get("world")
    if world not in WORLDS:
        raise PresetError(f"{where}: key 'world' must be one of {', '.join(WORLDS)}, "
                          f"got {world!r}")
    if "grid" not in data:
        raise PresetError(f"{where}: key 'grid' is missing")
    _check_layer(where, world, data, "")
    grids = _grids(where, world, data["grid"], "grid")
    layer = {k: copy.deepcopy(v) for k, v in data.items() if k not in ("grid", "scales")}
    scales = data.get("scales") or {}
    if not isinstance(scales, dict):
        raise PresetError(f"{where}: 'scales' must be a mapping of scale: overrides")
    _unknown(where, scales, SCALES, "scales.")
    if scales and scale not in scales:
        raise PresetError(f"{where}: has no scale {scale!r} (it has {', '.join(scales)})")
    over = scales.get(scale) or {}
    if not isinstance(over, dict):
        raise PresetError(f"{where}: 'scales.{scale}' must be a mapping")
    _unknown(where, over, SCALE_KEYS, f"scales.{scale}.")
    _check_layer(where, world, over, f"scales.{scale}.")
    if isinstance(over.get("grid"), list):  # a list of blocks replaces the grid
        if not over["grid"]:
            raise PresetError(f"{where}: 'scales.{scale}.grid' is an empty list")
        grids = _grids(where, world, over["grid"], f"scales.{scale}.grid")
    elif "grid" in over:  # a mapping replaces axes of every block (e.g. fewer seeds)
        (patch,) = _grids(where, world, over["grid"], f"scales.{scale}.grid")
        grids = [{**g, **patch} for g in grids]
    for key in ("train", "eval", "value_error_options"):
        layer[key] = {**(layer.get(key) or {}), **(over.get(key) or {})}
    for key, value in over.items():
        if key not in ("grid", "train", "eval", "value_error_options"):
            layer[key] = value
    for i, g in enumerate(grids):
        missing = [a for a in REQUIRED_AXES[world] if a not in g]
        if missing:
            raise PresetError(f"{where}: grid{'' if len(grids) == 1 else f'[{i}]'} lacks "
                              f"axis {missing[0]!r}")
        if world != "drive-rollout" and "budget" not in g and layer.get("budget") is None:
            raise PresetError(f"{where}: key 'budget' is missing (at scale {scale})")
    for entry in layer.get("emotion") or []:
        eval_emotion(entry, where)
    # a preset without scales is the same at every --scale: "any", so a rerun with another
    # --scale is the same sweep
    return Preset(name=name, source=where, world=world, scale=scale if scales else "any",
                  grids=grids,
                  description=str(layer.get("description") or ""),
                  thesis=layer.get("thesis"), budget=layer.get("budget"),
                  emotion=list(layer.get("emotion") or ["off"]),
                  split=list(layer.get("split") or ["test"]),
                  value_error=layer.get("value_error"),
                  value_error_methods=layer.get("value_error_methods"),
                  value_error_options=layer.get("value_error_options") or {},
                  train=layer.get("train") or {}, eval=layer.get("eval") or {})
