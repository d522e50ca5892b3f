"""The perception encoder, its training, cached feature maps and the co-location prior."""

import json

import numpy as np
import pytest
import torch

from navsim.cache import (
    CachedViews,
    CacheError,
    build,
    feature_bytes,
    pooled_vector,
    settings_for,
)
from navsim.catalog import CATEGORY_INDEX, ROOM_TYPES, SCENES_PER_ROOM
from navsim.encoder import FEATURE_SHAPE, INPUT, Encoder, prep
from navsim.env import ObjectNavEnv
from navsim.generator import generate_scene
from navsim.labels import N_CATEGORIES
from navsim.perception import (
    PerceptionConfig,
    ViewSet,
    average_precision,
    encode_images,
    evaluate,
    fit,
    load_encoder,
    predict,
    train_encoder,
)
from navsim.prior import PriorConfig, adjacency, build_prior, cooccurrence

pytestmark = pytest.mark.usefixtures("one_thread")


def test_average_precision_by_hand():
    scores = np.array([[0.9, 0.1, 0.1], [0.8, 0.2, 0.9], [0.1, 0.3, 0.8], [0.0, 0.0, 0.7]])
    labels = np.array([[1, 0, 1], [0, 0, 0], [1, 0, 0], [0, 0, 0]])
    ap = average_precision(scores, labels)
    # column 0: positives ranked 1st and 3rd -> (1/1 + 2/3) / 2
    assert ap[0] == pytest.approx((1 + 2 / 3) / 2)
    assert np.isnan(ap[1])  # no positive: no AP (left out of the mean)
    # column 2: the only positive ranked last of four -> 1/4
    assert ap[2] == pytest.approx(0.25)
    # ties keep the order of the samples
    assert average_precision(np.zeros((2, 1)), np.array([[0], [1]]))[0] == pytest.approx(0.5)


def _synthetic_views(n: int, seed: int) -> ViewSet:
    """Grey noise with one 20 px square per view, fully inside a random cell of the 4 x 4
    grid: red squares are "apple", blue ones "book"; the labels say which cell."""
    rng = np.random.default_rng(seed)
    rgb = rng.integers(90, 170, (n, 128, 128, 3)).astype(np.uint8)
    counts = np.zeros((n, N_CATEGORIES, 4, 4), np.uint16)
    visible = np.zeros((n, N_CATEGORIES), np.uint8)
    for k in range(n):
        cat = ("apple", "book")[k % 2]
        i, j = rng.integers(4, size=2)
        y, x = 32 * i + rng.integers(1, 12), 32 * j + rng.integers(1, 12)  # margins alike
        rgb[k, y:y + 20, x:x + 20] = (220, 30, 30) if cat == "apple" else (30, 30, 220)
        counts[k, CATEGORY_INDEX[cat], i, j] = 400
        visible[k, CATEGORY_INDEX[cat]] = 1
    return ViewSet(rgb=rgb, counts=counts,
                   distance=np.full((n, N_CATEGORIES, 4, 4), np.inf, np.float16),
                   depth=np.full((n, 4, 4), 2.0, np.float16), visible=visible,
                   rooms=np.zeros(n, np.int8), scenes=np.zeros(n, np.int16))


def test_encoder_learns_where_in_the_map_a_category_is():
    """Cell labels and the map must agree on which cell is which, in the mirrored views of
    the augmentation too. A convolutional map cannot learn a label that sits far from its
    object (a transposed or unmirrored label), so such a defect shows as probabilities
    near 0.5 at the labelled cells (measured: 0.44 with rows mirrored instead of columns,
    0.90 without the defect), while the ranking of cells can stay perfect."""
    cfg = PerceptionConfig(epochs=6, batch=32, lr=3e-3, threads=1)
    model, stats = fit(_synthetic_views(256, 0), cfg)
    assert stats[-1]["presence"] < stats[0]["presence"]
    held_out = _synthetic_views(64, 1)
    res = evaluate(model, held_out, 128)
    assert res["cell_map"] > 0.9, res["cell_map"]
    assert res["ap"]["apple"] > 0.95 and res["ap"]["book"] > 0.95
    labelled = held_out.counts > 0
    p = 1 / (1 + np.exp(-predict(model, held_out.rgb)["presence"]))
    assert p[labelled].mean() > 0.75 and p[~labelled].mean() < 0.01, p[labelled].mean()


@pytest.fixture(scope="module")
def encoder_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("enc") / "encoder.pt"
    cfg = PerceptionConfig(views_per_scene=16, val_views_per_scene=8, epochs=1, workers=1,
                           rooms=("bathroom",), train_scenes=(1, 2), val_scenes=(21,))
    result = train_encoder(cfg, path)
    assert result["train_views"] == 32 and result["val_views"] == 8
    assert result["feature_shape"] == list(FEATURE_SHAPE)
    return path


def test_encoder_maps_are_frozen_and_deterministic(encoder_file, tmp_path):
    model = load_encoder(encoder_file)
    assert all(not p.requires_grad for p in model.parameters())
    rgb = np.random.default_rng(0).integers(0, 255, (5, 96, 96, 3), dtype=np.uint8)
    f = encode_images(model, rgb)
    assert f.shape == (5, *FEATURE_SHAPE) and f.dtype == np.float32
    assert np.array_equal(f, encode_images(model, rgb))
    # batch-independent up to float rounding: oneDNN may pick another convolution kernel
    # for a batch of 1 than of 5 (one entry of 2,048 differed in its last bit on one CPU)
    np.testing.assert_allclose(f[2:3], encode_images(model, rgb[2:3]), rtol=1e-6, atol=1e-8)
    with pytest.raises(ValueError, match="training scenes"):
        train_encoder(PerceptionConfig(train_scenes=(1, 22)), tmp_path / "x.pt")
    with pytest.raises(ValueError, match="missing or corrupt"):
        load_encoder(tmp_path / "none.pt")
    old = tmp_path / "old.pt"  # an encoder of the pooled-vector days has no feature shape
    torch.save({"state_dict": {}, "meta": {"labels": []}}, old)
    with pytest.raises(ValueError, match="before the feature map"):
        load_encoder(old)


def test_views_are_normalised_by_the_formula_in_channels_last_order():
    # every byte value in every channel, at odd positions; the mirrored view is not contiguous
    values = np.arange(INPUT * INPUT * 3 * 2) * 7 % 256
    rgb = values.astype(np.uint8).reshape(2, INPUT, INPUT, 3)
    for views in (rgb, rgb[:, :, ::-1]):
        x = prep(views)
        assert x.shape == (2, 3, INPUT, INPUT) and x.dtype == torch.float32
        assert x.is_contiguous(memory_format=torch.channels_last)
        want = (views.transpose(0, 3, 1, 2).astype(np.float64) / 255 - 0.5) / 0.25
        assert np.abs(x.numpy() - want).max() < 1e-6
        # the byte table and the float path (a tensor, or another size) give the same numbers
        assert torch.equal(x, prep(torch.from_numpy(np.ascontiguousarray(views))))
    small = prep(rgb[:, ::2, ::2])
    assert small.shape == (2, 3, INPUT, INPUT)
    assert small.is_contiguous(memory_format=torch.channels_last)


def test_pooled_vector_by_hand():
    m = np.arange(2 * 4 * 4, dtype=np.float32).reshape(2, 4, 4)
    v = pooled_vector(m)
    # channel 0: quadrant means of [[0..3], [4..7], ...] in row-major quadrant order
    assert v[:4].tolist() == [2.5, 4.5, 10.5, 12.5]
    assert v[4:].tolist() == [18.5, 20.5, 26.5, 28.5]
    assert pooled_vector(np.stack([m, m + 1])).shape == (2, 8)


def test_the_cache_of_all_120_scenes_fits_4_gb():
    states = sum(generate_scene(r, i).grid().n_states for r in ROOM_TYPES
                 for i in range(1, SCENES_PER_ROOM + 1))
    size = feature_bytes(states, FEATURE_SHAPE)
    assert size == states * int(np.prod(FEATURE_SHAPE)) * 2
    assert size <= 4e9, f"{size / 1e9:.2f} GB"


def test_cache_holds_the_maps_and_refuses_a_changed_encoder(encoder_file, tmp_path):
    enc = str(encoder_file)
    settings = settings_for(32, enc)
    assert settings.feature_shape == FEATURE_SHAPE
    man = build(tmp_path, settings, [("bathroom", 21)], images=True, encoder_path=enc,
                workers=1)
    n = man["scenes"]["bathroom_21"]["n_states"]
    stored = np.load(tmp_path / "scenes" / "bathroom_21" / "features.npy", mmap_mode="r")
    assert stored.dtype == np.float16 and stored.nbytes == feature_bytes(n, FEATURE_SHAPE)
    kw = dict(split="val", rooms="bathroom", scenes=(21,), resolution=32, cached=True,
              cache_dir=str(tmp_path))
    env = ObjectNavEnv(features="map", **kw)
    obs, _ = env.reset(seed=0)
    assert obs["features"].shape == FEATURE_SHAPE == env.observation_space["features"].shape
    assert env.observation_space.contains(obs)
    live = encode_images(load_encoder(enc), obs["rgb"][None])[0]
    assert np.allclose(obs["features"], live, rtol=1e-2, atol=1e-2)  # stored as float16
    pooled = ObjectNavEnv(features="pooled", **kw)
    obs2, _ = pooled.reset(seed=0)
    assert obs2["features"].shape == (512,) == pooled.observation_space["features"].shape
    assert np.allclose(obs2["features"], pooled_vector(obs["features"]))
    with pytest.raises(ValueError, match="unknown features"):
        ObjectNavEnv(features="vector", **kw)
    other = Encoder()
    blob = torch.load(enc, weights_only=False)
    torch.save({"state_dict": other.state_dict(), "meta": blob["meta"]}, encoder_file)
    with pytest.raises(CacheError, match="changed"):
        CachedViews(32, tmp_path)
    torch.save(blob, encoder_file)  # restored for the other tests


def test_a_cache_from_before_the_feature_map_is_refused(encoder_file, tmp_path):
    enc = str(encoder_file)
    settings = settings_for(32, enc)
    build(tmp_path, settings, [("bathroom", 21)], images=False, encoder_path=enc, workers=1)
    man = json.loads((tmp_path / "manifest.json").read_text())
    man["settings"]["format"] = 1
    del man["settings"]["feature_shape"]  # what format-1 caches recorded
    (tmp_path / "manifest.json").write_text(json.dumps(man))
    with pytest.raises(CacheError, match=r"other settings \(.*format 1 \(cache\) vs 2"):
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
    from navsim.perception import OBJECTS

    with np.load(tmp_path / "p.npz") as data:
        A = data["adjacency"]
        assert A.shape == (len(OBJECTS), len(OBJECTS), 5)
        assert (A == A.transpose(1, 0, 2)).all()
        toilet = list(data["categories"]).index("toilet")
        assert A[toilet, :, 0].sum() == 0  # no toilets in kitchens
    assert (tmp_path / "p.png").is_file() and result["views"] == 4 * 2 * 12
    with pytest.raises(ValueError, match="training scenes"):
        build_prior(PriorConfig(train_scenes=(25,)), tmp_path / "q.npz")


def test_prior_picture_shows_each_room_channel_of_the_seen_objects(tmp_path, monkeypatch):
    from matplotlib.figure import Figure

    from navsim.prior import draw_prior

    A = np.zeros((5, 5, 5), np.uint8)
    A[0, 1, 0] = A[1, 0, 0] = 1  # kitchen: 0 - 1
    A[1, 3, 3] = A[3, 1, 3] = A[0, 3, 3] = A[3, 0, 3] = 1  # bathroom: 1 - 3, 0 - 3
    A[:, :, 4] = np.eye(5)  # identity: object 2 and 4 are never seen with another
    drawn = []
    real_savefig = Figure.savefig
    monkeypatch.setattr(Figure, "savefig",
                        lambda fig, *a, **k: (drawn.append(fig), real_savefig(fig, *a, **k)))
    draw_prior(A, ["a", "b", "c_c", "d", "e"], tmp_path / "p.png")
    axes = drawn[0].axes
    assert len(axes) == 4
    seen = [0, 1, 3]
    for c, ax in enumerate(axes):
        (img,) = ax.get_images()
        np.testing.assert_array_equal(img.get_array(), A[np.ix_(seen, seen, [c])][:, :, 0])
    assert [ax.get_title().split(": ")[1] for ax in axes] == ["1 edges", "0 edges", "0 edges",
                                                              "2 edges"]
    assert [t.get_text() for t in axes[0].get_xticklabels()] == ["a", "b", "d"]
