"""Whether the orderings the thesis claims in its tables hold in our runs.

- `thesis_claims`, `Claim`: the claims as data (reports/data/thesis_claims.yaml): per
  table, method A's metric less or greater than method B's, as a level or as the change
  under emotion noise (table 6.3's "degrades less"). A table's `context` names the
  columns its two sides must share (default: the driving scenario, env settings and
  training settings; the navigation tables: split, setup, start rule, room types and the
  training and evaluation settings that differ, `reports.nav_settings`).
- `holm`: Holm's step-down adjusted p-values.
- `value_error_frame`, `value_error_lines`: figure 4.3's ordering (GVE's value error below
  its baseline's: A3C's, and SAVN's for SAVN+GVE) on one number per run, printed by `oih
  report value-error`. The steps averaged are those every run given reached, so the runs
  passed together set each pair's window.
- `check_claims`, `Verdict`, `verdict_lines`: each claim tested on per-seed values (one
  value per evaluation run: `reports.drive_tables.drive_runs_frame`,
  `reports.nav_tables.nav_runs_frame`), the lines printed under `oih report table`'s
  tables.

A claim is tested with Welch's t-test (unequal variances), one-sided in the claimed
direction, on the two methods' per-seed values; both sides must share the scenario, the
env settings and the training settings (`reports.drive_tables.run_keys`), so a table with
several settings tests each claim once per setting. A method whose runs differ in its own
settings ("nepo (MI coef 0.2)") is tested once per variant, named in the line.
The p-values of one table's tested claims are Holm-corrected together (family-wise error
at α = 0.05): a claim holds when its adjusted p-value is at most α. A claim with fewer
than two seeds on a side, or no spread on either side, is not tested, and says why.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from importlib import resources
from pathlib import Path

import numpy as np
import pandas as pd

from reports.drive_tables import COLUMNS
from reports.records import RunDirError
from reports.runs import MOOT, TABLE_SETTINGS

ALPHA = 0.05
DIRECTIONS = {"less": "<", "greater": ">"}
# The keys a claim's two sides must share (the method, and for a degradation the
# emotion, are what differ).
CONTEXT = ("scenario", *TABLE_SETTINGS)
ENV_TEXT = {"scenario": "scenario", "horizon": "horizon", "cut": "cut", "agents": "agents",
            "irrational": "irrational", "life_cap": "life cap", "respawn": "respawn slots",
            "delay_done": "delay_done", "background": "background vehicles",
            "emotion_model": "emotion model",
            "checkpoint": "checkpoint",
            "actions": "actions", "split": "split", "setup": "setup", "starts": "starts",
            "rooms": "rooms", "training": "training", "evaluation": "evaluation"}


def thesis_claims() -> dict:
    """The shipped claims: table id (table-6-1, ...) -> source, match, claims."""
    import yaml

    text = (resources.files("reports") / "data" / "thesis_claims.yaml").read_text()
    return yaml.safe_load(text)


@dataclass(frozen=True)
class Claim:
    """Method `a`'s `metric` is `direction` (less | greater) than method `b`'s."""

    metric: str
    a: str
    direction: str
    b: str
    degradation: str | None = None
    """An emotion mode: the claim is on metric(that mode) - metric(off) of each training run."""

    def text(self, a: str | None = None, b: str | None = None) -> str:
        """The claim; `a` and `b` name the sides otherwise (a method's variant)."""
        name = COLUMNS[self.metric][0] if self.metric in COLUMNS else self.metric
        if self.degradation:
            name = f"{name} change off -> {self.degradation}"
        return f"{name}: {a or self.a} {DIRECTIONS[self.direction]} {b or self.b}"


@dataclass
class Verdict:
    """One claim in one context: its per-seed samples, test and outcome."""

    claim: Claim
    where: dict[str, str]
    """The context (scenario, env and training settings) the two sides share."""
    a: list[float]
    b: list[float]
    p: float = math.nan
    """Welch's one-sided p-value (NaN: not tested)."""
    p_holm: float = math.nan
    """Holm-adjusted over the table's tested claims."""
    why_not: str = ""
    """Why the claim is not tested ("" when it is)."""
    names: tuple[str, str] | None = None
    """The two sides as the table names them (a method's variant: "nepo (MI coef 0.2)");
    None: the claim's own a and b."""

    def text(self) -> str:
        """The claim, with the sides' variant names where the table has them."""
        return self.claim.text(*(self.names or ()))

    @property
    def tested(self) -> bool:
        return not self.why_not

    @property
    def status(self) -> str:
        if not self.tested:
            return "not tested"
        return "holds" if self.p_holm <= ALPHA else "does not hold"


def _constant(values: Sequence[float]) -> bool:
    """All values equal up to rounding: a per-seed mean of fractions such as 0.7 differs
    from its peers in the last bits, which Welch's test would read as a certainty."""
    return bool(np.allclose(values, values[0], rtol=1e-9, atol=1e-12))


def holm(pvalues: Sequence[float]) -> list[float]:
    """Holm's step-down adjusted p-values, in the order given: the i-th smallest p (from
    1) is multiplied by m - i + 1, made non-decreasing along that order, capped at 1."""
    m = len(pvalues)
    adjusted = [math.nan] * m
    running = 0.0
    for rank, i in enumerate(np.argsort(pvalues, kind="stable")):
        running = max(running, min(1.0, (m - rank) * pvalues[i]))
        adjusted[i] = running
    return adjusted


def _samples(frame: pd.DataFrame, claim: Claim, method: str, context: list[str]
             ) -> dict[tuple[tuple[str, ...], str], list[float]]:
    """(context, variant) -> the per-seed values of `method` for `claim` (levels or
    changes). A variant is the method as the table names it: the method, or the method
    with the settings its runs differ in ("nepo (MI coef 0.2)", `method_name` the bare
    one); each is its own sample."""
    names = frame["method_name"] if "method_name" in frame.columns else frame["method"]
    rows = frame[names == method]
    out: dict[tuple[tuple[str, ...], str], list[float]] = {}
    if claim.degradation is None:
        for key, group in _by_context(rows, context):
            for variant, part in group.groupby("method", sort=False):
                out[key, variant] = [float(v) for v in part[claim.metric]
                                     if not math.isnan(v)]
        return out
    # a change needs both evals of one training run: pair them by the run they evaluate
    noisy = rows[(rows["emotion"] == claim.degradation) & (rows["source"] != "-")]
    calm = rows[(rows["emotion"] == "off") & (rows["source"] != "-")]
    # the emotion model is moot with emotion off: the noisy side's names the pair
    shared = [c for c in context if c != "emotion_model"]
    calm = calm.drop(columns=[c for c in context if c not in shared])
    pairs = noisy.merge(calm, on=[*shared, "method", "source"], suffixes=("", "_off"))
    for key, group in _by_context(pairs, context):
        for variant, part in group.groupby("method", sort=False):
            changes = part[claim.metric] - part[f"{claim.metric}_off"]
            out[key, variant] = [float(v) for v in changes if not math.isnan(v)]
    return out


def _by_context(rows: pd.DataFrame, context: list[str]):
    """(key, rows) per value of the context columns; one group keyed () without any."""
    if not context:
        return [((), rows)] if len(rows) else []
    return rows.groupby(context, sort=False)


def _spread_moot(frame: pd.DataFrame, context: list[str]) -> pd.DataFrame:
    """A row with moot context values (`reports.runs.MOOT`, "": a nav random run has no
    training settings) stands in every context the other rows have that agrees with its
    values that are not moot: one copy per such context, so the baseline is tested against
    each budget's runs, and no context is made up that no learned run has."""
    if not context or frame.empty:
        return frame
    text = frame[context].astype(str)
    moot = (text == MOOT).any(axis=1)
    if not moot.any() or moot.all():
        return frame
    contexts = text[~moot].drop_duplicates()
    copies = []
    for i in frame.index[moot]:
        row = text.loc[i]
        fits = contexts[((contexts == row) | (row == MOOT)).all(axis=1)]
        for _, where in fits.iterrows():
            copies.append(frame.loc[[i]].assign(**where.to_dict()))
    return pd.concat([frame[~moot], *copies], ignore_index=True)


def _context(entry: dict, frame: pd.DataFrame) -> list[str]:
    return [c for c in entry.get("context", CONTEXT) if c in frame.columns]


def check_claims(frame: pd.DataFrame, entry: dict) -> list[Verdict]:
    """Test every claim of one table's `entry` (of `thesis_claims`) on per-run `frame`
    (one row per run: method, emotion, scenario, env and training settings, source,
    metrics; drive's ``method_name``, the method without its settings);
    Holm-correct the tested ones together."""
    frame = frame.copy()
    for key, value in (entry.get("match") or {}).items():
        if key in frame.columns and key != "emotion":
            frame = frame[frame[key].astype(str) == str(value)]
    level_emotion = (entry.get("match") or {}).get("emotion")
    context = _context(entry, frame)
    frame = _spread_moot(frame, context)
    verdicts = []
    for raw in entry["claims"]:
        claim = Claim(**raw)
        if claim.direction not in DIRECTIONS:
            raise ValueError(f"claim {raw}: direction must be less or greater")
        rows = frame
        if claim.degradation is None and level_emotion is not None:
            rows = frame[frame["emotion"].astype(str) == str(level_emotion)]
        a, b = (_samples(rows, claim, side, context) for side in (claim.a, claim.b))
        keys = list(dict.fromkeys(k for k, _ in [*a, *b])) or [()]
        for key in keys:
            # every variant of one side against every variant of the other
            for na in [n for k, n in a if k == key] or [claim.a]:
                for nb in [n for k, n in b if k == key] or [claim.b]:
                    verdicts.append(_verdict(claim, dict(zip(context, key, strict=False)),
                                             a.get((key, na), []), b.get((key, nb), []),
                                             (na, nb)))
    tested = [v for v in verdicts if v.tested]
    for v, adjusted in zip(tested, holm([v.p for v in tested]), strict=True):
        v.p_holm = adjusted
    return verdicts


def _verdict(claim: Claim, where: dict[str, str], va: list[float], vb: list[float],
             names: tuple[str, str]) -> Verdict:
    """One claim on one context's samples, tested (Welch) unless it cannot be."""
    from scipy import stats  # scipy is heavy; only tables need it

    v = Verdict(claim, where, va, vb, names=names)
    if len(va) < 2 or len(vb) < 2:
        short = [f"{n} has {len(x)}" for n, x in zip(names, (va, vb), strict=True)
                 if len(x) < 2]
        v.why_not = (f"too few seeds: {' and '.join(short)} (of {names[0]} {len(va)}, of "
                     f"{names[1]} {len(vb)}); Welch's test needs 2 a side")
        if claim.degradation:
            v.why_not += f" (each with an eval at emotion off and {claim.degradation})"
    elif _constant(va) and _constant(vb):
        v.why_not = "no spread over seeds on either side"
    else:
        # a side constant up to rounding is exactly constant (its variance is 0)
        xa, xb = ([x[0]] * len(x) if _constant(x) else x for x in (va, vb))
        with warnings.catch_warnings():
            # scipy warns of precision loss on a constant side; Welch's statistic
            # only needs the other side's variance then
            warnings.filterwarnings("ignore", "Precision loss", RuntimeWarning)
            v.p = float(stats.ttest_ind(xa, xb, equal_var=False,
                                        alternative=claim.direction).pvalue)
    return v


def verdict_lines(thesis_id: str, frame: pd.DataFrame, data: dict | None = None) -> list[str]:
    """The lines under a drive table: a heading, then one line per claim and context
    ("holds / does not hold / not tested (why)"), with p-values and per-seed means."""
    data = thesis_claims() if data is None else data
    if thesis_id not in data:
        return []
    entry = data[thesis_id]
    verdicts = check_claims(frame, entry)
    m = sum(v.tested for v in verdicts)
    # an emotion model of "-" (the level claims' evals at emotion off) is no setting
    varying = [k for k in _context(entry, frame)
               if len({v.where.get(k) for v in verdicts if k in v.where}
                      - ({"-"} if k == "emotion_model" else set())) > 1]
    lines = [f"Orderings claimed by the {entry['source']}: Welch's t-test over per-seed "
             f"values, one-sided in the claimed direction, Holm-corrected over the {m} "
             f"tested claim(s), α = {ALPHA}."]
    for v in verdicts:
        where = ", ".join(f"{ENV_TEXT[k]} {v.where[k]}" for k in varying if k in v.where
                          and (k, v.where[k]) != ("emotion_model", "-"))
        head = f"- {v.text()}" + (f" [{where}]" if where else "") + ": "
        if not v.tested:
            lines.append(f"{head}not tested ({v.why_not})")
            continue
        lines.append(f"{head}{v.status} (p = {v.p:.4f}, Holm p = {v.p_holm:.4f}; mean "
                     f"{np.mean(v.a):.3f} vs {np.mean(v.b):.3f}, n = {len(v.a)} vs "
                     f"{len(v.b)} seeds)")
    return lines


VALUE_ERROR_STEPS = 20  # the first steps of an episode, where figure 4.3's curves are dense
VALUE_ERROR_MIN_N = 50  # trajectories a step needs in every run to be compared


def value_error_frame(csv_files: Sequence[str | Path], max_step: int = VALUE_ERROR_STEPS,
                      min_n: int = VALUE_ERROR_MIN_N) -> pd.DataFrame:
    """One row per value_error.csv (one run): method, source, `error` and `steps`. `error` is
    the mean over time steps of the per-step mean |V − G|, on the same steps for every run:
    those below `max_step` that every run reached with at least `min_n` trajectories. A
    mean over all visited states would reward a method whose episodes end sooner (the
    error grows with the step), whatever its critic."""
    tables = []
    for f in csv_files:
        df = pd.read_csv(f)
        missing = {"step", "mean_error", "n", "method"} - set(df.columns)
        if missing or df.empty:
            raise RunDirError(f"{f}: " + (f"lacks column(s) {', '.join(sorted(missing))}"
                                         if missing else "has no rows"))
        tables.append((f, df))
    common = set.intersection(*(set(df.loc[(df["step"] < max_step) & (df["n"] >= min_n),
                                           "step"]) for _, df in tables)) if tables else set()
    if not common:
        raise RunDirError(f"no time step below {max_step} has {min_n} trajectories in every "
                          "value_error.csv given")
    rows = [{"method": str(df["method"].iloc[0]), "source": str(f),
             "error": float(df.loc[df["step"].isin(common), "mean_error"].mean()),
             "steps": len(common)} for f, df in tables]
    return pd.DataFrame(rows, columns=["method", "source", "error", "steps"])


VALUE_ERROR_CLAIMS = (Claim("error", "gve", "less", "a3c"),
                      Claim("error", "savn-gve", "less", "savn"))
"""Figure 4.3: GVE's value-estimation error is below its baseline's, A3C's for GVE, and
SAVN's for SAVN+GVE (the chapter's method against the self-adaptive baseline)."""


def value_error_lines(frame: pd.DataFrame) -> list[str]:
    """Per method, the mean over runs ± the 95 % t half-width of `value_error_frame`'s
    error, and whether figure 4.3's orderings hold (Welch, one-sided, Holm over the pairs
    the runs touch)."""
    from reports.result_table import mean_and_std, mean_ci, t_halfwidth

    steps = int(frame["steps"].iloc[0]) if len(frame) else 0
    lines = [f"Mean |V - G| per time step, averaged over the {steps} first steps every run "
             f"reached with at least {VALUE_ERROR_MIN_N} test trajectories; mean ± 95 % t "
             "half-width over runs (seeds):", ""]
    for method, group in frame.groupby("method", sort=False):
        mean, std = mean_and_std(group["error"])
        cell = mean_ci(mean, t_halfwidth(std, len(group)), 3)
        lines.append(f"- {method}: {cell} ({len(group)} runs)")
    present = set(frame["method"])
    # the pairs these runs touch (none: the first, so that its line says what is missing)
    claims = [c for c in VALUE_ERROR_CLAIMS if {c.a, c.b} & present] or [VALUE_ERROR_CLAIMS[0]]
    entry = {"source": "thesis figure 4.3: GVE's value error below its baseline's (A3C's; "
                       "SAVN's for SAVN+GVE)", "context": [],
             "claims": [asdict(c) for c in claims]}
    return lines + [""] + verdict_lines("figure-4-3", frame, {"figure-4-3": entry})
