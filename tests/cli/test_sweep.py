"""`oih sweep`: presets, dry-run, skipping complete trials, failing trials, kill and rerun.

Real sweeps here use the drive-rollout world (reference policies, ~2 s a trial) so the
runner is exercised end to end in seconds; train/eval trials differ only in commands.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from cli.sweeps.preset import PresetError, load_preset, shipped
from cli.sweeps.trials import command_for, plan, trial_status

THESIS_PRESETS = ("table-4-1", "table-5-1", "table-6-1", "table-6-2", "table-6-3", "fig-6-2")


def rollout_preset(tmp_path: Path, policies=("random",), seeds=(0, 1), horizon=10,
                   episodes=1, name="tiny.yaml") -> Path:
    path = tmp_path / name
    path.write_text(f"""
world: drive-rollout
grid:
  scenario: [t-intersection]
  policy: [{', '.join(policies)}]
  seed: [{', '.join(map(str, seeds))}]
train: {{agents: 4, horizon: {horizon}, episodes: {episodes}}}
""")
    return path


def test_every_thesis_preset_is_shipped_at_both_scales():
    assert set(THESIS_PRESETS) <= set(shipped())
    for name in THESIS_PRESETS:
        mini, full = load_preset(name, "mini"), load_preset(name, "full")
        assert mini.thesis == name
        assert len(plan(mini, "/r")) < len(plan(full, "/r"))
    full = load_preset("table-6-1", "full")
    assert {t.values["method"] for t in plan(full, "/r")} == {"ippo", "copo", "nepo"}
    assert {t.values["seed"] for t in plan(full, "/r")} == {0, 1, 2, 3, 4}
    # the nav presets are written against the nav train / eval / value-error commands
    random, _, trial = plan(load_preset("table-4-1", "mini"), "/r")[:3]
    assert [s.kind for s in trial.steps] == ["train", "eval", "value-error"]
    assert [s.kind for s in random.steps] == ["train", "eval"]  # no value function
    assert trial.steps[0].args[:6] == ["nav", "train", "--method", "a3c", "--seed", "0"]
    assert "--budget" in trial.steps[0].args and "--split" in trial.steps[1].args
    setups = {t.values["setup"] for t in plan(load_preset("table-5-1", "full"), "/r")}
    assert setups == {1, 2}


def test_nav_results_preset_gives_every_method_the_same_budget_and_evaluation():
    full = plan(load_preset("nav-results", "full"), "/r")
    learned = [t for t in full if t.values["method"] != "random"]
    assert {(t.values["method"], t.values["seed"]) for t in learned} == {
        (m, s) for m in ("a3c", "gve", "savn", "foresi") for s in (0, 1, 2)}
    assert {t.values["budget"] for t in learned} == {"15minutes"}
    assert {t.steps[1].args[t.steps[1].args.index("--split") + 1] for t in full} == {"test"}
    assert {t.values["method"] for t in full if len(t.steps) == 3} == {"a3c", "gve"}
    # a scale's list of grid blocks replaces the grid: one seed, not three copies of seed 0
    mini = plan(load_preset("nav-results", "mini"), "/r")
    assert sorted(t.values["method"] for t in mini) == ["a3c", "foresi", "gve", "random", "savn"]
    assert {t.values["seed"] for t in mini} == {0}


def test_nav_frames_preset_differs_from_nav_results_only_in_the_budget():
    """Equal frames beside equal wall clock: the same trials, steps and evaluation, a
    frame budget instead of minutes (and so other trial names: both fit in one root)."""
    def without_budget(trial):
        args = list(trial.steps[0].args)
        for flag in ("--budget", "--out"):  # the run folder's name holds the budget
            i = args.index(flag)
            args[i:i + 2] = []
        return (trial.values["method"], trial.values["seed"], tuple(args),
                tuple(len(s.args) for s in trial.steps))

    frames = plan(load_preset("nav-frames", "full"), "/r")
    clock = plan(load_preset("nav-results", "full"), "/r")
    learned = [t for t in frames if t.values["method"] != "random"]
    assert {t.values["budget"] for t in learned} == {"600000frames"}
    assert sorted(map(without_budget, learned)) == sorted(
        without_budget(t) for t in clock if t.values["method"] != "random")
    assert not {t.name for t in learned} & {t.name for t in clock}


def test_nav_graph_preset_adds_a3c_graph_to_the_equal_frames_protocol():
    """A3C and GVE are nav-frames' own trials, step for step, and A3C+Graph differs from
    A3C in its method alone (and so in its name and folder), with no value-error step."""
    def steps(trial, method):
        return [[method if a == trial.values["method"] else a
                 for a in s.args] for s in trial.steps]

    graph = {t.name: t for t in plan(load_preset("nav-graph", "full"), "/r")}
    frames = {t.name: t for t in plan(load_preset("nav-frames", "full"), "/r")}
    learned = {n: t for n, t in graph.items() if t.values["method"] != "random"}
    assert {(t.values["method"], t.values["seed"]) for t in learned.values()} == {
        (m, s) for m in ("a3c", "a3c-graph", "gve") for s in (0, 1, 2)}
    for name, trial in graph.items():
        if trial.values["method"] != "a3c-graph":
            assert [s.args for s in trial.steps] == [s.args for s in frames[name].steps]
    for seed in (0, 1, 2):
        a3c = graph[f"a3c-b600000frames-s{seed}"]
        a3c_graph = graph[f"a3c-graph-b600000frames-s{seed}"]
        twin = [[a.replace("/a3c-graph-", "/a3c-") for a in s] for s in steps(a3c_graph, "a3c")]
        assert [s.kind for s in a3c_graph.steps] == ["train", "eval"]
        assert twin == [s.args for s in a3c.steps[:2]]


def test_nav_savn_preset_runs_savns_family_on_the_equal_frames_protocol():
    """SAVN, SAVN+GVE and SAVN+ForeSI (and A3C, ForeSI, ForeSI's ablations, random) at one
    frame budget: each learned trial's steps are nav-frames' A3C trial of the same seed with
    its method and budget swapped (train, test eval and, for SAVN and SAVN+GVE alone, figure
    4.3's value error), so the family differs from nav-frames in method and frames alone."""
    savn = plan(load_preset("nav-savn", "full"), "/r")
    frames = {t.name: t for t in plan(load_preset("nav-frames", "full"), "/r")}
    learned = [t for t in savn if t.values["method"] != "random"]
    assert {(t.values["method"], t.values["seed"]) for t in learned} == {
        (m, s) for m in ("a3c", "foresi", "savn", "savn-gve", "savn-foresi", "foresi-att",
                         "foresi-rnd")
        for s in (0, 1, 2)} | {(m, s) for m in ("a3c", "foresi", "foresi-att", "foresi-rnd")
                                for s in (3, 4)} | {("foresi-int", s) for s in range(5)}
    assert {t.values["budget"] for t in learned} == {"300000frames"}
    for trial in learned:
        method, seed = trial.values["method"], trial.values["seed"]
        # nav-frames has seeds 0-2: the later seeds' twin is seed 0's with its seed swapped
        ts = seed if seed <= 2 else 0
        twin = frames[f"a3c-b600000frames-s{ts}"]
        swapped = [[{"a3c": method, "600000frames": "300000frames"}.get(a, a).replace(
            f"/a3c-b600000frames-s{ts}", f"/{method}-b300000frames-s{seed}") for a in s.args]
            for s in twin.steps]
        for args in swapped:
            if "--seed" in args:
                args[args.index("--seed") + 1] = str(seed)
        value_error = method in ("savn", "savn-gve")
        assert len(swapped) == 3 and len(trial.steps) == (3 if value_error else 2)
        assert [s.args for s in trial.steps] == swapped[:len(trial.steps)]
    assert {t.values["seed"] for t in savn if t.values["method"] == "random"} == {0, 1, 2}

def test_nav_foresi_clean_preset_is_nav_savns_foresi_without_noise():
    """Five seeds of ForeSI whose steps are nav-savn's ForeSI trials of the same seed with
    `--sigma2-max 0` added to training: the noise is all that differs."""
    clean = plan(load_preset("nav-foresi-clean", "full"), "/r")
    savn = {t.name: t for t in plan(load_preset("nav-savn", "full"), "/r")}
    assert [t.name for t in clean] == [f"foresi-s{s}" for s in range(5)]
    for seed, trial in enumerate(clean):
        twin = savn[f"foresi-b300000frames-s{seed}"]
        named = [[a.replace(twin.name, trial.name) for a in s.args] for s in twin.steps]
        train, *rest = trial.steps
        assert train.args[-2:] == named[0][-2:] == ["--out", f"/r/foresi-s{seed}"]
        assert train.args[:-2] == [*named[0][:-2], "--sigma2-max", "0"]
        assert [s.args for s in rest] == named[1:]


def test_nav_ablations_setup2_preset_is_nav_savns_ablations_in_setup_2():
    """Table 5.3 in setup 2: A3C, ForeSI and its three ablations, seeds 0-4, whose steps are
    nav-savn's trials of the same method and seed with `--setup 2`: the success distance
    is all that differs. Seeds come whole, one after another."""
    s2 = plan(load_preset("nav-ablations-setup2", "full"), "/r")
    savn = {t.name: t for t in plan(load_preset("nav-savn", "full"), "/r")}
    methods = ("a3c", "foresi", "foresi-att", "foresi-rnd", "foresi-int")
    assert [t.name for t in s2] == [f"{m}-s{s}" for s in range(5) for m in methods]
    for trial in s2:
        method, seed = trial.values["method"], trial.values["seed"]
        twin = savn[f"{method}-b300000frames-s{seed}"]
        named = [[{"1": "2"}.get(a, a) if i and s.args[i - 1] == "--setup" else
                  a.replace(twin.name, trial.name) for i, a in enumerate(s.args)]
                 for s in twin.steps]
        assert [s.args for s in trial.steps] == named
        assert trial.steps[0].args[trial.steps[0].args.index("--setup") + 1] == "2"


def test_dry_run_lists_the_grid_and_runs_nothing(oih, tmp_path):
    root = tmp_path / "root"
    res = oih("sweep", "table-6-3", "--dry-run", "--out", root)
    assert res.returncode == 0, res.stderr
    names = [ln.split()[1] for ln in res.stdout.splitlines() if ln.startswith("  pending")]
    assert names == [f"t-intersection-{m}-s{s}" for m in ("ippo", "nepo") for s in (0, 1)]
    assert res.stdout.count("oih drive eval") == 12  # off, obs and act per trial
    assert "--emotion obs" in res.stdout and "--steps 20000" in res.stdout
    assert not root.exists()
    # an eval emotion may name the emotion model too; each eval step expects the folder the
    # command writes, whatever other eval options name it
    path = tmp_path / "models.yaml"
    path.write_text("world: drive\ngrid: {scenario: [bottleneck], method: [ippo], seed: [0]}\n"
                    "budget: 10\nemotion: [act-sa-level, obs]\n"
                    "eval: {delay-done: 25, episodes: 1}\n")
    trial, = plan(load_preset(str(path)), str(root))
    assert [s.args[s.args.index("--emotion"):s.args.index("--emotion") + 4]
            for s in trial.steps[1:]] == [["--emotion", "act", "--emotion-model", "sa-level"],
                                          ["--emotion", "obs", "--delay-done", "25"]]
    assert [Path(s.output).name for s in trial.steps[1:]] == ["act-delay25-sa-level",
                                                              "obs-delay25"]
    # every eval option that names the folder is read (a protocol override, mean actions,
    # the validated checkpoint), so a done step is found where the command wrote it
    path.write_text("world: drive\ngrid: {scenario: [bottleneck], method: [ippo], seed: [0]}\n"
                    "budget: 10\nemotion: [act-sa-level]\n"
                    "eval: {horizon: 20, end-factor: 3, agents: 2, life_cap: 25, "
                    "irrational: 0.5, respawn-slots: any, delay-done: 25, deterministic: true, "
                    "checkpoint: best, episodes: 1}\n")
    trial, = plan(load_preset(str(path)), str(root))
    assert Path(trial.steps[1].output).name == \
        "act-h20-ef3-n2-life25-irr0.5-any-delay25-sa-level-mean-best"
    res = oih("sweep", "table-6-1", "--scale", "full", "--dry-run", "--out", root)
    assert res.stdout.count("pending") == 15 and "--steps 1000000" in res.stdout


@pytest.mark.parametrize("text, key", [
    ("world: drive\ngrid: {scenario: [bottleneck], method: [ippo], seed: [0]}\n"
     "budget: 10\ntrian: {workers: 1}\n", "'trian'"),
    ("world: drive\ngrid: {scenario: [bottleneck], methd: [ippo], seed: [0]}\nbudget: 10\n",
     "'grid.methd'"),
    ("world: drive\ngrid: {scenario: [bottleneck], method: [ippo], seed: [0]}\nbudget: 10\n"
     "scales: {mini: {budgt: 5}}\n", "'scales.mini.budgt'"),
    ("world: drive\ngrid: {scenario: [bottleneck], method: [ippo], seed: [0]}\nbudget: 10\n"
     "scales: {mini: {grid: []}}\n", "'scales.mini.grid' is an empty list"),
    ("world: drive\ngrid: {scenario: [bottleneck], method: [ippo], seed: [0]}\nbudget: 10\n"
     "train: {seed: 3}\n", "train.seed"),
    ("world: drives\ngrid: {}\n", "'world'"),
    ("world: drive\ngrid: {scenario: [bottleneck], method: [ippo], seed: [0]}\nbudget: 10\n"
     "emotion: [act-calm]\n", "'act-calm'"),
    ("world: drive\ngrid: {scenario: [bottleneck], method: [ippo], seed: [0]}\nbudget: 10\n"
     "emotion: [off-stall]\n", "'off-stall'"),
    ("world: drive\ngrid: {scenario: [bottleneck], method: [ippo], seed: [0]}\nbudget: 10\n"
     "emotion: [act-]\n", "'act-'"),
    ("world: drive\ngrid: {scenario: [bottleneck], method: [ippo], seed: [0]}\nbudget: 10\n"
     "eval: {emotion-model: stall}\n", "eval.emotion-model"),
])
def test_malformed_preset_gets_one_line_naming_the_key(oih, tmp_path, text, key):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(PresetError, match=key.replace(".", r"\.")):
        load_preset(str(path))
    res = oih("sweep", path, "--out", tmp_path / "root")
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: preset") and key in lines[0]
    assert "Traceback" not in res.stderr and not (tmp_path / "root").exists()


def test_unknown_preset_and_scale(oih, tmp_path):
    res = oih("sweep", "table-9-9", "--out", tmp_path)
    assert res.returncode == 2 and "unknown preset 'table-9-9'" in res.stderr
    res = oih("sweep", "table-6-1", "--scale", "huge", "--out", tmp_path)
    assert res.returncode == 2 and "unknown scale 'huge'" in res.stderr


def test_sweep_completes_then_skips_and_a_failing_trial_does_not_stop_the_others(oih, tmp_path):
    root = tmp_path / "root"
    preset = rollout_preset(tmp_path, policies=("random", "bogus"), seeds=(0,))
    res = oih("sweep", preset, "--out", root, "--max-parallel", "2")
    assert res.returncode == 1
    assert "failed      t-intersection-bogus-s0" in res.stdout
    assert "unknown policy 'bogus'" in res.stdout  # the trial's own error line is reported
    assert "error: 1 trial(s) did not complete: t-intersection-bogus-s0 (failed)" in res.stderr
    good = root / "t-intersection-random-s0"
    assert json.loads((good / "run.json").read_text())["status"] == "complete"
    assert (good / "episodes.csv").is_file() and (good / "trajectories.csv").is_file()
    manifest = json.loads((root / "sweep.json").read_text())
    status = {t["name"]: t["status"] for t in manifest["trials"]}
    assert status == {"t-intersection-random-s0": "complete", "t-intersection-bogus-s0": "failed"}
    assert "oih drive rollout" in (root / "logs" / "t-intersection-bogus-s0.log").read_text()

    # without the failing trial, a second run starts nothing and touches nothing
    preset = rollout_preset(tmp_path, policies=("random",), seeds=(0,))
    before = (good / "run.json").stat().st_mtime_ns
    res = oih("sweep", preset, "--out", root)
    assert res.returncode == 0, res.stderr
    assert "1 already complete, 0 to run" in res.stdout and "start" not in res.stdout
    assert (good / "run.json").stat().st_mtime_ns == before


def test_killed_sweep_finishes_on_rerun_without_touching_completed_trials(oih, tmp_path):
    root = tmp_path / "root"
    preset = rollout_preset(tmp_path, seeds=(0, 1, 2), horizon=60, episodes=2)
    proc = subprocess.Popen([sys.executable, "-m", "cli.main", "sweep", str(preset), "--out",
                             str(root), "--max-parallel", "1"], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)
    first = root / "t-intersection-random-s0" / "run.json"
    deadline = time.time() + 90
    while time.time() < deadline:
        if first.is_file() and json.loads(first.read_text()).get("status") == "complete":
            break
        time.sleep(0.05)
    else:
        proc.kill()
        pytest.fail("the first trial did not complete")
    os.killpg(proc.pid, signal.SIGKILL)  # the sweep and its running command, no clean-up
    proc.wait()
    snapshot = first.read_bytes(), (first.parent / "episodes.csv").read_bytes()
    trials = plan(load_preset(str(preset)), root)
    assert trial_status(trials[0]) == "complete"
    assert [trial_status(t) for t in trials[1:]] != ["complete", "complete"]

    res = oih("sweep", preset, "--out", root, "--max-parallel", "1")
    assert res.returncode == 0, res.stdout + res.stderr
    assert "1 already complete, 2 to run" in res.stdout
    assert all(trial_status(t) == "complete" for t in trials)
    assert (first.read_bytes(), (first.parent / "episodes.csv").read_bytes()) == snapshot


def _fake_run(path: Path, status: str, checkpoint: bool = False) -> None:
    path.mkdir(parents=True)
    (path / "run.json").write_text(json.dumps({"status": status}))
    if checkpoint:
        (path / "checkpoints").mkdir()
        (path / "checkpoints" / "latest.pt").write_bytes(b"x")


def test_resume_commands_follow_the_run_directories(tmp_path):
    preset = load_preset("table-6-1", "mini")
    trial = plan(preset, tmp_path)[0]
    train, ev = trial.steps
    assert trial_status(trial) == "pending" and command_for(train) == train.args
    _fake_run(Path(train.output), "interrupted", checkpoint=True)
    assert command_for(train) == train.args + ["--resume"]
    assert trial_status(trial) == "interrupted"
    (Path(train.output) / "checkpoints" / "latest.pt").unlink()
    assert command_for(train) == train.args + ["--force"]  # killed before any checkpoint
    (Path(train.output) / "run.json").write_text(json.dumps({"status": "complete"}))
    assert command_for(train) is None
    _fake_run(Path(ev.output), "running")
    (Path(ev.output) / "episodes.csv").write_text("episode\n0\n")
    assert command_for(ev) == ev.args and not Path(ev.output).exists()  # redone from scratch


def test_sigterm_interrupts_the_running_commands_cleanly(tmp_path):
    root = tmp_path / "root"
    preset = rollout_preset(tmp_path, seeds=(0,), horizon=400, episodes=3)
    proc = subprocess.Popen([sys.executable, "-m", "cli.main", "sweep", str(preset), "--out",
                             str(root)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    run_json = root / "t-intersection-random-s0" / "run.json"
    deadline = time.time() + 60
    while not (run_json.is_file() and (run_json.parent / "episodes.csv").exists()) \
            and time.time() < deadline and proc.poll() is None:
        time.sleep(0.05)
    proc.send_signal(signal.SIGTERM)  # `kill PID`
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, out + err
    assert "run the same command again" in err
    assert json.loads(run_json.read_text())["status"] == "interrupted"
    manifest = json.loads((root / "sweep.json").read_text())
    assert manifest["trials"][0]["status"] == "interrupted"


def test_a_root_takes_evaluations_appended_to_its_trials_and_refuses_other_changes(tmp_path):
    from cli.sweeps.runner import Manifest, UserError, check_same_sweep

    def noise_preset(emotions, budget=20000):
        path = tmp_path / "noise.yaml"
        path.write_text("world: drive\ngrid: {scenario: [t-intersection], method: [ippo], "
                        f"seed: [0]}}\nbudget: {budget}\nemotion: {json.dumps(emotions)}\n")
        return load_preset(str(path))

    root = tmp_path / "root"
    first = noise_preset(["off", "act"])
    trials = plan(first, root)
    for step in trials[0].steps:
        _fake_run(Path(step.output), "complete")
    Manifest(root, first, trials, "local").update(trials[0].name, status="complete")
    more = noise_preset(["off", "act", "act-sa-level"])
    longer = plan(more, root)
    assert trial_status(longer[0]) == "partial"
    check_same_sweep(root, more, longer)  # only the new evaluation is to run
    assert [command_for(s) is None for s in longer[0].steps] == [True, True, True, False]
    for changed in (noise_preset(["act", "off"]), noise_preset(["off", "act"], budget=30000)):
        with pytest.raises(UserError, match="was run with other commands"):
            check_same_sweep(root, changed, plan(changed, root))


def test_a_root_is_not_reused_for_another_preset_or_changed_commands(oih, tmp_path):
    root = tmp_path / "root"
    assert oih("sweep", rollout_preset(tmp_path, seeds=(0,)), "--out", root).returncode == 0
    (tmp_path / "x").mkdir()  # the same preset name, another horizon
    changed = rollout_preset(tmp_path / "x", seeds=(0,), horizon=11)
    res = oih("sweep", changed, "--out", root)
    assert res.returncode == 2 and "was run with other commands" in res.stderr
    other = rollout_preset(tmp_path, seeds=(0,), name="other.yaml")
    res = oih("sweep", other, "--out", root)
    assert res.returncode == 2 and "holds the sweep tiny at scale any" in res.stderr


def test_the_small_drive_results_sweep_is_a_preset_file():
    path = Path(__file__).resolve().parents[2] / "docs" / "results" / "drive-small.yaml"
    trials = plan(load_preset(str(path)), "/r")
    assert len(trials) == 4 * 3 + 2 * 3  # T-intersection x 4 methods x 3 seeds, 2 x 3 x 1
    assert [s.args[-1] for s in trials[0].steps[1:]] == ["2"] * 3  # eval --workers 2
    assert {s.output.rsplit("/", 1)[-1] for s in trials[0].steps[1:]} == {"off", "obs", "act"}
