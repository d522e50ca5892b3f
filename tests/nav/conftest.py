"""The nav tests' shared world: `world`, a tiny encoder, an offline cache of one train, val
and test bathroom (1, 21, 26) at 32 px and a small prior, built once per session (about
15 s) for the training, resume and evaluation tests of several files."""

import pytest

RES = 32


@pytest.fixture(scope="session")
def world(tmp_path_factory):
    """A tiny encoder, a cache of one train, val and test bathroom and a small prior."""
    from navsim.cache import build, settings_for
    from navsim.perception import PerceptionConfig, train_encoder
    from navsim.prior import PriorConfig, build_prior

    root = tmp_path_factory.mktemp("navworld")
    enc = root / "encoder.pt"
    train_encoder(PerceptionConfig(views_per_scene=16, val_views_per_scene=4, epochs=1,
                                   rooms=("bathroom",), train_scenes=(1,), val_scenes=(21,)),
                  enc)
    cache = root / "cache"
    build(cache, settings_for(RES, str(enc)),
          [("bathroom", 1), ("bathroom", 21), ("bathroom", 26)], images=False,
          encoder_path=str(enc), workers=1)
    prior = root / "prior.npz"
    build_prior(PriorConfig(views_per_scene=6, train_scenes=(1,)), prior)
    return {"cache": str(cache), "prior": str(prior)}
