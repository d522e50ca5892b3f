"""Crash-true records of `oih nav train`: a run killed with SIGKILL after progress rows its
last checkpoint did not see, then resumed with --resume, has the records of a run that
stopped at that checkpoint and was resumed: no progress row or TensorBoard step twice.

A resumed run does not equal an uninterrupted one (the envs draw new episode seeds and the
LSTM states start afresh, see `algos.nav.train`), so the reference is the clean stop at the
checkpoint, built in this process from the killed run's own config. latest.pt is written
after the update that passes a multiple of 24 episodes; 2 envs and 5-step rollouts keep
updates small, so rows fall between checkpoints."""

from __future__ import annotations

import dataclasses

import pandas as pd

from algos.checkpoint import load_checkpoint
from algos.nav.train import _records_of, config_from_dict, train
from reports.records import RunDir

LOG, VAL = 6, 24  # a progress row every 6 episodes, latest.pt every 24 (4 rows)
ROWS_PER_CHECKPOINT = VAL // LOG
TIMING = ["wall_s", "fps"]


def _args(world, out, budget):
    return ("nav", "train", "--method", "a3c", "--seed", "3", "--budget", f"{budget}episodes",
            "--workers", "0", "--envs", "2", "--rollout", "5", "--rooms", "bathroom",
            "--scenes", "1", "--val-scenes", "21",
            "--val-every", VAL, "--val-episodes", "2", "--log-every", LOG, "--resolution", "32",
            "--cache-dir", world["cache"], "--prior", world["prior"], "--out", out)


def test_sigkill_then_resume_leaves_every_record_once(oih, oih_killed, tb_events, world,
                                                      tmp_path):
    out = tmp_path / "killed"
    # kill two rows after a checkpoint: the first of them is in TensorBoard too (a row's
    # events are written before the next row)
    seen = oih_killed(*_args(world, out, 5000), table=out / "progress.csv",
                      when=lambda rows: rows > ROWS_PER_CHECKPOINT
                      and rows % ROWS_PER_CHECKPOINT == 2)
    ckpt = load_checkpoint(out / "checkpoints" / "latest.pt")
    done, frames = ckpt["counters"]["episodes"], ckpt["counters"]["frames"]
    assert done >= VAL and seen > done // LOG == ckpt["records"]["rows"]["progress.csv"]
    tag = "charts/return"  # logged on every row (losses only after a gradient step)
    assert max(tb_events.steps_on_disk(out / "tb", tag)) > frames, "the kill left events to purge"
    assert RunDir.open(out).status == "running", "nothing ran after SIGKILL"
    # a checkpoint from before checkpoints held marks is cut the same, by its counters
    assert _records_of({"counters": ckpt["counters"]}, RunDir.open(out)) == \
        {"rows": {"progress.csv": done // LOG}, "tb_step": ckpt["records"]["tb_step"]}

    total = (seen + 2) * LOG
    res = oih(*_args(world, out, total), "--resume")
    assert res.returncode == 0, res.stderr
    prog = pd.read_csv(out / "progress.csv")
    final = RunDir.open(out).meta["episodes"]
    assert final >= total and list(prog["episodes"]) == list(range(LOG, final + 1, LOG))
    assert prog["frames"].is_monotonic_increasing and prog["frames"].is_unique
    tb = tb_events.scalars(out / "tb", tag)
    assert [s for s, _ in tb] == list(prog["frames"])
    assert [v for _, v in tb] == list(prog["return"].astype("float32"))

    # the same records as a run that stopped cleanly at the checkpoint, then resumed
    cfg = config_from_dict(RunDir.open(out).config)
    ref = tmp_path / "clean"
    train(dataclasses.replace(cfg, budget=f"{done}episodes"), ref)
    train(dataclasses.replace(cfg, budget=f"{total}episodes"), ref, resume=True)
    pd.testing.assert_frame_equal(prog.drop(columns=TIMING),
                                  pd.read_csv(ref / "progress.csv").drop(columns=TIMING),
                                  check_exact=True)
