"""`oih report table | curves | value-error | html`: result tables (bold best, thesis
columns, four formats) on hand-made run directories, figures, and the static HTML page of a
real tiny sweep rendered in headless Chromium."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from reports.drive_tables import drive_result_table
from reports.nav_tables import nav_result_table
from reports.records import RunDir
from reports.result_table import add_thesis
from reports.runs import find_runs

CHROMIUM = "/usr/bin/chromium"
# success count out of 4 agents per method: nepo best, ippo worst
SUCCESSES = {"ippo": 1, "copo": 2, "nepo": 3}


def drive_eval(path: Path, method: str, seed: int, emotion: str = "off") -> None:
    run = RunDir.create(path, world="drive", command="drive eval", seed=seed,
                        config={"scenario": "t-intersection", "method": method,
                                "emotion": emotion, "horizon": 100})
    won = SUCCESSES[method]
    run.append_rows("episodes.csv", [
        {"episode": 0, "agent": f"a{i}", "outcome": "success" if i < won else "crash",
         "return": 10.0 * (i + 1) + seed, "mean_speed_kmh": 20.0 + i} for i in range(4)])
    run.set_status("complete")


@pytest.fixture
def drive_root(tmp_path):
    root = tmp_path / "sweep"
    for method in SUCCESSES:
        for seed in (0, 1):
            drive_eval(root / f"t-intersection-{method}-s{seed}" / "eval" / "off", method, seed)
    (root / "sweep.json").write_text(json.dumps({"preset": "table-6-1", "thesis": "table-6-1"}))
    return root


def test_table_has_mean_std_bold_best_and_the_thesis_numbers(oih, drive_root, tmp_path):
    res = oih("report", "table", drive_root, "--out", tmp_path / "t.md")
    assert res.returncode == 0, res.stderr
    md = (tmp_path / "t.md").read_text()
    rows = {ln.split("|")[2].strip(): ln for ln in md.splitlines() if "t-intersection" in ln}
    assert set(rows) == {"ippo", "copo", "nepo"}
    # success 0.75 for both nepo seeds: std 0; the best success and safety are nepo's
    assert "**0.75 ± 0.00**" in rows["nepo"] and "**0.25 ± 0.00**" in rows["nepo"]
    header = [c.strip() for c in md.splitlines()[0].split("|")]
    assert "**" not in rows["ippo"].split("|")[header.index("Success Rate")]
    # the thesis' own numbers stand beside ours, cited, and its best is bold as well
    assert "Success Rate (thesis)" in md and "**0.59 ± 0.05**" in rows["nepo"]
    assert "0.41 ± 0.02" in rows["ippo"] and "thesis table 6.1" in md
    for suffix in (".csv", ".tex", ".html"):
        out = tmp_path / f"t{suffix}"
        assert oih("report", "table", drive_root, "--out", out).returncode == 0
    assert r"\textbf{0.75 $\pm$ 0.00}" in (tmp_path / "t.tex").read_text()
    assert "<b>0.75 ± 0.00</b>" in (tmp_path / "t.html").read_text()
    csv = (tmp_path / "t.csv").read_text().splitlines()
    assert csv[0].startswith("Scenario,Method,Emotion,Episode Return mean,Episode Return std")
    assert oih("report", "table", drive_root, "--thesis", "none").stdout.count("thesis") == 0
    res = oih("report", "table", drive_root, "--out", tmp_path / "t.docx")
    assert res.returncode == 2 and "unknown table format" in res.stderr


def test_table_says_whether_the_thesis_orderings_hold(oih_inprocess, drive_root):
    code, out, err = oih_inprocess("report", "table", drive_root)
    assert code == 0, err
    lines = out.splitlines()
    head = next(i for i, ln in enumerate(lines) if ln.startswith("Orderings claimed by"))
    assert "thesis table 6.1" in lines[head] and "Holm" in lines[head]
    claims = [ln.strip() for ln in lines[head + 1:head + 7]]
    assert len(claims) == 6 and all(ln.startswith("- ") for ln in claims)
    # every seed of a method has the same success and safety: nothing to test on
    assert claims[1].startswith("- Success Rate: nepo > ippo: not tested (no spread")
    # CV: returns 10..40 + seed per method, the same for every method: no ordering
    assert claims[0].startswith("- CV: nepo < ippo: does not hold (p = ")
    code, out, _ = oih_inprocess("report", "table", drive_root, "--thesis", "none")
    assert code == 0 and "Orderings" not in out


def test_bold_is_decided_within_a_scenario_and_emotion(drive_root):
    for method in ("ippo", "nepo"):
        drive_eval(drive_root / f"{method}-obs" / "eval" / "obs", method, 0, emotion="obs")
    table = drive_result_table(find_runs([drive_root]).table["drive"])
    text, bold = table.cells()
    obs = text["Emotion"] == "obs"
    assert bold.loc[obs, "Success Rate"].tolist() == [False, True]  # ippo, nepo
    assert bold.loc[~obs, "Success Rate"].sum() == 1


def test_nav_table_with_thesis_table_4_1(tmp_path):
    # the thesis' cells sit beside rows of its protocol only: a3c-far (the earlier start
    # rule) gets none, though its method, split and setup match the thesis' A3C row
    for name, method, won, starts in (("a3c", "a3c", 1, "uniform"),
                                      ("savn-gve", "savn-gve", 2, "uniform"),
                                      ("a3c-far", "a3c", 3, "far")):
        run = RunDir.create(tmp_path / name / "eval" / "test", world="nav",
                            command="nav eval", seed=0,
                            config={"method": method, "env": {"split": "test", "setup": 1,
                                                              "start_rule": starts}})
        run.append_rows("episodes.csv", [
            {"episode": i, "room_type": "kitchen", "success": int(i < won),
             "spl": 0.5 * (i < won), "shortest_path": 6} for i in range(4)])
        run.set_status("complete")
    table = add_thesis(nav_result_table(find_runs([tmp_path]).table["nav"]), "table-4-1")
    md = table.to_markdown()
    assert "SPL (thesis)" in md and "**17.27 ± 0.3**" in md and "14.68 ± 1.8" in md
    assert "**50.00 ± n/a**" in md  # savn-gve's SR (one run: no interval), the best of ours
    assert "Random" in table.note  # thesis rows we have no run of are named
    thesis_spl = dict(zip(table.keys["Starts"] + " " + table.keys["Method"],
                          table.thesis["SPL (thesis)"], strict=True))
    assert thesis_spl == {"uniform a3c": "14.68 ± 1.8", "uniform savn-gve": "17.27 ± 0.3",
                          "far a3c": ""}


def test_a_variant_at_the_thesis_protocol_keeps_its_thesis_numbers(tmp_path):
    """Two ForeSI variants, trained with eq 5.7's noise ceiling at the thesis' 0.9 and at 0:
    each is its own row, and only the thesis' variant has table 5.1's ForeSI numbers
    beside it. The protocol is the trainer's own defaults."""
    from dataclasses import asdict

    from algos.nav.config import A3CParams
    from reports.result_table import thesis_numbers
    from reports.runs import _flatten, _text

    for name, sigma2_max, won in (("noisy", 0.9, 1), ("clean", 0.0, 2)):
        train = RunDir.create(tmp_path / name, world="nav", command="nav train", seed=0,
                              config={"method": "foresi", "setup": 1, "start_rule": "uniform",
                                      "hp": {"sigma2_max": sigma2_max}})
        train.set_status("complete")
        run = RunDir.create(tmp_path / name / "eval" / "test", world="nav", command="nav eval",
                            seed=0, config={"method": "foresi", "env": {
                                "split": "test", "setup": 1, "start_rule": "uniform"}})
        run.append_rows("episodes.csv", [
            {"episode": i, "room_type": "kitchen", "success": int(i < won),
             "spl": 0.5 * (i < won), "shortest_path": 6} for i in range(4)])
        run.set_status("complete")
    table = add_thesis(nav_result_table(find_runs([tmp_path]).table["nav"]), "table-5-1")
    thesis_sr = dict(zip(table.keys["Method"], table.thesis["SR (thesis)"], strict=True))
    assert thesis_sr == {"foresi (hp.sigma2_max 0.9)": "36.80 ± 1.1",
                         "foresi (hp.sigma2_max 0)": ""}
    defaults = {k: _text(v) for k, v in _flatten({"hp": asdict(A3CParams())}).items()}
    for entry in thesis_numbers().values():
        for key, value in (entry.get("protocol") or {}).items():
            assert defaults[key] == value, key


def _chromium() -> str | None:
    if Path(CHROMIUM).exists():
        return CHROMIUM
    if os.environ.get("OIH_REQUIRE_CHROMIUM") == "1":
        pytest.fail(f"{CHROMIUM} is missing and OIH_REQUIRE_CHROMIUM=1")
    pytest.skip("chromium is not installed")


def test_html_page_renders_with_its_images_in_chromium(oih, tmp_path):
    chromium = _chromium()
    root = tmp_path / "sweep"
    preset = tmp_path / "p.yaml"
    preset.write_text("world: drive-rollout\ngrid: {scenario: [t-intersection], "
                      "policy: [random], seed: [0]}\ntrain: {agents: 4, horizon: 15}\n")
    assert oih("sweep", preset, "--out", root).returncode == 0
    train = RunDir.create(root / "ippo-train", world="drive", command="drive train", seed=0,
                          config={"scenario": "t-intersection", "method": "ippo"})
    train.append_rows("progress.csv", [{"steps": 100 * k, "episode_return": k * 2.0}
                                       for k in range(1, 6)])
    train.set_status("complete")
    out = tmp_path / "html"
    res = oih("report", "html", root, "--out", out)
    assert res.returncode == 0, res.stderr
    page = (out / "index.html").read_text()
    assert "<table" in page and page.count("<img") >= 2
    profile = tmp_path / "chromium-profile"
    cmd = [chromium, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
           "--no-first-run", "--disable-background-networking", "--disable-component-update",
           "--disable-sync", f"--user-data-dir={profile}", "--virtual-time-budget=10000"]
    dom = subprocess.run([*cmd, "--dump-dom", (out / "index.html").as_uri()],
                         capture_output=True, text=True, timeout=90).stdout
    body = re.search(r"<body[^>]*>", dom)
    assert body, dom[:500]
    assert 'data-images-loaded="yes"' in body.group(0), body.group(0)
    assert f'data-image-count="{page.count("<img")}"' in body.group(0)
    shot = tmp_path / "page.png"
    subprocess.run([*cmd, "--window-size=1200,1600", f"--screenshot={shot}",
                    (out / "index.html").as_uri()], capture_output=True, timeout=90)
    assert shot.is_file() and shot.stat().st_size > 10_000
    shutil.rmtree(profile, ignore_errors=True)


def test_value_error_and_nav_curve_figures(oih, tmp_path, monkeypatch):
    """Figure 4.3's lines are each method's per-step mean error over its runs, the band its
    per-step std; the nav curves are the seed means of the smoothed training SR against
    episodes. The figures are read back from the axes, not judged by file size."""
    from matplotlib.figure import Figure

    from reports.curves import nav_curves, value_error_figure
    from reports.runs import value_error_files

    for method, scale in (("savn", 1.0), ("savn-gve", 0.5)):
        for seed in (0, 1):
            run = RunDir.create(tmp_path / f"{method}-s{seed}", world="nav", command="nav train",
                                seed=seed, config={"method": method, "setup": 1})
            run.append_rows("progress.csv", [{"episodes": 50 * k, "frames": 900 * k,
                                              "sr": 5.0 * k + seed} for k in range(1, 6)])
            run.set_status("complete")
            (run.path / "value_error.csv").write_text(
                "step,mean_error,std_error,n,method\n" + "".join(
                    f"{t},{scale * t + seed},{0.1 * t},10,{method}\n" for t in range(10)))
    drawn = []
    real_savefig = Figure.savefig
    monkeypatch.setattr(Figure, "savefig",
                        lambda fig, *a, **k: (drawn.append(fig), real_savefig(fig, *a, **k)))
    value_error_figure(value_error_files([tmp_path]), tmp_path / "ve.png")
    (ax,) = drawn[-1].axes
    lines = {line.get_label(): line for line in ax.get_lines()}
    assert set(lines) == {"savn", "savn-gve"}
    t = np.arange(10)
    np.testing.assert_allclose(lines["savn"].get_ydata(), t + 0.5)  # seeds 0 and 1
    np.testing.assert_allclose(lines["savn-gve"].get_ydata(), 0.5 * t + 0.5)
    band = ax.collections[ax.get_lines().index(lines["savn"])]  # mean ± per-step std 0.1 t
    ys = band.get_paths()[0].vertices[:, 1]
    assert ys.max() == pytest.approx(9.5 + 0.9) and ys.min() == pytest.approx(0.5)
    nav_curves([tmp_path / f"savn-s{s}" for s in (0, 1)], tmp_path / "curves.png")
    (ax,) = drawn[-1].axes
    (line,) = ax.get_lines()
    assert line.get_label() == "savn (2 seeds)" and ax.get_title() == "nav, setup 1"
    # SR 5k + seed smoothed over 3 rows (edges over 2): 7.5 .. 22.5, plus the seeds' mean 0.5
    assert line.get_xdata()[[0, -1]].tolist() == [50, 250]
    assert line.get_ydata()[[0, -1]] == pytest.approx([8.0, 23.0])
    assert np.all(np.diff(line.get_ydata()) > 0)
    # against frames (900 per 50 episodes): the same values, the x axis in frames
    nav_curves([tmp_path / f"savn-s{s}" for s in (0, 1)], tmp_path / "curves.png", x="frames")
    (ax,) = drawn[-1].axes
    (line,) = ax.get_lines()
    assert line.get_xdata()[[0, -1]].tolist() == [900, 4500]
    assert line.get_ydata()[[0, -1]] == pytest.approx([8.0, 23.0])
    assert ax.get_xlabel() == "training frames"
    res = oih("report", "curves", tmp_path, "--out", tmp_path / "curves.png", "--x", "frames")
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "curves.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    res = oih("report", "curves", tmp_path, "--x", "steps")
    assert res.returncode == 2 and "valid choices: episodes, frames" in res.stderr


def test_value_error_report_tests_figure_4_3s_ordering(oih, tmp_path):
    """Per run, the mean over the time steps every run reached with 50 trajectories: a3c's
    run 0 has errors 1.0 and 3.0 at steps 0 and 1 (2.0, however many trajectories each step
    had); its step 2 is left out, as the other runs lack it. gve's runs sit at 1.0-1.2."""
    def write(name, method, rows):
        path = tmp_path / f"{name}.csv"
        path.write_text("step,mean_error,std_error,n,method\n" + "".join(
            f"{t},{e},0.1,{n},{method}\n" for t, (e, n) in enumerate(rows)))
        return path

    files = [write("a0", "a3c", [(1.0, 100), (3.0, 300), (9.0, 100)]),
             write("a1", "a3c", [(2.0, 60), (2.2, 60)]),
             write("a2", "a3c", [(1.8, 60), (2.0, 60), (9.0, 10)]),
             write("g0", "gve", [(1.0, 80), (1.0, 80)]), write("g1", "gve", [(1.2, 80), (1.2, 80)])]
    res = oih("report", "value-error", *files, "--out", tmp_path / "ve.png")
    assert res.returncode == 0, res.stderr
    assert "averaged over the 2 first steps" in res.stdout
    assert "- a3c: 2.000 ± 0.248 (3 runs)" in res.stdout  # 2.0, 2.1, 1.9: t(0.975, 2) 0.1/√3
    assert "- error: gve < a3c: holds" in res.stdout
    res = oih("report", "value-error", *files[:3], "--out", tmp_path / "ve.png")
    assert res.returncode == 0 and "gve < a3c: not tested (too few seeds: gve has 0" \
        in res.stdout
    # SAVN+GVE against SAVN, the chapter's method against its baseline: tested beside
    # gve < a3c (Holm over the two), and alone when only SAVN's runs are given
    savn = [write(f"s{i}", "savn", [(e, 90), (e, 90)]) for i, e in enumerate((1.0, 1.1, 0.9))]
    savn_gve = [write(f"sg{i}", "savn-gve", [(e, 90), (e, 90)])
                for i, e in enumerate((1.5, 1.6, 1.4))]
    res = oih("report", "value-error", *files, *savn, *savn_gve, "--out", tmp_path / "ve.png")
    assert res.returncode == 0, res.stderr
    assert "Holm-corrected over the 2 tested claim(s)" in res.stdout
    assert "- error: gve < a3c: holds" in res.stdout
    assert "- error: savn-gve < savn: does not hold" in res.stdout
    res = oih("report", "value-error", *savn, *savn_gve, "--out", tmp_path / "ve.png")
    assert "savn-gve < savn: does not hold" in res.stdout and "gve < a3c" not in res.stdout
    high = write("s2-high", "savn", [(2.0, 90)] * 2)  # SAVN 1.0, 1.1, 2.0 against 1.4-1.6
    res = oih("report", "value-error", *savn_gve, *savn[:2], high, "--out", tmp_path / "ve.png")
    assert "savn-gve < savn: does not hold" in res.stdout
    low = [write(f"sl{i}", "savn-gve", [(e, 90), (e, 90)]) for i, e in enumerate((0.5, 0.6, 0.4))]
    res = oih("report", "value-error", *savn, *low, "--out", tmp_path / "ve.png")
    assert "- error: savn-gve < savn: holds" in res.stdout
    # runs of neither pair: figure 4.3's first pair says what is missing
    other = [write(f"f{i}", "foresi", [(1.0, 90), (1.0, 90)]) for i in range(2)]
    res = oih("report", "value-error", *other, "--out", tmp_path / "ve.png")
    assert "gve < a3c: not tested (too few seeds: gve has 0" in res.stdout
    few = write("few", "gve", [(1.0, 10)])  # no step in common with 50 trajectories
    res = oih("report", "value-error", files[0], few, "--out", tmp_path / "ve.png")
    assert res.returncode != 0 and "no time step below 20 has 50 trajectories" in res.stderr
    bad = tmp_path / "bad.csv"
    bad.write_text("step,mean_error,method\n0,1.0,a3c\n")
    res = oih("report", "value-error", bad, "--out", tmp_path / "ve.png")
    assert res.returncode != 0 and res.stderr.strip().splitlines()[-1].startswith("error:")
    assert "Traceback" not in res.stderr


def _commands(help_text: str) -> list[str]:
    """The command names in the Commands box of a help page."""
    box = help_text[help_text.index("Commands"):]
    return [ln.split()[1] for ln in box.splitlines()[1:]
            if ln.startswith("│ ") and not ln.startswith("│  ")]


def test_help_lists_every_group_and_its_commands(oih_inprocess):
    code, out, _ = oih_inprocess("--help")
    assert code == 0
    assert sorted(_commands(out)) == ["bench", "drive", "nav", "nets", "report", "sweep"]
    code, out, _ = oih_inprocess("report", "--help")
    assert code == 0 and _commands(out) == ["drive", "crashes", "nav", "table", "curves",
                                            "value-error", "maps", "html"]
    code, out, _ = oih_inprocess("bench", "--help")
    assert code == 0 and _commands(out) == ["drive", "nav", "train", "all"]


def test_curves_name_a_missing_progress_column(oih_inprocess, tmp_path):
    run = RunDir.create(tmp_path / "train", world="drive", command="drive train", seed=0,
                        config={"scenario": "t-intersection", "method": "ippo"})
    run.append_rows("progress.csv", [{"steps": 100, "episode_return": 1.0}])
    run.set_status("complete")
    code, out, err = oih_inprocess("report", "curves", tmp_path, "--metric", "cv",
                                   "--out", tmp_path / "c.png")
    assert code == 2 and out == "" and len(err.strip().splitlines()) == 1
    assert err.startswith("error: ") and "progress.csv has no column 'cv'" in err
    assert not (tmp_path / "c.png").exists()
