"""Shared test set-up: a session-wide cache, the `slow` marker (learning regressions and
sweeps over every scene: CI runs them, ``-m 'not slow'`` skips them while iterating), and
the two ways to run `oih`.

- ``oih(*args, timeout=600, **kw)`` runs the real entry point in a subprocess
  (``python -m cli.main``) and returns the ``subprocess.CompletedProcess``: use it where
  the test is about exit codes, stderr lines or files written by a separate process.
- ``oih_inprocess(*args)`` runs ``cli.main.main`` in this process and returns
  ``(exit_code, stdout, stderr)``: cheaper, for commands that need no process of their own.
"""

import os
import subprocess
import sys
import tempfile

import pytest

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
