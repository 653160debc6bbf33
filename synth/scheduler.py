"""Running scene jobs: in this process, in worker processes, or as Ray tasks.

A job is ``job(index) -> result`` for one scene index; every backend runs many of them with
a per-job time limit and reports each outcome as a :class:`JobResult`. A job that raises,
whose worker process dies (a Blender crash) or that runs past its time limit is a failed
result; :func:`run_jobs` retries it ``retries`` times before giving up on it. Nothing here
knows about scenes or Blender: ``synth.render`` supplies the job.

Worker processes are started with ``spawn`` and live for many jobs (bpy import and start-up
are paid once per worker); a worker that crashed or was killed for a time-out is replaced.
"""

from __future__ import annotations

import multiprocessing
import os
import time
import traceback
from collections import deque
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from multiprocessing.connection import Connection, wait
from typing import Any

# Fault injection for tests of the crash and time-out paths: "INDEX:crash,INDEX:hang".
FAULT_ENV = "METALDEPTH_FAULT_SCENES"


@dataclass
class JobResult:
    """The outcome of one attempt at a job."""

    index: int
    value: Any = None
    error: str | None = None
    seconds: float = 0.0
    attempt: int = 1

    @property
    def ok(self) -> bool:
        return self.error is None


def _inject_fault(index: int) -> None:
    for item in filter(None, os.environ.get(FAULT_ENV, "").split(",")):
        k, kind = item.split(":")
        if int(k) == index:
            if kind == "crash":
                os.abort()  # like a segfaulting Blender: no exception, the process dies
            if kind == "hang":
                time.sleep(1e6)


def _call(job: Callable[[int], Any], index: int) -> JobResult:
    t0 = time.perf_counter()
    try:
        _inject_fault(index)
        return JobResult(index, value=job(index), seconds=time.perf_counter() - t0)
    except Exception as err:
        msg = "".join(traceback.format_exception_only(type(err), err)).strip()
        return JobResult(index, error=msg, seconds=time.perf_counter() - t0)


def _worker_main(conn: Connection, job: Callable[[int], Any]) -> None:
    while True:
        index = conn.recv()
        if index is None:
            return
        conn.send(_call(job, index))


class InlineBackend:
    """Runs jobs one after the other in this process (no time limit can be enforced)."""

    def __init__(self, job: Callable[[int], Any]):
        self.job = job
        self._done: list[JobResult] = []

    def free_slots(self) -> int:
        return 0 if self._done else 1  # report each result before running the next job

    def busy(self) -> bool:
        return bool(self._done)

    def submit(self, index: int) -> None:
        self._done.append(_call(self.job, index))

    def wait(self, timeout: float) -> list[JobResult]:
        done, self._done = self._done, []
        return done

    def close(self) -> None:
        pass


@dataclass
class _Worker:
    proc: Any
    conn: Connection
    index: int | None = None
    started: float = 0.0


class ProcessBackend:
    """``workers`` long-lived spawned processes, one job each at a time, with a time limit."""

    def __init__(self, job: Callable[[int], Any], workers: int, timeout_s: float):
        self.job = job
        self.timeout_s = timeout_s
        self.ctx = multiprocessing.get_context("spawn")
        self.workers = [self._start() for _ in range(workers)]

    def _start(self) -> _Worker:
        parent, child = self.ctx.Pipe()
        proc = self.ctx.Process(target=_worker_main, args=(child, self.job), daemon=True)
        proc.start()
        child.close()
        return _Worker(proc, parent)

    def free_slots(self) -> int:
        return sum(w.index is None for w in self.workers)

    def busy(self) -> bool:
        return any(w.index is not None for w in self.workers)

    def submit(self, index: int) -> None:
        w = next(w for w in self.workers if w.index is None)
        w.index, w.started = index, time.perf_counter()
        w.conn.send(index)

    def _replace(self, w: _Worker) -> None:
        if w.proc.is_alive():
            w.proc.kill()
        w.proc.join(5)
        w.conn.close()
        self.workers[self.workers.index(w)] = self._start()

    def wait(self, timeout: float) -> list[JobResult]:
        active = [w for w in self.workers if w.index is not None]
        if not active:
            return []
        ready = set(wait([w.conn for w in active] + [w.proc.sentinel for w in active], timeout))
        results = []
        now = time.perf_counter()
        for w in active:
            if w.conn in ready:
                try:
                    results.append(w.conn.recv())
                    w.index = None
                    continue
                except (EOFError, OSError):
                    pass  # the worker died while answering
            if w.conn in ready or w.proc.sentinel in ready:
                w.proc.join(5)
                code = w.proc.exitcode
                results.append(
                    JobResult(
                        w.index,
                        error=f"worker process died (exit code {code}): Blender "
                        "crashed or was killed",
                        seconds=now - w.started,
                    )  # fmt: skip
                )
                self._replace(w)
            elif now - w.started > self.timeout_s:
                results.append(
                    JobResult(
                        w.index,
                        error=f"timed out after {self.timeout_s:.0f} s",
                        seconds=now - w.started,
                    )  # fmt: skip
                )
                self._replace(w)
        return results

    def close(self) -> None:
        for w in self.workers:
            try:
                w.conn.send(None)
            except (BrokenPipeError, OSError):
                pass
        for w in self.workers:
            w.proc.join(10)
            if w.proc.is_alive():
                w.proc.kill()


class RayBackend:
    """One Ray task per job on a local (``address="auto"``) or existing cluster; the one Ray
    runner of the project (scene renders, and ``model ablate --ray``'s training runs).

    The dataset folder must be on a file system that every Ray node sees. ``gpus_per_task``
    GPUs are reserved per task (Ray sets ``CUDA_VISIBLE_DEVICES`` in it). A Ray instance this
    backend started is shut down by :meth:`close`; one already running is left as it is.
    """

    def __init__(self, job: Callable[[int], Any], address: str, slots: int, cpus_per_task: float,
                 timeout_s: float, gpus_per_task: float = 0.0):  # fmt: skip
        import ray

        self.ray = ray
        self.started = not ray.is_initialized()
        if self.started:
            if address == "auto":
                ray.init(num_cpus=max(1, int(slots * cpus_per_task)), include_dashboard=False,
                         log_to_driver=False)  # fmt: skip
            else:
                ray.init(address=address, log_to_driver=False)
        self.remote = ray.remote(num_cpus=cpus_per_task, num_gpus=gpus_per_task, max_retries=0)(
            _call
        )
        self.job_ref = ray.put(job)
        self.slots = slots
        self.timeout_s = timeout_s
        self.running: dict[Any, tuple[int, float]] = {}

    def free_slots(self) -> int:
        return self.slots - len(self.running)

    def busy(self) -> bool:
        return bool(self.running)

    def submit(self, index: int) -> None:
        self.running[self.remote.remote(self.job_ref, index)] = (index, time.perf_counter())

    def wait(self, timeout: float) -> list[JobResult]:
        if not self.running:
            return []
        ready, _ = self.ray.wait(list(self.running), num_returns=1, timeout=timeout)
        results = []
        for ref in ready:
            index, started = self.running.pop(ref)
            try:
                results.append(self.ray.get(ref))
            except Exception as err:  # the task's worker died
                msg = f"Ray task failed: {type(err).__name__}: {str(err).splitlines()[0]}"
                results.append(JobResult(index, error=msg, seconds=time.perf_counter() - started))
        now = time.perf_counter()
        for ref, (index, started) in list(self.running.items()):
            if now - started > self.timeout_s:
                self.ray.cancel(ref, force=True)
                del self.running[ref]
                results.append(JobResult(index, error=f"timed out after {self.timeout_s:.0f} s",
                                         seconds=now - started))  # fmt: skip
        return results

    def close(self) -> None:
        if self.started:
            self.ray.shutdown()


def run_jobs(backend, indices: list[int], retries: int = 1) -> Iterator[JobResult]:
    """Run every index on ``backend``; yield each final result (success, or last failure).

    A failed attempt is retried up to ``retries`` times; the failures that are retried are
    yielded too, with ``attempt`` set, and can be told apart by ``attempt <= retries``.
    """
    pending = deque((k, 1) for k in indices)
    attempts: dict[int, int] = {}
    try:
        while pending or backend.busy():
            while pending and backend.free_slots() > 0:
                k, attempt = pending.popleft()
                attempts[k] = attempt
                backend.submit(k)
            for res in backend.wait(timeout=0.5):
                res.attempt = attempts[res.index]
                if not res.ok and res.attempt <= retries:
                    pending.append((res.index, res.attempt + 1))
                yield res
    finally:
        backend.close()
