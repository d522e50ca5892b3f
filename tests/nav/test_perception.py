"""The perception encoder, cached features and the co-location prior."""

import numpy as np
import pytest

from navsim.cache import CachedViews, CacheError, CacheSettings, build
from navsim.env import ObjectNavEnv
from navsim.perception import (
    OBJECTS,
    Encoder,
    PerceptionConfig,
    average_precision,
    encode_images,
    encoder_fingerprint,
    load_encoder,
    train_encoder,
)
from navsim.prior import PriorConfig, adjacency, build_prior, cooccurrence


def test_average_precision():
    scores = np.array([[0.9, 0.1], [0.8, 0.2], [0.1, 0.3]])
    labels = np.array([[1, 0], [0, 0], [1, 0]])
    ap = average_precision(scores, labels)
    assert ap[0] == pytest.approx((1 + 2 / 3) / 2) and np.isnan(ap[1])


@pytest.fixture(scope="module")
def encoder_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("enc") / "encoder.pt"
    cfg = PerceptionConfig(views_per_scene=16, val_views_per_scene=8, epochs=1,
                           rooms=("bathroom",), train_scenes=(1, 2), val_scenes=(21,))
    result = train_encoder(cfg, path)
    assert 0.0 <= result["val_map"] <= 1.0 and result["train_views"] == 32
    return path


def test_encoder_features_are_frozen_512d(encoder_file):
    model = load_encoder(encoder_file)
    assert all(not p.requires_grad for p in model.parameters())
    rgb = np.random.default_rng(0).integers(0, 255, (5, 96, 96, 3), dtype=np.uint8)
    f = encode_images(model, rgb)
    assert f.shape == (5, 512) and f.dtype == np.float32
    assert np.allclose(f, encode_images(model, rgb))
    with pytest.raises(ValueError, match="training scenes"):
        train_encoder(PerceptionConfig(train_scenes=(1, 22)), encoder_file.parent / "x.pt")
    with pytest.raises(ValueError, match="missing or corrupt"):
        load_encoder(encoder_file.parent / "none.pt")


def test_cache_with_features_and_encoder_change_is_refused(encoder_file, tmp_path):
    enc = str(encoder_file)
    settings = CacheSettings(32, encoder=encoder_fingerprint(enc))
    build(tmp_path, settings, [("bathroom", 21)], images=True, encoder_path=enc, workers=1)
    env = ObjectNavEnv(split="val", rooms="bathroom", scenes=(21,), resolution=32, cached=True,
                       cache_dir=str(tmp_path))
    obs, _ = env.reset(seed=0)
    assert obs["features"].shape == (512,) and obs["features"].dtype == np.float32
    assert env.observation_space.contains(obs)
    live = encode_images(load_encoder(enc), obs["rgb"][None])[0]
    assert np.allclose(obs["features"], live, rtol=1e-2, atol=1e-2)  # stored as float16
    other = Encoder()
    import torch

    torch.save({"state_dict": other.state_dict(), "meta": {"labels": list(OBJECTS)}},
               encoder_file)  # the encoder file changes after the build
    with pytest.raises(CacheError, match="changed"):
        CachedViews(32, tmp_path)


def test_prior_counts_and_channels(tmp_path):
    labels = np.zeros((8, 4), np.uint8)
    labels[:4, [0, 1]] = 1  # 0 and 1 together in 4 kitchen views
    labels[4:6, [2, 3]] = 1  # 2 and 3 together in only 2 bathroom views
    rooms = np.array([0, 0, 0, 0, 3, 3, 3, 3])
    A = adjacency(cooccurrence(labels, rooms), 3)
    assert A.shape == (4, 4, 5)
    assert A[0, 1, 0] == A[1, 0, 0] == 1 and A[2, 3, 3] == 0 and A[0, 0, 0] == 0
    assert (A[:, :, 4] == np.eye(4)).all()
    result = build_prior(PriorConfig(views_per_scene=12, train_scenes=(1, 2)), tmp_path / "p.npz")
    with np.load(tmp_path / "p.npz") as data:
        A = data["adjacency"]
        assert A.shape == (len(OBJECTS), len(OBJECTS), 5)
        assert (A == A.transpose(1, 0, 2)).all()
        toilet = list(data["categories"]).index("toilet")
        assert A[toilet, :, 0].sum() == 0  # no toilets in kitchens
    assert (tmp_path / "p.png").is_file() and result["views"] == 4 * 2 * 12
    with pytest.raises(ValueError, match="training scenes"):
        build_prior(PriorConfig(train_scenes=(25,)), tmp_path / "q.npz")
