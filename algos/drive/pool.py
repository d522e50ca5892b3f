"""Rollout worker processes: one ``Collector`` (one libsumo simulation) per process.

libsumo allows one simulation per process, so parallel envs are processes (spawn start
method: no forked torch or SUMO state). ``workers=0`` runs one collector in the calling
process instead (debugging and tests). Parameters travel as numpy arrays.
"""

from __future__ import annotations

import multiprocessing as mp
import traceback
from typing import Any

import numpy as np
import torch

from algos.drive.workers import Collector, Fragment


def _worker_main(conn: Any, kwargs: dict) -> None:
    try:
        collector = Collector(**kwargs)
        conn.send(("ok", None))
    except ValueError as exc:  # a setting the env refuses: the user's error, one line
        conn.send(("invalid", (str(exc), traceback.format_exc())))
        return
    except BaseException:  # noqa: BLE001 - reported to the learner
        conn.send(("error", traceback.format_exc()))
        return
    try:
        while True:
            cmd, args = conn.recv()
            if cmd == "close":
                break
            try:
                if cmd == "collect":
                    params, lcf, steps = args
                    collector.load(params, lcf)
                    conn.send(("ok", collector.collect(steps)))
                elif cmd == "random":
                    conn.send(("ok", collector.random_steps(args)))
                elif cmd == "episodes":
                    params, seeds, deterministic, traj_every, lcf = args
                    collector.load(params, lcf)
                    conn.send(("ok", [collector.run_episode(s, deterministic, traj_every)
                                      for s in seeds]))
            except BaseException:  # noqa: BLE001
                conn.send(("error", traceback.format_exc()))
    except (EOFError, KeyboardInterrupt):
        pass
    finally:
        collector.close()


class WorkerError(RuntimeError):
    """A rollout worker failed; carries its traceback."""


class WorkerPool:
    """``n`` collector processes (or one in-process collector when ``n`` is 0)."""

    def __init__(self, n: int, kwargs_of: Any) -> None:
        self.local: Collector | None = None
        self.procs: list = []
        self.conns: list = []
        if n == 0:
            self.local = Collector(**kwargs_of(0))
            return
        ctx = mp.get_context("spawn")
        try:
            for w in range(n):
                parent, child = ctx.Pipe()
                proc = ctx.Process(target=_worker_main, args=(child, kwargs_of(w)), daemon=True)
                proc.start()
                child.close()  # the parent keeps one end: a dead worker then reads as EOF
                self.procs.append(proc)
                self.conns.append(parent)
            self._gather()
        except BaseException:
            self.close()
            raise

    @property
    def size(self) -> int:
        return 1 if self.local is not None else len(self.conns)

    def _gather(self) -> list:
        out = []
        errors = []
        invalid = []
        for conn in self.conns:
            try:
                status, value = conn.recv()
            except EOFError:
                status, value = "error", "worker process died"
            if status == "error":
                errors.append(value)
            elif status == "invalid":
                invalid.append(value)
            out.append(value)
        if invalid:  # as the in-process collector would raise it (OIH_DEBUG shows where)
            message, where = invalid[0]
            error = ValueError(message)
            error.add_note(f"in the rollout worker:\n{where}")
            raise error
        if errors:
            raise WorkerError(f"rollout worker failed:\n{errors[0]}")
        return out

    def request(self, params: dict[str, np.ndarray], lcf: tuple[float, float],
                steps_each: int) -> None:
        """Start collecting one fragment per worker with ``params`` (processes run while
        the caller learns); ``receive`` waits for them."""
        if self.local is not None:
            self.local.load(params, lcf)
            self._pending = [self.local.collect(steps_each)]
            return
        for conn in self.conns:
            conn.send(("collect", (params, lcf, steps_each)))

    def receive(self) -> list[Fragment]:
        if self.local is not None:
            out, self._pending = self._pending, []
            return out
        return self._gather()

    def random_steps(self, steps_each: int) -> list[tuple[int, float]]:
        """Every worker runs ``steps_each`` agent-steps with random actions, in parallel."""
        if self.local is not None:
            return [self.local.random_steps(steps_each)]
        for conn in self.conns:
            conn.send(("random", steps_each))
        return self._gather()

    def episodes(self, params: dict[str, np.ndarray], seeds_of: list[list[int]],
                 deterministic: bool, trajectory_every: int = 0,
                 lcf: tuple[float, float] = (0.0, 0.0)) -> list[list]:
        """Whole episodes; ``seeds_of[w]`` lists the reset seeds worker w runs; ``lcf``
        (μ, σ) is the LCF a CoPO actor observes (its mean, see ``Collector.run_episode``)."""
        if self.local is not None:
            self.local.load(params, lcf)
            return [[self.local.run_episode(s, deterministic, trajectory_every)
                     for s in seeds_of[0]]]
        for conn, seeds in zip(self.conns, seeds_of, strict=True):
            conn.send(("episodes", (params, seeds, deterministic, trajectory_every, lcf)))
        return self._gather()

    def close(self) -> None:
        if self.local is not None:
            self.local.close()
            self.local = None
        for conn in self.conns:
            try:
                conn.send(("close", None))
            except (OSError, BrokenPipeError):
                pass
        for proc in self.procs:
            proc.join(timeout=10)
            if proc.is_alive():
                proc.terminate()
                proc.join(timeout=5)
        self.procs, self.conns = [], []


def numpy_params(module: torch.nn.Module) -> dict[str, np.ndarray]:
    """A state dict as numpy arrays: pickles by value through a pipe (torch tensors would
    go through shared-memory file descriptors)."""
    return {k: v.detach().cpu().numpy().copy() for k, v in module.state_dict().items()}
