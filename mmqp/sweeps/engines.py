"""Sweep engines: one run as a function that never raises, on a local process pool or as Ray tasks."""

from __future__ import annotations

import multiprocessing as mp
import signal
import sys
import time
import traceback
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from multiprocessing.connection import Connection, wait
from typing import Any

from ..errors import InvalidInputError
from ..simulation import METRIC_UNITS, simulate
from .spec import RunTask

ENGINES = ("local", "ray")

#: What a run returns: its metrics (None when it has none), ok, failures, wall_s, error, and
#: started_at (when it started, in [s] since the epoch, UTC, on the clock of the machine that
#: ran it).
Outcome = dict[str, Any]
RunFunction = Callable[[RunTask], Outcome]


def run_task(task: RunTask) -> Outcome:
    """Simulate one run; its metrics, verdict, wall time in [s] and error ("" if none).

    Never raises: an exception becomes the outcome's ``error`` (type, message and the last
    traceback line). With ``task.log_dir`` the run's ``Result.save`` goes there.
    """
    started_at, start = time.time(), time.perf_counter()
    try:
        result = simulate(task.scenario, solver=task.solver, backend=task.backend)
        if task.log_dir is not None:
            result.save(task.log_dir)
    except Exception as exc:
        where = traceback.extract_tb(exc.__traceback__)[-1]
        message = f"{type(exc).__name__}: {exc} ({where.filename}:{where.lineno})"
        return failed(message, time.perf_counter() - start)
    return {
        "metrics": {k: float(v) for k, v in result.metrics.items()},
        "ok": result.ok,
        "failures": "; ".join(result.failures),
        "wall_s": time.perf_counter() - start,
        "error": "",
        "started_at": started_at,
    }


def failed(error: str, wall_s: float) -> Outcome:
    """The outcome of a run that raised, died or ran out of time ``wall_s`` [s] after it
    started (now): no metrics, not ok."""
    return {
        "metrics": dict.fromkeys(METRIC_UNITS),
        "ok": False,
        "failures": "",
        "wall_s": wall_s,
        "error": error,
        "started_at": time.time() - wall_s,
    }


def time_limit_message(time_limit_s: float) -> str:
    """The error of a run stopped at its time limit."""
    return f"time limit {time_limit_s:g} s exceeded: run stopped"


def run(
    tasks: Sequence[RunTask],
    engine: str = "local",
    workers: int | None = None,
    time_limit_s: float = 600.0,
    address: str | None = None,
    function: RunFunction = run_task,
) -> Iterator[tuple[RunTask, Outcome]]:
    """Run ``tasks`` on ``engine``, yielding each with its outcome as it finishes (any order).

    Args:
        tasks: The runs.
        engine: ``"local"`` (a process pool) or ``"ray"``.
        workers: Parallel runs (local: processes, default the CPU count; Ray without an
            address: the CPUs of the local instance started, default the CPU count).
        time_limit_s: Wall-time limit of one run in [s]; a run over it is stopped and recorded.
        address: Ray only: the cluster to connect to (``"auto"``, ``"ray://host:10001"``).
        function: The run function (``run_task``; another one for tests).
    """
    check_engine(engine, workers, address)
    if engine == "ray":
        from .ray_engine import run_ray

        return run_ray(tasks, workers, time_limit_s, address, function)
    return run_local(tasks, workers or mp.cpu_count(), time_limit_s, function)


def check_engine(engine: str, workers: int | None, address: str | None) -> None:
    """Raise InvalidInputError for an unknown engine, workers < 1, or an address without Ray."""
    if engine not in ENGINES:
        raise InvalidInputError(f"engine must be one of {list(ENGINES)}, got {engine!r}")
    if workers is not None and (isinstance(workers, bool) or workers < 1):
        raise InvalidInputError(f"workers must be an integer >= 1, got {workers!r}")
    if address is not None and engine != "ray":
        raise InvalidInputError(f"address {address!r} is for the ray engine, not {engine!r}")


# ------------------------------------------------------------------------ local process pool
def _serve(conn: Connection, function: RunFunction) -> None:
    """A worker: run each task received until None (or the parent's end), on one BLAS thread."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
    one_thread()
    while True:
        try:
            task = conn.recv()
        except EOFError:
            return
        if task is None:
            return
        conn.send(function(task))


def one_thread() -> bool:
    """Limit this process's BLAS and OpenMP pools to one thread (threadpoolctl, in the
    ``sweep`` extra); False where threadpoolctl is missing.

    The pool runs one task per core, and a forked worker keeps numpy's own threads: on 2
    cores, 2 workers each running OpenBLAS on 2 threads made every run 32 % slower (a
    32-run sweep 89 s, against 72 s on one thread each; docs/sweeps.md). Ray does the same
    for its tasks (``OMP_NUM_THREADS=1``).
    """
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        return False
    threadpool_limits(1)
    return True


class _Worker:
    """A child process serving tasks over a pipe; its current task and when it started."""

    def __init__(self, context: Any, function: RunFunction) -> None:
        self.conn, child = context.Pipe()
        self.process = context.Process(target=_serve, args=(child, function), daemon=True)
        self.process.start()
        child.close()
        self.task: RunTask | None = None
        self.started = 0.0

    def submit(self, task: RunTask) -> None:
        self.task, self.started = task, time.perf_counter()
        self.conn.send(task)

    def stop(self) -> None:
        if self.process.is_alive():
            self.process.kill()
        self.process.join()
        self.conn.close()


def run_local(
    tasks: Sequence[RunTask], workers: int, time_limit_s: float, function: RunFunction = run_task
) -> Iterator[tuple[RunTask, Outcome]]:
    """The tasks on ``workers`` child processes, each run under ``time_limit_s`` [s].

    A worker whose run exceeds the limit is killed; a worker that dies (a crash, the OOM
    killer) is reported; either way the run becomes a failed outcome and a new worker takes
    the next task. Processes are forked where the platform allows it (the compiled kernels
    come along), else spawned.
    """
    method = (
        "fork" if "fork" in mp.get_all_start_methods() and sys.platform != "darwin" else "spawn"
    )
    context = mp.get_context(method)
    pending = deque(tasks)
    pool = [_Worker(context, function) for _ in range(min(workers, len(pending)))]
    try:
        while pending or any(w.task is not None for w in pool):
            for w in pool:
                if w.task is None and pending:
                    w.submit(pending.popleft())
            busy = [w for w in pool if w.task is not None]
            now = time.perf_counter()
            deadline = min(w.started + time_limit_s for w in busy)
            waitables = [w.conn for w in busy] + [w.process.sentinel for w in busy]
            wait(waitables, timeout=max(0.0, deadline - now))
            for i, w in enumerate(pool):
                if w.task is None:
                    continue
                collected = _collect(w, time_limit_s)
                if collected is None:
                    continue
                outcome, lost = collected
                task, w.task = w.task, None
                if lost:  # killed or dead: a fresh worker takes its place
                    w.stop()
                    pool[i] = _Worker(context, function)
                yield task, outcome
    finally:
        for w in pool:
            if w.task is None and w.process.is_alive():
                try:
                    w.conn.send(None)
                except OSError:
                    pass
            w.stop()


def _collect(worker: _Worker, time_limit_s: float) -> tuple[Outcome, bool] | None:
    """The worker's outcome and whether the worker is lost (died, or killed over the time
    limit); None while its run goes on."""
    elapsed = time.perf_counter() - worker.started
    if worker.conn.poll():
        try:
            outcome: Outcome = worker.conn.recv()
            return outcome, False
        except (EOFError, OSError):
            pass
    elif worker.process.is_alive():
        if elapsed < time_limit_s:
            return None
        return failed(time_limit_message(time_limit_s), elapsed), True
    worker.process.join(timeout=1.0)
    return failed(f"worker died (exit code {worker.process.exitcode})", elapsed), True
