"""`oih nav prepare`: encoder, prior and the caches of every split from one command."""

import json

import numpy as np

from navsim.cache import CachedViews, feature_bytes
from navsim.encoder import FEATURE_SHAPE
from navsim.generator import generate_scene

SCENES = {"train": 1, "val": 21, "test": 26}


def test_prepare_builds_everything_and_refuses_to_overwrite(oih, tmp_path):
    cache, enc, prior = tmp_path / "cache", tmp_path / "enc.pt", tmp_path / "prior.npz"
    args = ["nav", "prepare", "--rooms", "bathroom", "--train-scenes", "1", "--val-scenes",
            "21", "--test-scenes", "26", "--views-per-scene", "8", "--epochs", "1",
            "--prior-views", "3", "--resolution", "32", "--workers", "2",
            "--cache-dir", cache, "--encoder-out", enc, "--prior-out", prior]
    res = oih(*args)
    assert res.returncode == 0, res.stderr
    assert enc.is_file() and prior.is_file() and prior.with_suffix(".png").is_file()
    man = json.loads((cache / "manifest.json").read_text())
    assert sorted(man["scenes"]) == [f"bathroom_{i:02d}" for i in sorted(SCENES.values())]
    states = sum(generate_scene("bathroom", i).grid().n_states for i in SCENES.values())
    gb = feature_bytes(states, FEATURE_SHAPE) / 1e9
    assert f"3 scenes, {states} states, {FEATURE_SHAPE} float16 maps = {gb:.2f} GB" in res.stdout
    assert "stages on 2 processes: views" in res.stdout and "held-out mAP" in res.stdout
    views = CachedViews(32, cache, features="map")
    views.load("bathroom", 26)
    n26 = generate_scene("bathroom", 26).grid().n_states
    assert views.scene_features().shape == (n26, *FEATURE_SHAPE)
    with np.load(prior) as data:
        assert data["adjacency"].shape[2] == 5
    again = oih(*args)
    assert again.returncode == 2 and "a cache exists" in again.stderr
    assert len(again.stderr.strip().splitlines()) == 1


def test_the_commands_train_the_encoder_the_config_describes():
    """`oih nav perception train` and `oih nav prepare` default to PerceptionConfig's views
    and epochs (the documented figures are of that configuration); the CLI keeps its own
    copy of the numbers so that `oih --help` does not import torch."""
    import inspect

    from cli import nav
    from navsim.perception import PerceptionConfig

    for command in (nav.perception_train, nav.prepare):
        params = inspect.signature(command).parameters
        for name in ("views_per_scene", "epochs"):
            assert params[name].default.default == getattr(PerceptionConfig, name), (
                command.__name__, name)
    held_out = inspect.signature(nav.perception_train).parameters["val_views_per_scene"]
    assert held_out.default.default == PerceptionConfig.val_views_per_scene


def test_nav_train_defaults_are_the_configs():
    """`oih nav train` runs what NavTrainConfig and A3CParams describe (the documented
    protocol) unless told otherwise: every option that names a config field defaults to it."""
    import dataclasses
    import inspect

    from algos.nav.config import A3CParams, NavTrainConfig
    from cli import nav

    params = inspect.signature(nav.train).parameters
    fields = {f.name: f.default for f in dataclasses.fields(NavTrainConfig)
              if f.default is not dataclasses.MISSING}
    fields["dropout"] = A3CParams.dropout
    shared = [name for name in params if name in fields and name not in ("rooms", "scenes",
                                                                        "targets", "budget")]
    assert {"envs", "rollout", "algorithm", "ppo_epochs", "ppo_clip", "dropout", "lr"} <= \
        set(shared)
    for name in shared:
        assert params[name].default.default == fields[name], name
