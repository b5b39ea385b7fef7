"""Where a sweep's runs go: this process, a local process pool, or a Dask distributed cluster.

Runs travel in chunks (a task is a list of run indices), so that the
per-task overhead is paid once per chunk; a worker keeps the sweep it was
sent (parsed once) and the compiled kernels warm between chunks. A worker
gets the sweep as plain data (the base scenario inlined), so it needs no
file of the caller's. Rows depend only on the run index, so every engine
and any number of workers give the same rows.
"""

from __future__ import annotations

import hashlib
import json
import math
import multiprocessing
import os
import signal
from collections.abc import Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool

from refmrac_ros.errors import ConfigError, SweepError
from refmrac_ros.sweep.runner import run_case
from refmrac_ros.sweep.spec import SweepSpec, sweep_from_dict

#: Most and fewest runs per chunk.
MAX_CHUNK = 100
MIN_CHUNK = 4
#: A chunk is at most this fraction of the runs left per worker: chunks shrink towards the end, so that
#: the workers finish together (guided self-scheduling) while the first chunks stay large.
CHUNK_SHARE = 4

_SPECS: dict[str, SweepSpec] = {}      # in a worker: the sweeps it has been sent, by digest


def chunks(runs: list[int], workers: int) -> list[list[int]]:
    """``runs`` cut into chunks in order, each ``1 / (CHUNK_SHARE workers)`` of the runs left, within
    :data:`MIN_CHUNK` .. :data:`MAX_CHUNK`.
    """
    out = []
    i = 0
    while i < len(runs):
        size = min(MAX_CHUNK, max(MIN_CHUNK, math.ceil((len(runs) - i) / (CHUNK_SHARE * workers))))
        out.append(runs[i:i + size])
        i += size
    return out


def _spec_of(portable: dict) -> SweepSpec:
    key = hashlib.sha256(json.dumps(portable, sort_keys=True, default=str).encode()).hexdigest()
    spec = _SPECS.get(key)
    if spec is None:
        spec = _SPECS[key] = sweep_from_dict(portable)
    return spec


def run_chunk(portable: dict, runs: list[int]) -> list[dict]:
    """The rows of ``runs`` of the sweep ``portable`` (:meth:`SweepSpec.portable`); what a worker runs."""
    spec = _spec_of(portable)
    return [run_case(spec, i)[0] for i in runs]


def _warm(spec: SweepSpec) -> None:
    """Compile (or load) the simulator's kernels in this process, before the pool forks."""
    from refmrac_ros.core.simulate import simulate

    sc = spec.base
    simulate(sc.make_leader(), sc.make_plant(), sc.make_controller(), 2)


#: How often a local pool whose worker died is started again (the lost chunks resubmitted) before the sweep stops.
MAX_POOL_RESTARTS = 3


def _ignore_sigint() -> None:
    # Ctrl-C goes to the whole process group: the parent stops the workers itself (with SIGTERM).
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    _die_with_parent()


def _die_with_parent() -> None:
    """Linux: SIGTERM to this worker when the sweep's process dies (a ``kill -9`` of it leaves no worker behind)."""
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGTERM)      # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


class LocalEngine:
    """``workers`` processes of this machine (1: this process, no pool)."""

    def __init__(self, workers: int) -> None:
        self.workers = workers
        self.restarts = 0
        self.pool: ProcessPoolExecutor | None = None
        self.name = f"local, {workers} worker{'s' if workers > 1 else ''}"

    def run(self, spec: SweepSpec, todo: list[list[int]]) -> Iterator[list[dict]]:
        """Rows of each chunk of ``todo``, as each finishes."""
        portable = spec.portable()
        if self.workers == 1:
            for c in todo:
                yield run_chunk(portable, c)
            return
        # fork: the workers start at once with this process's imports and compiled kernels.
        _warm(spec)
        ctx = multiprocessing.get_context("fork" if os.name == "posix" else "spawn")
        left = list(todo)
        for restart in range(MAX_POOL_RESTARTS + 1):
            self.pool = ProcessPoolExecutor(self.workers, mp_context=ctx, initializer=_ignore_sigint)
            pending: dict[Future, list[int]] = {self.pool.submit(run_chunk, portable, c): c for c in left}
            lost: list[list[int]] = []
            while pending:
                done, _ = wait(pending, return_when=FIRST_COMPLETED)
                for f in done:
                    chunk = pending.pop(f)
                    try:
                        rows = f.result()
                    except BrokenProcessPool:       # a worker died (killed, out of memory): run its chunk again
                        lost.append(chunk)
                        continue
                    yield rows
            self.close()
            if not lost:
                return
            left = lost
            self.restarts = restart + 1
        raise SweepError(f"a worker process died {MAX_POOL_RESTARTS + 1} times (killed, or out of memory); "
                         f"{sum(len(c) for c in left)} runs not done")

    def close(self) -> None:
        """Stop the pool (chunks still running are dropped)."""
        if self.pool is not None:
            for p in list(getattr(self.pool, "_processes", {}).values()):
                p.terminate()           # an interrupted sweep: chunks in flight are dropped
            self.pool.shutdown(wait=True, cancel_futures=True)
            self.pool = None


def _probe(address: str, timeout: float) -> None:
    """Connect to ``address`` and ask it who it is, all within ``timeout`` s: a scheduler that accepts and never
    answers, or answers something that is not a Dask scheduler, raises here instead of hanging the client.
    """
    import asyncio

    from distributed.comm import connect

    async def ask() -> None:
        comm = await asyncio.wait_for(connect(address, timeout=timeout), timeout)
        try:
            await asyncio.wait_for(comm.write({"op": "identity", "reply": True}), timeout)
            reply = await asyncio.wait_for(comm.read(), timeout)
        finally:
            comm.abort()
        if not isinstance(reply, dict) or reply.get("type") != "Scheduler":
            raise ValueError("not a Dask scheduler")

    asyncio.run(ask())


class DaskEngine:
    """A Dask distributed scheduler at ``address`` (``tcp://host:port``) and its workers."""

    def __init__(self, address: str, timeout: float = 20.0) -> None:
        try:
            import dask
            from distributed import Client
        except ImportError:
            raise ConfigError("--scheduler", "needs the dask and distributed packages") from None
        # Every connection and handshake within ``timeout``: a scheduler that accepts and never answers, or
        # answers junk, is one line, not a hang or a traceback.
        self._config = dask.config.set({"distributed.comm.timeouts.connect": f"{timeout:g}s",
                                        "distributed.comm.timeouts.tcp": f"{3 * timeout:g}s"})
        self.address = address
        try:
            _probe(address, timeout)
            self.client = Client(address, timeout=timeout)
            workers = self.client.scheduler_info().get("workers", {})
        except Exception as exc:       # noqa: BLE001 - whatever the far end sent, one line
            raise ConfigError("--scheduler", f"cannot reach the Dask scheduler at {address} "
                                             f"({exc.__class__.__name__})") from None
        self.workers = max(1, sum(int(w.get("nthreads", 1)) for w in workers.values()))
        self.name = f"dask at {address}, {len(workers)} workers"

    def run(self, spec: SweepSpec, todo: list[list[int]]) -> Iterator[list[dict]]:
        """Rows of each chunk of ``todo``, as each finishes on the cluster."""
        from distributed import as_completed

        try:
            portable = self.client.scatter(spec.portable(), broadcast=True)
            futures = [self.client.submit(run_chunk, portable, c, pure=False) for c in todo]
            self._futures = futures
            for f in as_completed(futures):
                rows = f.result()
                yield rows
        except (KeyboardInterrupt, GeneratorExit):
            raise
        except Exception as exc:       # noqa: BLE001 - the scheduler or a worker lost
            raise SweepError(f"lost the Dask scheduler at {self.address} ({exc.__class__.__name__})") from None

    def close(self) -> None:
        """Cancel what is still queued and disconnect (the cluster keeps running)."""
        import contextlib

        if getattr(self, "_closed", False):
            return
        self._closed = True
        futures = getattr(self, "_futures", [])
        with contextlib.suppress(Exception):
            if futures:
                self.client.cancel(futures)
        with contextlib.suppress(Exception):
            self.client.close(timeout=5)
        self._config.__exit__(None, None, None)
