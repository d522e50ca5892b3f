"""The thesis' orderings as tests: Welch one-sided p-values, Holm's correction by hand,
degradations paired by training run, and the verdict lines on synthetic per-seed values."""

from __future__ import annotations

import pandas as pd
import pytest
from scipy import stats

from reports.claims import Claim, check_claims, holm, thesis_claims, verdict_lines
from reports.runs import TABLE_SETTINGS


def frame(values: dict[tuple[str, str], list[float]], metric: str = "success_rate",
          horizon: str = "100") -> pd.DataFrame:
    """Per-run rows: (method, emotion) -> per-seed values of `metric` (source = seed k)."""
    rows = []
    for (method, emotion), vals in values.items():
        for k, v in enumerate(vals):
            row = {"method": method, "emotion": emotion, "scenario": "t-intersection",
                   "source": f"/train/{method}-s{k}", metric: v}
            row.update({s: "-" for s in TABLE_SETTINGS})
            row["horizon"] = horizon
            rows.append(row)
    return pd.DataFrame(rows)


def test_holm_by_hand():
    # sorted 0.01, 0.02, 0.04, 0.30 times 4, 3, 2, 1 = 0.04, 0.06, 0.08, 0.30 (monotone)
    assert holm([0.04, 0.01, 0.30, 0.02]) == pytest.approx([0.08, 0.04, 0.30, 0.06])
    # step-down keeps the adjusted values non-decreasing: 3 * 0.01 = 0.03 < 2 * 0.02 = 0.04,
    # and 1 * 0.021 = 0.021 is raised to 0.04; capped at 1
    assert holm([0.01, 0.02, 0.021]) == pytest.approx([0.03, 0.04, 0.04])
    assert holm([0.9, 0.8]) == pytest.approx([1.0, 1.0])
    assert holm([]) == []


ENTRY = {"source": "synthetic", "match": {"scenario": "t-intersection", "emotion": "off"},
         "claims": [{"metric": "success_rate", "a": "nepo", "direction": "greater", "b": "ippo"},
                    {"metric": "success_rate", "a": "nepo", "direction": "greater",
                     "b": "copo"}]}
NEPO, IPPO, COPO = [0.60, 0.62, 0.58, 0.61, 0.59], [0.40, 0.42, 0.39, 0.41, 0.43], \
    [0.70, 0.72, 0.69, 0.71, 0.73]


def test_one_claim_holds_one_does_not():
    f = frame({("nepo", "off"): NEPO, ("ippo", "off"): IPPO, ("copo", "off"): COPO,
               ("nepo", "obs"): [0.0] * 5})  # another emotion: not part of a level claim
    holds, fails = check_claims(f, ENTRY)
    p1 = stats.ttest_ind(NEPO, IPPO, equal_var=False, alternative="greater").pvalue
    p2 = stats.ttest_ind(NEPO, COPO, equal_var=False, alternative="greater").pvalue
    assert holds.p == pytest.approx(p1) and fails.p == pytest.approx(p2)
    assert p1 < 1e-5 and p2 > 0.99
    assert holds.p_holm == pytest.approx(2 * p1) and fails.p_holm == pytest.approx(p2)
    assert (holds.status, fails.status) == ("holds", "does not hold")
    assert holds.a == NEPO and len(holds.b) == 5


def test_missing_runs_are_not_tested_and_leave_the_family():
    f = frame({("nepo", "off"): NEPO, ("ippo", "off"): IPPO, ("copo", "off"): [0.7]})
    holds, missing = check_claims(f, ENTRY)
    assert missing.status == "not tested" and "copo has 1 (of nepo 5, of copo 1)" in missing.why_not
    p1 = stats.ttest_ind(NEPO, IPPO, equal_var=False, alternative="greater").pvalue
    assert holds.p_holm == pytest.approx(p1)  # a family of one: no correction


def test_each_env_setting_is_its_own_test():
    f = pd.concat([frame({("nepo", "off"): NEPO, ("ippo", "off"): IPPO}),
                   frame({("nepo", "off"): IPPO, ("ippo", "off"): NEPO}, horizon="1000")])
    verdicts = check_claims(f, {**ENTRY, "claims": ENTRY["claims"][:1]})
    assert [(v.where["horizon"], v.status) for v in verdicts] == [("100", "holds"),
                                                                  ("1000", "does not hold")]
    lines = verdict_lines("t", f, {"t": {**ENTRY, "claims": ENTRY["claims"][:1]}})
    assert "[horizon 100]: holds" in lines[1] and "[horizon 1000]: does not hold" in lines[2]
    assert "Holm-corrected over the 2 tested" in lines[0]


@pytest.mark.parametrize("setting", TABLE_SETTINGS)
def test_every_env_setting_that_varies_is_named_in_the_verdicts(setting):
    a = frame({("nepo", "off"): NEPO, ("ippo", "off"): IPPO})
    b = frame({("nepo", "off"): IPPO, ("ippo", "off"): NEPO})
    a[setting], b[setting] = "x", "y"
    lines = verdict_lines("t", pd.concat([a, b]), {"t": {**ENTRY, "claims": ENTRY["claims"][:1]}})
    assert " x]: holds" in lines[1] and " y]: does not hold" in lines[2]


def test_degradation_pairs_each_training_run_with_its_own_eval_off():
    # safety rises under obs noise by 0.05 for nepo, 0.30 for ippo (+ small per-seed jitter)
    jitter = [0.00, 0.01, -0.01, 0.02]
    off = [0.1, 0.2, 0.3, 0.4]
    f = frame({("nepo", "off"): off, ("ippo", "off"): off,
               ("nepo", "obs"): [o + 0.05 + j for o, j in zip(off, jitter, strict=True)],
               ("ippo", "obs"): [o + 0.30 - j for o, j in zip(off, jitter, strict=True)]},
              metric="safety")
    claim = {"metric": "safety", "a": "nepo", "direction": "less", "b": "ippo",
             "degradation": "obs"}
    (v,) = check_claims(f, {"source": "s", "match": {}, "claims": [claim]})
    assert v.a == pytest.approx([0.05 + j for j in jitter])
    assert v.b == pytest.approx([0.30 - j for j in jitter])
    assert v.status == "holds"
    # without the evals at emotion off there is no change to test
    (v,) = check_claims(f[f["emotion"] == "obs"], {"source": "s", "claims": [claim]})
    assert v.status == "not tested" and "emotion off and obs" in v.why_not


def test_each_emotion_model_pairs_with_the_same_evals_at_emotion_off():
    # emotion off records no model ("-"); each model's noisy evals are their own test
    off = [0.1, 0.2, 0.3, 0.4]
    jitter = [0.00, 0.01, -0.01, 0.02]
    f = frame({("nepo", "off"): off, ("ippo", "off"): off}, metric="safety")
    for model, (rise_a, rise_b) in {"stall": (0.05, 0.30), "peak-drop": (0.30, 0.05)}.items():
        noisy = frame({("nepo", "obs"): [o + rise_a + j for o, j in zip(off, jitter, strict=True)],
                       ("ippo", "obs"): [o + rise_b - j for o, j in zip(off, jitter, strict=True)]},
                      metric="safety")
        noisy["emotion_model"] = model
        f = pd.concat([f, noisy])
    claim = {"metric": "safety", "a": "nepo", "direction": "less", "b": "ippo",
             "degradation": "obs"}
    verdicts = check_claims(f, {"source": "s", "match": {}, "claims": [claim]})
    by_model = {v.where["emotion_model"]: v for v in verdicts}
    assert set(by_model) == {"stall", "peak-drop"}
    assert by_model["stall"].a == pytest.approx([0.05 + j for j in jitter])
    assert by_model["peak-drop"].b == pytest.approx([0.05 - j for j in jitter])
    assert (by_model["stall"].status, by_model["peak-drop"].status) == ("holds",
                                                                         "does not hold")
    lines = verdict_lines("t", f, {"t": {"source": "s", "match": {}, "claims": [claim]}})
    assert any("[emotion model stall]: holds" in line for line in lines)
    assert any("[emotion model peak-drop]: does not hold" in line for line in lines)


def test_shipped_claims_are_well_formed():
    data = thesis_claims()
    assert set(data) == {"table-4-1", "table-5-1", "table-5-3", "table-6-1", "table-6-2",
                         "table-6-3"}
    assert len(data["table-6-1"]["claims"]) == 6
    from algos.nav.model import METHODS

    for table in ("table-4-1", "table-5-1", "table-5-3"):  # a misspelt method tests nothing
        named = {m for raw in data[table]["claims"] for m in (raw["a"], raw["b"])}
        assert named <= set(METHODS), named - set(METHODS)
    for entry in data.values():
        for raw in entry["claims"]:
            claim = Claim(**raw)
            assert claim.direction in ("less", "greater") and claim.text()
    assert list(holm([0.5])) == [0.5]  # one claim: nothing to correct for


def test_seeds_equal_up_to_rounding_are_no_spread():
    # 0.1 * 7 and 0.7 differ in the last bit; Welch's test would call that certain
    f = frame({("nepo", "off"): [0.7, 0.1 * 7, 0.7], ("ippo", "off"): [0.3, 0.1 * 3, 0.3],
               ("copo", "off"): NEPO})
    same, _ = check_claims(f, ENTRY)
    assert same.status == "not tested" and "no spread" in same.why_not
