"""The success probe: AUC by hand, the logistic fit on constructed separable and
inseparable cases, and the probe's data assembly on the tiny cached world."""

import numpy as np
import pytest
import torch

from navsim.cache import CachedViews, build, settings_for
from navsim.catalog import TARGETS
from navsim.probe import ProbeConfig, auc, fit_logistic, run_probe

pytestmark = pytest.mark.usefixtures("one_thread")
RES = 32  # the tiny world's cache resolution (tests/nav/conftest.py)


def test_auc_by_hand():
    # pairs (positive, negative): 0.35 > 0.1 yes, 0.35 > 0.4 no, 0.8 > both: 3 of 4
    assert auc(np.array([0.1, 0.4, 0.35, 0.8]), np.array([0, 0, 1, 1])) == 0.75
    assert auc(np.array([0.5, 0.5, 0.5]), np.array([1, 0, 0])) == 0.5  # ties count half
    assert auc(np.array([3.0, 2.0, 1.0]), np.array([0, 1, 1])) == 0.0
    assert np.isnan(auc(np.array([1.0, 2.0]), np.array([1, 1])))


def _data(n, seed, separable, positive_rate=0.05, dim=20):
    g = torch.Generator().manual_seed(seed)
    x = torch.randn(n, dim, generator=g)
    if separable:  # the rare class lies beyond a threshold on one hidden direction
        direction = torch.linspace(-1, 1, dim)
        s = x @ direction
        y = (s > torch.quantile(s, 1 - positive_rate)).float()
    else:
        y = (torch.rand(n, generator=g) < positive_rate).float()
    return x, y


def test_logistic_probe_generalises_on_a_separable_case_only():
    x, y = _data(4000, 0, separable=True)
    w, b = fit_logistic(x, y, l2=1e-3)
    xv, yv = _data(4000, 1, separable=True)
    assert auc((xv @ w + b).numpy(), yv.numpy()) > 0.99
    # labels that do not depend on the features: fitted on training data, chance on new data
    x, y = _data(4000, 2, separable=False)
    w, b = fit_logistic(x, y, l2=1e-3)
    assert auc((x @ w + b).numpy(), y.numpy()) > 0.55  # some memorising
    xv, yv = _data(20000, 3, separable=False)
    assert abs(auc((xv @ w + b).numpy(), yv.numpy()) - 0.5) < 0.03


def test_probe_assembles_the_success_labels_of_the_cache(world):
    res = run_probe(ProbeConfig(rooms=("bathroom",), resolution=RES, cache_dir=world["cache"],
                                train_scenes=(1,), val_scenes=(21,)))
    rows = {r["target"]: r for r in res["rows"]}
    assert set(rows) == set(TARGETS["bathroom"])
    views = CachedViews(RES, world["cache"], features="map")
    for split, index in (("train", 1), ("val", 21)):
        views.load("bathroom", index)
        n = len(views.scene_features())
        for t in TARGETS["bathroom"]:
            assert rows[t][f"{split}_states"] == n
            assert rows[t][f"{split}_positive"] == pytest.approx(
                len(views.success_states(t, 1)) / n)
    assert res["feature_shape"] == list(views.feature_map_shape)
    with pytest.raises(ValueError, match="only be fitted on training scenes"):
        run_probe(ProbeConfig(rooms=("bathroom",), train_scenes=(21,)))


def test_cli_probe_refuses_a_cache_without_features(oih, tmp_path):
    build(tmp_path, settings_for(24, None), [("bathroom", 1)], images=True, encoder_path=None,
          workers=1)
    res = oih("nav", "perception", "probe", "--rooms", "bathroom", "--resolution", "24",
              "--cache-dir", str(tmp_path))
    assert res.returncode == 2 and "holds no encoder features" in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1
