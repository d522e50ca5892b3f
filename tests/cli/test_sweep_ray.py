"""`oih sweep --backend ray` against a real local Ray instance (no mock): two trials, each a
Ray task whose worker runs the trial's `oih` command; run directories and records checked."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from cli.sweeps.preset import load_preset
from cli.sweeps.trials import plan, trial_status

pytest.importorskip("ray")


def test_ray_sweep_runs_every_trial_in_a_worker(oih, tmp_path):
    preset = tmp_path / "ray.yaml"
    preset.write_text("world: drive-rollout\ngrid: {scenario: [t-intersection], "
                      "policy: [random], seed: [0, 1]}\ntrain: {agents: 4, horizon: 10}\n")
    root = tmp_path / "root"
    res = oih("sweep", preset, "--out", root, "--backend", "ray", "--max-parallel", "2",
              timeout=240)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "2 trial(s) completed" in res.stdout
    trials = plan(load_preset(str(preset)), root)
    for trial in trials:
        assert trial_status(trial) == "complete"
        run = root / trial.name
        assert json.loads((run / "run.json").read_text())["seed"] == trial.values["seed"]
        episodes = (run / "episodes.csv").read_text().splitlines()
        assert episodes[0].startswith("episode,agent") and len(episodes) > 1
    manifest = json.loads((root / "sweep.json").read_text())
    assert manifest["backend"] == "ray"
    assert [t["status"] for t in manifest["trials"]] == ["complete", "complete"]
    # the same sweep again, still on Ray: nothing left to run
    again = oih("sweep", preset, "--out", root, "--backend", "ray", timeout=120)
    assert again.returncode == 0 and "2 already complete, 0 to run" in again.stdout


HEAD = """
import sys
import ray
ctx = ray.init(num_cpus=2, include_dashboard=False, object_store_memory=80 * 2**20)
print(ctx.address_info["gcs_address"], flush=True)
sys.stdin.read()  # the instance lives until the test closes stdin
"""


def test_ray_sweep_joins_an_existing_instance_through_address(oih, tmp_path):
    head = subprocess.Popen([sys.executable, "-c", HEAD], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        address = head.stdout.readline().strip()
        assert ":" in address, address  # this machine's Ray instance, host:port
        preset = tmp_path / "ray.yaml"
        preset.write_text("world: drive-rollout\ngrid: {scenario: [t-intersection], "
                          "policy: [random], seed: [3]}\ntrain: {agents: 4, horizon: 10}\n")
        root = tmp_path / "root"
        res = oih("sweep", preset, "--out", root, "--backend", "ray", "--address", address,
                  timeout=180)
        assert res.returncode == 0, res.stdout + res.stderr
        assert json.loads((root / "t-intersection-random-s3" / "run.json").read_text())[
            "status"] == "complete"
    finally:
        head.stdin.close()
        head.wait(timeout=60)


def test_stopping_a_ray_sweep_interrupts_its_commands_cleanly(tmp_path):
    import signal
    import time

    preset = tmp_path / "slow.yaml"
    preset.write_text("world: drive-rollout\ngrid: {scenario: [t-intersection], "
                      "policy: [random], seed: [0]}\n"
                      "train: {agents: 4, horizon: 800, episodes: 3}\n")
    root = tmp_path / "root"
    proc = subprocess.Popen([sys.executable, "-m", "cli.main", "sweep", str(preset), "--out",
                             str(root), "--backend", "ray"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    run_json = root / "t-intersection-random-s0" / "run.json"
    deadline = time.time() + 120
    while not run_json.is_file() and time.time() < deadline and proc.poll() is None:
        time.sleep(0.1)
    time.sleep(0.5)
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, out + err
    # the cancelled task passed SIGINT on to its command (Ray's workers block SIGINT)
    assert json.loads(run_json.read_text())["status"] == "interrupted"
    assert json.loads((root / "sweep.json").read_text())["trials"][0]["status"] == "interrupted"
