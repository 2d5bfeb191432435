"""The Ray engine: the sweep's run function as Ray tasks, each under the per-run time limit."""

from __future__ import annotations

import logging
import os
import re
import signal
import time
from collections.abc import Iterator, Sequence
from typing import Any

from ..errors import MmqpError
from .engines import Outcome, RunFunction, failed, time_limit_message
from .spec import RunTask

#: Time in [s] the driver waits beyond a run's limit, counted from its submission, before it
#: cancels the task: a cold worker's start (importing mmqp, Ray's own start) on a busy node.
STARTUP_GRACE_S = 60.0


#: Ray settings for a local instance this engine starts, unless the environment sets them: no
#: task-event history, metrics or event statistics (nothing a sweep reads; on a small machine
#: their reporting competes with the runs for the cores). Read by Ray's processes at start.
QUIET_CONTROL_PLANE = {
    "RAY_task_events_report_interval_ms": "0",
    "RAY_enable_metrics_collection": "0",
    "RAY_event_stats": "0",
    "RAY_USAGE_STATS_ENABLED": "0",
}


def quiet_control_plane(environ: dict[str, str] | None = None) -> dict[str, str]:
    """Set :data:`QUIET_CONTROL_PLANE` in ``environ`` (default ``os.environ``) where it has no
    value yet; return the settings that were added."""
    env = os.environ if environ is None else environ
    added = {k: v for k, v in QUIET_CONTROL_PLANE.items() if k not in env}
    env.update(added)
    return added


def _ray() -> Any:
    try:
        import ray
    except ImportError as exc:
        raise MmqpError(
            "the ray engine needs Ray: pip install 'mmqp[ray]' (or pip install ray)"
        ) from exc
    return ray


def run_ray(
    tasks: Sequence[RunTask],
    workers: int | None,
    time_limit_s: float,
    address: str | None,
    function: RunFunction,
) -> Iterator[tuple[RunTask, Outcome]]:
    """The tasks as Ray tasks (one CPU each), yielded with their outcomes as they finish.

    Connects to ``address`` if given, else starts a local Ray instance of ``workers`` CPUs
    (default: the CPU count); an instance that was already initialised (a notebook's) is
    used as it is. Only what this call initialised is shut down. Each worker first imports
    mmqp (a warm-up task per slot). At most ``workers`` (default: the cluster's CPUs) tasks
    are in flight. The time limit is counted by the worker from the moment the run starts
    there (its own ``SIGALRM``), so that a cold worker replacing a lost one does not eat into
    it; the driver cancels a task (killing its worker) that has not answered
    :data:`STARTUP_GRACE_S` after that. A task over its limit, whose worker died or that
    raised is reported: each becomes a failed outcome.
    """
    if address is None:
        quiet_control_plane()  # before Ray is imported: its configuration reads them then
    ray = _ray()
    started = not ray.is_initialized()
    if started:
        options: dict[str, Any] = {"logging_level": logging.WARNING, "log_to_driver": False}
        if address is None:
            options |= {"num_cpus": workers or os.cpu_count(), "include_dashboard": False}
        ray.init(address=address, **options)
    try:
        slots = workers or max(1, int(ray.cluster_resources().get("CPU", 1)))
        remote = ray.remote(num_cpus=1, max_retries=0)(_limited(function, time_limit_s))
        # Each worker imports mmqp (and loads its compiled kernels) once, before the first
        # run's time limit starts counting.
        ray.get([ray.remote(num_cpus=1)(_ready).remote() for _ in range(min(slots, len(tasks)))])
        yield from _drive(ray, remote, list(tasks), slots, time_limit_s)
    finally:
        if started:
            ray.shutdown()


class _TimeLimitExceeded(BaseException):
    """Raised in a worker by its own alarm (a BaseException: the run function's
    ``except Exception`` does not swallow it)."""


def _limited(function: RunFunction, time_limit_s: float) -> RunFunction:
    """``function`` stopped by a ``SIGALRM`` ``time_limit_s`` after it starts on the worker.

    Where no alarm can be set (not the worker's main thread, no SIGALRM on the platform) the
    run goes on and the driver's backstop stops it.
    """

    def run(task: RunTask) -> Outcome:
        start = time.perf_counter()

        def alarm(signum: int, frame: Any) -> None:
            raise _TimeLimitExceeded

        try:
            previous = signal.signal(signal.SIGALRM, alarm)
        except (AttributeError, ValueError):
            return function(task)
        try:
            signal.setitimer(signal.ITIMER_REAL, time_limit_s)
            return function(task)
        except _TimeLimitExceeded:
            return failed(time_limit_message(time_limit_s), time.perf_counter() - start)
        finally:
            signal.setitimer(signal.ITIMER_REAL, 0.0)
            signal.signal(signal.SIGALRM, previous)

    return run


def _ready() -> bool:
    """A warm-up task: mmqp imported on the worker."""
    from .. import simulation  # noqa: F401

    return True


def _drive(
    ray: Any, remote: Any, tasks: list[RunTask], slots: int, time_limit_s: float
) -> Iterator[tuple[RunTask, Outcome]]:
    pending = list(reversed(tasks))
    flight: dict[Any, tuple[RunTask, float]] = {}
    try:
        while pending or flight:
            while pending and len(flight) < slots:
                task = pending.pop()
                flight[remote.remote(task)] = (task, time.perf_counter())
            backstop = time_limit_s + STARTUP_GRACE_S
            deadline = min(start + backstop for _, start in flight.values())
            timeout = max(0.0, deadline - time.perf_counter())
            done, _ = ray.wait(list(flight), num_returns=1, timeout=timeout)
            for ref in done:
                task, start = flight.pop(ref)
                yield task, _result(ray, ref, time.perf_counter() - start)
            now = time.perf_counter()
            for ref, (task, start) in list(flight.items()):
                if now - start >= backstop:
                    ray.cancel(ref, force=True)
                    del flight[ref]
                    message = f"{time_limit_message(time_limit_s)} (the worker did not answer)"
                    yield task, failed(message, now - start)
    finally:
        for ref in flight:
            ray.cancel(ref, force=True)


def _result(ray: Any, ref: Any, elapsed: float) -> Outcome:
    try:
        outcome: Outcome = ray.get(ref)
        return outcome
    except ray.exceptions.RayTaskError as exc:  # the function raised, or did not import there
        cause = getattr(exc, "cause", None) or exc
        return failed(f"task error on the worker: {type(cause).__name__}: {_line(cause)}", elapsed)
    except Exception as exc:  # the worker crashed, its node was lost, ...: recorded, never lost
        return failed(f"worker died: {type(exc).__name__}: {_line(exc)}", elapsed)


def _line(exc: BaseException) -> str:
    """The first line of an exception's message, without terminal colour codes."""
    text = re.sub(r"\x1b\[[0-9;]*m", "", str(exc)).strip()
    return text.splitlines()[0] if text else ""
