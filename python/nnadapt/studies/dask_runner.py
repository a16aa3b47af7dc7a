"""The Dask side of studies and tuning: a cluster (a ``LocalCluster`` on this
machine, or an existing scheduler), tasks kept few in flight so the driver's
memory stays flat, and the tasks themselves (run on the workers)."""

from __future__ import annotations

import contextlib
import logging
import os
import shlex
import shutil
import tempfile
import threading
import time
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator, Sequence

import numpy as np

from nnadapt import interrupts
from nnadapt.exceptions import ConfigError, OutputError, SimulationDiverged


def check_scheduler(address: str) -> str | None:
    """Why ``address`` is not a scheduler address this command can use (``tcp://HOST:PORT``), or None.
    Dask's own parsing answers ``tcp://``, ``tcp://[::1`` or ``inproc://x`` with tracebacks, and
    ``tls://`` needs certificates this command has no option for."""
    import ipaddress
    import re

    want = f"expected an address tcp://HOST:PORT (e.g. tcp://10.0.0.5:8786), got {address!r}"
    m = re.fullmatch(r"([A-Za-z][A-Za-z0-9+.-]*)://(.*)", address)
    if not m:
        return want
    scheme, rest = m.group(1).lower(), m.group(2)
    if scheme == "tls":
        return f"TLS schedulers need certificates, which nnadapt has no option for; {want}"
    if scheme != "tcp":
        return f"the scheme {scheme!r} is not supported; {want}"
    m = re.fullmatch(r"(\[[^\]/]*\]|[^:/\[\]@?#\s]+):(\d{1,5})", rest)
    if not m:
        return want
    host, port = m.group(1), int(m.group(2))
    if host.startswith("["):
        try:
            ipaddress.IPv6Address(host[1:-1])
        except ValueError:
            return f"{host} is not an IPv6 address; {want}"
    if not 1 <= port <= 65535:
        return f"the port must be in 1 ... 65535; {want}"
    return None


@contextlib.contextmanager
def cluster(scheduler: str | None, workers: int | None, local_directory: "Path | None" = None, *,
            task_modules: tuple[str, ...] = ()) -> Iterator[Any]:
    """A ``distributed.Client``: on ``scheduler`` (``tcp://host:port``) if given, else on a
    ``LocalCluster`` of ``workers`` single-threaded processes (default: one per core) on
    127.0.0.1, dashboard off, its scratch space in a temporary folder of ``local_directory``;
    each worker imports ``task_modules`` (the modules whose functions the tasks run) before the first task."""
    import distributed

    # Signals held for the cluster's whole life (interrupts.deferred): acted on between two calls into
    # Dask (bounded_map's wait, the progress updates), and after the start, which does not clean up
    # after an exception in the middle of it.
    with interrupts.deferred():
        if scheduler:
            with distributed.Client(scheduler, timeout="20s") as client:
                client.run(_warm, task_modules)
                interrupts.check()
                yield client
            return
        yield from _local_cluster(workers, local_directory, task_modules)


def _local_cluster(workers: int | None, local_directory: "Path | None", task_modules: tuple[str, ...]) -> Iterator[Any]:
    import multiprocessing.spawn

    import dask
    import distributed

    n = workers or os.cpu_count() or 1
    # The workers' scratch space inside the output folder (nothing is written outside it), removed after:
    # Dask's "temporary-directory" (its lock files, dask-scratch-space/) too, else it is $TMPDIR's.
    scratch = Path(tempfile.mkdtemp(prefix=".dask-", dir=local_directory or None))
    python = multiprocessing.spawn.get_executable()
    lc = None
    try:
        # Ctrl-C in a terminal signals the whole process group; only the driver acts on it (it stops the
        # workers in order). The workers start through a two-line shell script that ignores SIGINT and
        # execs Python: an ignored signal stays ignored across exec, so they never see it, from their first
        # instruction on, also when Dask restarts one; the driver's own handler is never switched off.
        wrapper = scratch / "python"
        wrapper.write_text(f"#!/bin/sh\ntrap '' INT\nexec {shlex.quote(os.fsdecode(python))} \"$@\"\n")
        wrapper.chmod(0o755)
        if _runs(wrapper):  # not on a file system mounted noexec (then the workers see Ctrl-C too)
            multiprocessing.spawn.set_executable(str(wrapper))
        # Quieter servers: the event-loop tick (every 20 ms, on every server) and the workers' sampling
        # profiler (every 10 ms, for a dashboard that is off) slowed the runs by ≈ 4 % on 2 cores
        # (docs/performance.md). Also handed to each Nanny itself, so that a worker it restarts keeps them
        # (its copy of the global config loses the nested values when this block ends).
        quiet = {"distributed.admin.tick.interval": "1s", "distributed.worker.profile.enabled": False}
        with dask.config.set({"temporary-directory": str(scratch), **quiet}):
            # No dashboard; the scheduler's small HTTP server (health checks) on a free port of 127.0.0.1.
            lc = distributed.LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                                          dashboard_address=None, silence_logs=logging.CRITICAL,
                                          local_directory=str(scratch), config=quiet,
                                          scheduler_kwargs={"dashboard": False, "dashboard_address": "127.0.0.1:0"})
            interrupts.check()  # a Ctrl-C or SIGTERM while the cluster started: acted on now that it can be stopped
            with lc, distributed.Client(lc) as client:
                client.run(_warm, task_modules)
                interrupts.check()
                yield client
    finally:
        multiprocessing.spawn.set_executable(python)
        if lc is not None and lc.status.name not in ("closed", "closing"):
            lc.close()
        shutil.rmtree(scratch, ignore_errors=True)


def _runs(exe: Path) -> bool:
    import subprocess

    try:
        return subprocess.run([str(exe), "-c", "pass"], capture_output=True, timeout=30).returncode == 0
    except (OSError, subprocess.SubprocessError):
        return False


def _warm(modules: tuple[str, ...]) -> None:
    """Imports the core and the caller's task code (by module name) on a worker once, before the first
    task is timed or waited for."""
    import importlib

    import nnadapt  # noqa: F401

    for m in modules:
        importlib.import_module(m)


def nworkers(client) -> int:
    return max(1, sum(w.get("nthreads", 1) for w in client.scheduler_info(n_workers=-1)["workers"].values()))


def bounded_map(client, fn: Callable, payload: Any, jobs: Iterable[Any], *, in_flight: int) -> Iterator[tuple[Any, Any]]:
    """Submits ``fn(payload, job)`` for each job with at most ``in_flight`` pending and yields
    ``(job, result)`` as each completes; Dask reruns a task whose worker died, and a task that still
    fails yields ``(job, the exception)``. The payload travels with each task (a few kB), not scattered:
    scattered data dies with its worker."""
    import distributed

    jobs = iter(jobs)
    data = payload
    pending = distributed.as_completed()
    keys: dict[str, Any] = {}

    def submit() -> bool:
        job = next(jobs, None)
        if job is None:
            return False
        f = client.submit(fn, data, job, pure=False, retries=3)
        keys[f.key] = job
        pending.add(f)
        return True

    for _ in range(in_flight):
        if not submit():
            break
    stop, gone = threading.Event(), threading.Event()
    watchdog = threading.Thread(target=_watch_workers, args=(client, pending, stop, gone), daemon=True)
    watchdog.start()
    try:
        while (f := _next_done(pending, gone)) is not None:
            job = keys.pop(f.key)
            try:
                result = _result(f, gone)
            except _Lost:
                break
            except Exception as e:  # noqa: BLE001 -- the study goes on; the caller reports the lost task
                result = e
            yield job, result
            del f
            submit()
    finally:
        stop.set()
        for f in list(pending.futures):
            f.cancel()
    if gone.is_set():
        raise ClusterLost(f"the Dask cluster has had no workers for {no_workers_s():.0f} s; the tasks in flight were "
                          "cancelled (rerun the same command when it has workers)")


def _next_done(pending, gone: threading.Event):
    """The next completed future of ``pending`` (a ``distributed.as_completed``), or None when none is
    left or the workers are gone. Waits in steps of 50 ms, acting on a held signal between them
    (:func:`nnadapt.interrupts.check`): the signals are held while the cluster lives."""
    wake = getattr(pending, "thread_condition", None)  # notified as each future completes
    while not pending.has_ready():
        interrupts.check()
        if gone.is_set() or pending.is_empty():
            return None
        if wake is None:
            time.sleep(0.05)
        else:
            with wake:
                wake.wait(timeout=0.05)
    return None if gone.is_set() else next(pending)


class _Lost(Exception):
    """The workers went while a finished task's result was being fetched."""


def _result(f, gone: threading.Event):
    """``f.result()``, waited for in steps of 1 s, between which a held signal is acted on and a lost
    cluster ends the wait (:class:`_Lost`). A task whose worker died after it finished but before its
    result was fetched is run again, and that needs a worker: without the steps the wait never ends."""
    while True:
        interrupts.check()
        try:
            return f.result(timeout=1.0)
        except TimeoutError:
            if f.status == "error":  # the task's own TimeoutError
                raise
            if gone.is_set():
                f.cancel()
                raise _Lost from None


class ClusterLost(OutputError):
    """The cluster has had no workers for too long: the work cannot go on (exit 1)."""


def no_workers_s() -> float:
    """How long a cluster may have no workers before the work stops: 120 s (Dask would wait forever,
    as for an autoscaler); NNADAPT_NO_WORKERS_S sets it."""
    try:
        return max(1.0, float(os.environ.get("NNADAPT_NO_WORKERS_S", "120")))
    except ValueError:
        return 120.0


def _watch_workers(client, pending, stop: threading.Event, gone: threading.Event) -> None:
    """Every 2 s: if the scheduler has had no workers for ``no_workers_s()``, set ``gone`` and cancel
    what is pending, which ends the wait of :func:`bounded_map`."""
    since = None
    while not stop.wait(2.0):
        try:
            n = len(client.scheduler_info(n_workers=-1)["workers"])
        except Exception:  # noqa: BLE001 - a scheduler that does not answer is judged on the next look
            continue
        if n:
            since = None
            continue
        since = since or time.monotonic()
        if time.monotonic() - since >= no_workers_s():
            gone.set()
            for f in list(pending.futures):
                f.cancel()
            return


# --- tasks (run on workers) -------------------------------------------------


def run_batch(scenarios: Sequence, *, trace: bool = False) -> tuple[list[tuple[str, str, object]], float]:
    """Runs scenarios through the core's batch runner on one thread. Returns, per scenario,
    ``(status, message, Result or None)`` (status ``ok``, ``diverged`` or ``invalid``) and the wall time."""
    from nnadapt.api import simulate_many

    t0 = time.perf_counter()
    out: list[tuple[str, str, object]] = [("", "", None)] * len(scenarios)
    valid = []
    for i, sc in enumerate(scenarios):
        if isinstance(sc, Exception):
            out[i] = ("invalid", str(sc), None)
            continue
        try:
            sc.check()  # one invalid scenario would refuse the whole batch
            valid.append(i)
        except ConfigError as e:
            out[i] = ("invalid", str(e), None)
    results = simulate_many([scenarios[i] for i in valid], trace=trace, threads=1, raise_on_failure=False)
    for i, r in zip(valid, results):
        out[i] = ("diverged", str(r), None) if isinstance(r, SimulationDiverged) else ("ok", "", r)
    return out, time.perf_counter() - t0


def metric_columns(metrics: dict[str, object]) -> list[tuple[str, str, int | None]]:
    """``(column, metric, element)`` for every metric: per-joint ones as ``name_1``, ``name_2`` …"""
    cols = []
    for k, v in metrics.items():
        if isinstance(v, np.ndarray):
            cols += [(f"{k}_{j + 1}", k, j) for j in range(v.size)]
        else:
            cols.append((k, k, None))
    return cols


def metric_value(metrics: dict[str, object] | None, name: str, element: int | None) -> float | bool | None:
    if metrics is None or name not in metrics:
        return None
    v = metrics[name]
    if element is not None:
        v = np.asarray(v).ravel()
        return float(v[element]) if element < v.size else None
    if v is None or isinstance(v, bool):
        return v
    return float(v) if isinstance(v, (int, float)) else None
