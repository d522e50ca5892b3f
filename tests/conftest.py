"""Shared test set-up: a session-wide cache, the `slow` marker (learning regressions and
sweeps over every scene: CI runs them, ``-m 'not slow'`` skips them while iterating), and
the two ways to run `oih`.

- ``oih(*args, timeout=600, **kw)`` runs the real entry point in a subprocess
  (``python -m cli.main``) and returns the ``subprocess.CompletedProcess``: use it where
  the test is about exit codes, stderr lines or files written by a separate process.
- ``oih_inprocess(*args)`` runs ``cli.main.main`` in this process and returns
  ``(exit_code, stdout, stderr)``: cheaper, for commands that need no process of their own.
- ``oih_killed(*args, table=..., when=...)`` starts the same subprocess and kills it with
  SIGKILL (nothing of its own runs after that) once a CSV it writes has a row count `when`
  accepts: crash tests of the records.

Also for torch tests: ``one_thread`` (torch on one thread for the test, the previous count
restored after; modules use it with ``pytestmark = pytest.mark.usefixtures("one_thread")``),
``central_difference(f, p, idx, h)``, the finite difference gradient tests compare with, and
``assert_gradient_matches_central_differences``, which compares .grad entries with it.
"""

import os
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import pytest

if TYPE_CHECKING:
    import torch

# Keep built networks and caches of the test session out of the user's home cache, but
# share them across tests so netconvert runs once per network.
os.environ.setdefault("OIH_CACHE", os.path.join(tempfile.gettempdir(), "oih-test-cache"))
os.environ.setdefault("MPLBACKEND", "Agg")


def pytest_configure(config):
    config.addinivalue_line(
        "markers", "slow: a learning regression test or a sweep over every scene (minutes); CI "
                   "runs it, `-m 'not slow'` skips it while iterating")


def _run_oih(*args, timeout: float = 600, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "cli.main", *map(str, args)],
                          capture_output=True, text=True, timeout=timeout, **kw)


@pytest.fixture(scope="session")
def oih():
    """`oih ARGS...` in a subprocess; returns the CompletedProcess (text stdout/stderr)."""
    return _run_oih


def _data_lines(table: Path) -> int:
    try:
        return max(table.read_bytes().count(b"\n") - 1, 0)
    except OSError:
        return 0


def _run_killed(*args, table: Path, when: Callable[[int], bool], timeout: float = 120,
                **kw) -> int:
    with tempfile.TemporaryFile("w+") as err:  # a pipe nobody reads could block the run
        proc = subprocess.Popen([sys.executable, "-m", "cli.main", *map(str, args)],
                                stdout=subprocess.DEVNULL, stderr=err, text=True, **kw)
        try:
            deadline = time.monotonic() + timeout
            while not when(rows := _data_lines(Path(table))):
                if proc.poll() is not None:
                    err.seek(0)
                    raise AssertionError(f"oih ended ({proc.returncode}) before the kill at "
                                         f"{rows} rows: {err.read()[-2000:]}")
                if time.monotonic() > deadline:
                    raise AssertionError(f"{table} still has {rows} rows after {timeout} s")
                time.sleep(0.01)
            os.kill(proc.pid, signal.SIGKILL)
            assert proc.wait(timeout=30) == -signal.SIGKILL, proc.returncode
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
    return rows


@pytest.fixture(scope="session")
def oih_killed():
    """`oih ARGS...` in a subprocess, killed with SIGKILL as soon as `when(rows)` is true for
    the complete lines of `table` (polled every 10 ms); returns that row count. Other
    keywords go to subprocess.Popen."""
    return _run_killed


@pytest.fixture
def one_thread():
    """torch on one thread for the test (reproducible reductions, no contention for the
    shared cores); the previous thread count is restored afterwards."""
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


def _central_difference(f: Callable[[], float], p: "torch.Tensor", idx: tuple,
                        h: float) -> float:
    """(f(p + h·e_idx) − f(p − h·e_idx)) / 2h: d f / d p[idx], p perturbed in place and
    restored."""
    import torch

    old = p[idx].clone()
    values = []
    for step in (h, -h):
        with torch.no_grad():
            p[idx] = old + step
        values.append(f())
    with torch.no_grad():
        p[idx] = old
    return (values[0] - values[1]) / (2 * h)


@pytest.fixture(scope="session")
def central_difference() -> Callable[..., float]:
    """``central_difference(f, p, idx, h)``: (f(p + h·e_idx) − f(p − h·e_idx)) / 2h, the
    derivative of the float ``f()`` by the tensor entry ``p[idx]``, which is perturbed in
    place and restored."""
    return _central_difference


@pytest.fixture(scope="session")
def assert_gradient_matches_central_differences(central_difference):
    """``check(f, tensors, entries, h=1e-5, *, floor=1e-6, rel=1e-6, abs_tol=1e-9)``: for
    each ``(name, idx)`` of `entries`, the .grad of ``tensors[name][idx]`` left by the
    caller's ``f().backward()`` (no gradient counts as 0) equals, within ``pytest.approx(rel,
    abs_tol)``, the central difference of the scalar tensor ``f()``, and that difference is
    above `floor` in size (far above the tolerance: not 0 == 0), so a cut path fails.

    The defaults suit float64 with h = 1e-5 (the error near 1e-11); each test states its
    own where its derivatives or step differ."""
    def check(f, tensors: dict, entries, h: float = 1e-5, *, floor: float = 1e-6,
              rel: float = 1e-6, abs_tol: float = 1e-9) -> None:
        for name, idx in entries:
            p = tensors[name]
            fd = central_difference(lambda: f().item(), p, idx, h)
            assert abs(fd) > floor, (name, idx)
            grad = 0.0 if p.grad is None else p.grad[idx].item()
            assert grad == pytest.approx(fd, rel=rel, abs=abs_tol), (name, idx)

    return check


class TensorBoardEvents:
    """What a run's TensorBoard folder holds, read back for tests of training records."""

    @staticmethod
    def scalars(folder, tag) -> list[tuple[int, float]]:
        """(step, value) of `tag` as TensorBoard shows them (purged events left out)."""
        from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

        acc = EventAccumulator(str(folder))
        acc.Reload()
        return [(e.step, e.value) for e in acc.Scalars(tag)]

    @staticmethod
    def steps_on_disk(folder, tag) -> list[int]:
        """Every step of `tag` in the event files, purged or not."""
        from tensorboard.backend.event_processing.event_file_loader import EventFileLoader

        return [e.step for f in sorted(Path(folder).iterdir())
                for e in EventFileLoader(str(f)).Load()
                if e.HasField("summary") and any(v.tag == tag for v in e.summary.value)]


@pytest.fixture(scope="session")
def tb_events() -> TensorBoardEvents:
    """Readers of TensorBoard event folders: ``scalars`` and ``steps_on_disk``."""
    return TensorBoardEvents()


@pytest.fixture
def oih_inprocess(monkeypatch, capsys):
    """`oih ARGS...` through cli.main.main in this process; returns (code, out, err)."""
    from cli.main import main

    def run(*args) -> tuple[int, str, str]:
        monkeypatch.setattr(sys, "argv", ["oih", *map(str, args)])
        with pytest.raises(SystemExit) as exc:
            main()
        out = capsys.readouterr()
        return exc.value.code, out.out, out.err

    return run
