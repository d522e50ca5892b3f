"""Crash-true records of `oih drive train`: a run killed with SIGKILL after updates its last
checkpoint did not see, then resumed with --resume, has the records of a run that stopped
at that checkpoint and was resumed: no update, (episode, agent) row or TensorBoard step
twice.

A resumed run does not equal an uninterrupted one (the env episodes running at the
checkpoint restart with new seeds, see `algos.drive.train.train`), so the reference is the
clean stop at the checkpoint, built in this process from the killed run's own config. The
trainer's records depend on torch's thread count when the policy is initialised (before
training sets one thread), so every process here runs with one thread from the start."""

from __future__ import annotations

import dataclasses
import os

import pandas as pd

from algos.checkpoint import load_checkpoint
from algos.drive.train import _records_of, config_from_dict, train
from reports.records import RunDir

BATCH, EVERY = 512, 3
ARGS = ("drive", "train", "--scenario", "bottleneck", "--agents", "4", "--horizon", "30",
        "--end-factor", "2", "--batch", BATCH, "--workers", "0", "--checkpoint-every", EVERY,
        "--seed", "3")
TIMING = ["wall_s", "fps", "rollout_s", "learn_s"]
ONE_THREAD = {**os.environ, "OMP_NUM_THREADS": "1"}


def test_sigkill_then_resume_leaves_every_record_once(oih, oih_killed, tb_events, tmp_path,
                                                      one_thread):
    out = tmp_path / "killed"
    # kill two updates after a checkpoint (one every 3 updates, about 0.5 s each): the first
    # of them is in TensorBoard too (its events are written before the next progress row)
    seen = oih_killed(*ARGS, "--steps", 100 * BATCH, "--out", out, table=out / "progress.csv",
                      when=lambda rows: rows > EVERY and rows % EVERY == 2, env=ONE_THREAD)
    ckpt = load_checkpoint(out / "checkpoints" / "latest.pt")
    done = ckpt["counters"]["update"]
    marks = ckpt["records"]["rows"]
    assert done % EVERY == 0 and seen > done == marks["progress.csv"]
    episodes_at_kill = len(pd.read_csv(out / "episodes.csv"))
    assert episodes_at_kill > marks["episodes.csv"], "the kill left rows to cut"
    tag = "losses/policy_loss"
    assert max(tb_events.steps_on_disk(out / "tb", tag)) > ckpt["counters"]["steps"], \
        "the kill left TensorBoard events to purge"
    assert RunDir.open(out).status == "running", "nothing ran after SIGKILL"
    # a checkpoint from before checkpoints held marks is cut the same, by its counters
    legacy = _records_of({"counters": ckpt["counters"]}, RunDir.open(out))
    assert legacy == {"rows": {n: marks[n] for n in ("progress.csv", "episodes.csv")},
                      "tb_step": ckpt["records"]["tb_step"]}

    total = (seen + 2) * BATCH
    res = oih(*ARGS, "--steps", total, "--out", out, "--resume", env=ONE_THREAD)
    assert res.returncode == 0, res.stderr
    prog, eps = pd.read_csv(out / "progress.csv"), pd.read_csv(out / "episodes.csv")
    assert list(prog["update"]) == list(range(1, seen + 3))
    assert prog["steps"].is_monotonic_increasing and prog["steps"].is_unique
    assert not eps.duplicated(["episode", "agent"]).any()
    assert eps["episode"].is_monotonic_increasing
    # TensorBoard: one event per update, the resumed run's (the crashed run's are purged)
    tb = tb_events.scalars(out / "tb", tag)
    assert [s for s, _ in tb] == list(prog["steps"])
    assert [v for _, v in tb] == list(prog["policy_loss"].astype("float32"))

    # the same records as a run that stopped cleanly at the checkpoint, then resumed
    cfg = config_from_dict(RunDir.open(out).config)
    ref = tmp_path / "clean"
    train(dataclasses.replace(cfg, steps=done * BATCH), ref)
    train(dataclasses.replace(cfg, steps=total), ref, resume=True)
    ref_prog = pd.read_csv(ref / "progress.csv")
    pd.testing.assert_frame_equal(prog.drop(columns=TIMING), ref_prog.drop(columns=TIMING),
                                  check_exact=True)
    pd.testing.assert_frame_equal(eps, pd.read_csv(ref / "episodes.csv"), check_exact=True)
