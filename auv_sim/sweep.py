"""Sweeps: many independent tasks (Monte Carlo chunks, suite rows, comparison cells) on this machine's
cores or on a Dask cluster.

The Monte Carlo, the suite and the law comparison hand their work to a :class:`Runner` as a list of
picklable arguments of one module-level function; it gives the results back in the order of the work,
whichever worker finished first. Where the work goes (``--jobs`` and ``--dask``):

* no ``--dask``: in process, as before (one task after another with ``--jobs 1``, else a
  ``ProcessPoolExecutor`` of ``--jobs`` processes);
* ``--dask local[:WORKERS]``: a ``distributed.LocalCluster`` of WORKERS processes (default: one per core),
  one thread each (the kernels hold the core; a second thread would only wait), started for the sweep and
  closed after it;
* ``--dask tcp://HOST:PORT``: an existing scheduler (``dask scheduler`` on one host, ``dask worker
  tcp://HOST:8786`` on each, or dask-jobqueue on Slurm or PBS; docs/distributed.md). Every worker needs
  this package installed, the same version.

A worker that dies mid-task (killed, out of memory, its host gone) loses only the task it held: the Dask
scheduler runs that task again on another worker (up to its ``distributed.scheduler.allowed-failures``,
3 by default), and a task it gave up on (``KilledWorker``) is submitted again here, up to
:data:`RESUBMITS` times. :attr:`Runner.retried` counts every such second run, from the scheduler's own
record of the tasks its dead workers held, so the summaries can say how many there were. A task that
raises (a bad config, a bug) is not retried: its exception ends the sweep, as in process.
"""

from __future__ import annotations

import logging
import os
import re
import sys
import uuid
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

from auv_formation.errors import ConfigError

RESUBMITS = 2
"""How often a task the scheduler gave up on (``KilledWorker``: its workers died under it) is submitted again."""

DASK_HELP = (
    "run the sweep on Dask: local[:WORKERS] starts a LocalCluster on this machine (default one worker per "
    "core), tcp://HOST:PORT uses a running scheduler (docs/distributed.md)"
)


@dataclass(frozen=True)
class DaskTarget:
    """Where ``--dask`` sends a sweep: a local cluster of ``workers`` processes, or the scheduler at ``address``."""

    address: str | None = None
    workers: int = 0

    @property
    def local(self) -> bool:
        return self.address is None

    def __str__(self) -> str:
        return f"local:{self.workers}" if self.local else self.address


def parse_dask(value: str | None) -> DaskTarget | None:
    """``--dask``'s value as a :class:`DaskTarget` (None: no Dask); a bad value is one ConfigError line."""
    if value is None:
        return None
    m = re.fullmatch(r"local(?::(\d+))?", value.strip())
    if m:
        workers = int(m.group(1)) if m.group(1) else (os.cpu_count() or 1)
        if workers < 1:
            raise ConfigError(f"--dask {value}: a local cluster needs at least one worker, e.g. --dask local:2")
        return DaskTarget(workers=workers)
    if re.fullmatch(r"(tcp|tls)://[^\s/:]+:\d+", value.strip()):
        return DaskTarget(address=value.strip())
    raise ConfigError(
        f"--dask {value!r}: need local, local:WORKERS (e.g. local:2) or a scheduler's address tcp://HOST:PORT "
        "(e.g. tcp://10.0.0.5:8786)"
    )


class Runner:
    """Runs :meth:`map`'s tasks where :func:`parse_dask` and ``jobs`` say; a context manager that starts and
    stops the Dask client (and local cluster) around a sweep.

    ``tasks``: how many tasks it ran; ``retried``: how many of those ran a second (third ...) time because a
    worker died under them; ``where``: one phrase for the command's header line.
    """

    def __init__(self, dask: DaskTarget | None = None, jobs: int = 1, timeout_s: float | None = None) -> None:
        if jobs < 0:
            raise ConfigError(f"--jobs {jobs}: need 0 (one per core) or more")
        self.dask = dask
        self.jobs = jobs or (os.cpu_count() or 1)
        self.timeout_s = timeout_s  # (Dask: a sweep not done by then raises TimeoutError; the tests bound theirs)
        self.tasks = 0
        self.retried = 0
        self._client = None
        self._cluster = None

    @property
    def where(self) -> str:
        if self.dask is None:
            return "in process" if self.jobs == 1 else f"{self.jobs} local processes"
        return f"Dask {self.dask}"

    def __enter__(self) -> Runner:
        if self.dask is not None:
            self._connect()
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        for part in (self._client, self._cluster):
            if part is not None:
                part.close()
        self._client = self._cluster = None

    def _connect(self) -> None:
        from distributed import Client, LocalCluster  # (dask[distributed]: imported when a sweep asks for it)

        if self.dask.local:
            self._cluster = LocalCluster(
                n_workers=self.dask.workers,
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
                silence_logs=logging.ERROR,
            )
            self._client = Client(self._cluster)
        else:
            try:
                self._client = Client(self.dask.address, timeout=10)
            except OSError as exc:
                raise ConfigError(
                    f"--dask {self.dask.address}: no Dask scheduler answers there ({exc}); start one with "
                    "`dask scheduler` and its workers with `dask worker ADDRESS`, or use --dask local"
                ) from None

    def map(
        self,
        fn: Callable,
        work: Sequence,
        sizes: Sequence[float] | None = None,
        done: Callable[[int, object], None] | None = None,
    ) -> list:
        """``[fn(w) for w in work]``, run where this runner runs, the biggest ``sizes`` first (so that the
        sweep does not end waiting on one big task); ``done(i, result)`` is called as each task finishes."""
        order = sorted(range(len(work)), key=lambda i: -sizes[i]) if sizes is not None else list(range(len(work)))
        self.tasks += len(work)
        if self._client is not None:
            return self._dask_map(fn, work, order, done)
        results: dict[int, object] = {}
        if self.jobs == 1 or len(work) == 1:
            for i in order:
                results[i] = fn(work[i])
                if done:
                    done(i, results[i])
        else:
            with ProcessPoolExecutor(min(self.jobs, len(work))) as pool:
                futures = {i: pool.submit(fn, work[i]) for i in order}
                for i in order:
                    results[i] = futures[i].result()
                    if done:
                        done(i, results[i])
        return [results[i] for i in range(len(work))]

    def _dask_map(self, fn: Callable, work: Sequence, order: list[int], done) -> list:
        from distributed import KilledWorker, as_completed

        tag = uuid.uuid4().hex[:8]
        name = getattr(fn, "__name__", "task").strip("_")

        def submit(i: int, attempt: int):
            return self._client.submit(fn, work[i], key=f"{name}-{tag}-{i}-{attempt}", pure=False)

        index, attempts, held, given_up = {}, dict.fromkeys(order, 0), [], set()
        for i in order:
            f = submit(i, 0)
            index[f.key] = i
            held.append(f)
        results: dict[int, object] = {}
        pending = as_completed(list(held), timeout=self.timeout_s)
        for future in pending:
            i = index[future.key]
            try:
                results[i] = future.result()
            except KilledWorker:
                if attempts[i] >= RESUBMITS:
                    raise
                attempts[i] += 1
                self.retried += 1
                given_up.add(future.key)
                again = submit(i, attempts[i])
                index[again.key] = i
                held.append(again)
                pending.add(again)
                continue
            if done:
                done(i, results[i])
        # A task the scheduler gave up on counts the death that ended it too, which it did not run again after.
        reruns = _reruns(self._client, [f.key for f in held])
        self.retried += sum(n - (key in given_up) for key, n in reruns.items())
        del held
        return [results[i] for i in range(len(work))]


def _reruns(client, keys: list[str]) -> dict[str, int]:
    """How often the scheduler ran each of ``keys`` again because the worker holding it died (its tasks'
    ``suspicious`` counts), asked while the client still holds the keys."""

    def count(dask_scheduler, keys):  # (local: cloudpickle sends it by value, the scheduler need not import us)
        tasks = dask_scheduler.tasks
        return {k: tasks[k].suspicious for k in keys if k in tasks and tasks[k].suspicious}

    try:
        return client.run_on_scheduler(count, keys=keys)
    except Exception as exc:  # an older or locked-down scheduler: the count is then only the resubmissions
        print(f"warning: the Dask scheduler did not say which tasks it ran again ({exc})", file=sys.stderr)
        return {}


def chunks(n: int, size: int) -> list[range]:
    """``range(n)`` cut into consecutive ranges of at most ``size`` (the last one shorter)."""
    if size < 1:
        raise ConfigError(f"--chunk-runs {size}: need at least 1 run per task")
    return [range(a, min(n, a + size)) for a in range(0, n, size)]
