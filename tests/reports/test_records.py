"""The run-directory layer: the one atomic write, row counts, and cutting the records back
to a checkpoint's marks (CSVs exactly, TensorBoard through purge_step)."""

from __future__ import annotations

import hashlib
import os

import numpy as np
import pytest
import torch

from reports.records import RunDir, atomic_write, atomic_write_text

ROWS = [{"episode": i, "agent": f"a{i % 2}", "note": "x, \"y\"\nz" if i == 2 else "plain"}
        for i in range(6)]


def _run(tmp_path) -> RunDir:
    return RunDir.create(tmp_path / "run", world="drive", command="drive train", config={},
                         seed=0)


def test_atomic_write_replaces_whole_or_not_at_all(tmp_path):
    target = tmp_path / "f.json"
    atomic_write_text(target, "old")
    before = sorted(os.listdir(tmp_path))

    def half_then_fail(tmp):
        tmp.write_text("half")
        raise RuntimeError("disk full")

    with pytest.raises(RuntimeError, match="disk full"):
        atomic_write(target, half_then_fail)
    assert target.read_text() == "old"
    assert sorted(os.listdir(tmp_path)) == before, "no temp file or folder is left behind"
    atomic_write_text(target, "new")
    assert target.read_text() == "new" and sorted(os.listdir(tmp_path)) == before


def test_atomic_torch_save_bytes_depend_on_content_only(tmp_path):
    """torch.save names its archive after the file: the encoder's fingerprint (its sha1)
    must not change with the temp name of each write."""
    blob = {"w": torch.arange(4.0)}
    digests = set()
    for name in ("a", "b"):
        (tmp_path / name).mkdir()
        atomic_write(tmp_path / name / "encoder.pt", lambda tmp: torch.save(blob, tmp))
        digests.add(hashlib.sha1((tmp_path / name / "encoder.pt").read_bytes()).hexdigest())
    assert len(digests) == 1
    assert torch.equal(torch.load(tmp_path / "a" / "encoder.pt")["w"], blob["w"])


def test_atomic_write_to_an_open_file_keeps_numpy_names(tmp_path):
    def write(tmp):
        with tmp.open("wb") as fh:
            np.savez(fh, a=np.arange(3))

    atomic_write(tmp_path / "x.npz", write)
    assert sorted(os.listdir(tmp_path)) == ["x.npz"]
    with np.load(tmp_path / "x.npz") as data:
        assert list(data["a"]) == [0, 1, 2]


def test_rows_are_counted_on_disk_once_then_kept(tmp_path):
    run = _run(tmp_path)
    assert run.rows("episodes.csv") == 0
    run.append_rows("episodes.csv", ROWS[:4])
    run.append_rows("episodes.csv", ROWS[4:])
    assert run.rows("episodes.csv") == 6
    again = RunDir.open(run.path)  # a resumed process counts the file on disk
    assert again.rows("episodes.csv") == 6, "the quoted newline is inside one row"
    again.append_rows("episodes.csv", ROWS[:1])
    assert again.rows("episodes.csv") == 7
    assert run.marks(42) == {"rows": {"episodes.csv": 6, "progress.csv": 0,
                                      "trajectories.csv": 0}, "tb_step": 42}


def test_cut_back_keeps_exactly_what_the_marks_saw(tmp_path):
    run = _run(tmp_path)
    run.append_rows("episodes.csv", ROWS[:3])
    run.append_rows("progress.csv", [{"update": 1, "steps": 10}])
    marks = run.marks(10)
    kept = {n: (run.path / n).read_bytes() for n in ("episodes.csv", "progress.csv")}
    # the crashed run goes on: more rows, a new table, and half a row when it was killed
    run.append_rows("episodes.csv", ROWS[3:])
    run.append_rows("progress.csv", [{"update": 2, "steps": 20}])
    run.append_rows("trajectories.csv", [{"episode": 3, "x": 1.0}])
    with (run.path / "episodes.csv").open("a") as fh:
        fh.write("6,a0,tor")
    resumed = RunDir.open(run.path)
    assert resumed.cut_back(marks) == 11  # TensorBoard purges the steps after 10
    for name, data in kept.items():
        assert (run.path / name).read_bytes() == data, name
    assert not (run.path / "trajectories.csv").exists(), "a table the marks saw empty is gone"
    assert resumed.rows("episodes.csv") == 3 and resumed.marks(10) == marks
    assert resumed.cut_back(marks) == 11  # a resume that crashed is cut the same way
    assert (run.path / "episodes.csv").read_bytes() == kept["episodes.csv"]
    resumed.append_rows("episodes.csv", ROWS[3:4])
    frame = resumed.read_table("episodes.csv")
    assert list(frame["episode"]) == [0, 1, 2, 3] and frame["note"][2] == "x, \"y\"\nz"


def test_cut_back_never_adds_or_invents_rows(tmp_path):
    run = _run(tmp_path)
    run.append_rows("progress.csv", [{"update": 1}])
    data = (run.path / "progress.csv").read_bytes()
    run.cut_back({"rows": {"progress.csv": 5, "episodes.csv": 2}, "tb_step": 0})
    assert (run.path / "progress.csv").read_bytes() == data
    assert not (run.path / "episodes.csv").exists()


def test_a_crash_during_the_cut_loses_nothing(tmp_path, monkeypatch):
    run = _run(tmp_path)
    run.append_rows("episodes.csv", ROWS[:2])
    marks = run.marks(0)
    run.append_rows("episodes.csv", ROWS[2:])
    full = (run.path / "episodes.csv").read_bytes()

    def crash(*_args):
        raise KeyboardInterrupt

    monkeypatch.setattr(os, "replace", crash)
    with pytest.raises(KeyboardInterrupt):
        RunDir.open(run.path).cut_back(marks)
    assert (run.path / "episodes.csv").read_bytes() == full
    assert sorted(p.name for p in run.path.iterdir()) == ["episodes.csv", "run.json"]


def test_marks_by_column_for_checkpoints_without_marks(tmp_path):
    run = _run(tmp_path)
    run.append_rows("progress.csv", [{"update": u, "steps": 10 * u} for u in range(1, 7)])
    run.append_rows("episodes.csv", ROWS)
    with (run.path / "progress.csv").open("a") as fh:
        fh.write("7,7")  # torn: the crashed run's last row
    marks = run.marks_by_column({"progress.csv": ("update", 4), "episodes.csv": ("episode", 2),
                                 "trajectories.csv": ("episode", 2)}, tb_step=40)
    assert marks == {"rows": {"progress.csv": 4, "episodes.csv": 3}, "tb_step": 40}
    # a table without the column keeps all its rows
    assert run.marks_by_column({"episodes.csv": ("update", 0)}, 0)["rows"] == {}
    run.cut_back(marks)
    assert list(run.read_table("progress.csv")["update"]) == [1, 2, 3, 4]
    assert list(run.read_table("episodes.csv")["episode"]) == [0, 1, 2]


def test_purge_step_hides_the_events_a_crashed_run_logged_after_the_marks(tmp_path):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
    from torch.utils.tensorboard import SummaryWriter

    def crashed_run(folder):
        writer = SummaryWriter(str(folder))
        for step in (10, 20, 30):
            writer.add_scalar("loss", step, step)
        writer.close()
        # its file is the older one (names sort by time, then by a per-process counter)
        (events,) = folder.iterdir()
        events.rename(folder / "events.out.tfevents.0000000000.crashed")

    def resumed_run(folder, purge_step):
        writer = SummaryWriter(str(folder), purge_step=purge_step)
        writer.add_scalar("loss", -30.0, 30)
        writer.close()
        acc = EventAccumulator(str(folder))
        acc.Reload()
        return [(e.step, e.value) for e in acc.Scalars("loss")]

    run = _run(tmp_path)
    crashed_run(run.path / "tb")
    purge = RunDir.open(run.path).cut_back(run.marks(20))
    assert resumed_run(run.path / "tb", purge) == [(10, 10.0), (20, 20.0), (30, -30.0)]
    # without the purge step TensorBoard shows the crashed run's step 30 too
    crashed_run(tmp_path / "plain")
    assert [s for s, _ in resumed_run(tmp_path / "plain", None)] == [10, 20, 30, 30]


def test_one_clock():
    from cli.sweeps import runner
    from reports import records

    assert runner.utc_now is records.utc_now
