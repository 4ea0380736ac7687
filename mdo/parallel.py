"""One executor interface for evaluating many candidates: serial, local processes, MPI; and `run_tasks`, the
one for whole tasks (runs of a study, trade points) on the same three. Every worker process they start caps
its BLAS thread pools first (`mdo.blas_threads`).

`map_batch(fn, X)` splits the rows of X into one contiguous chunk per worker,
calls `fn(chunk)` (which returns one row of results per row of the chunk) and
returns the rows in the original order on every caller.

- `SerialExecutor`: fn(X) in this process.
- `ProcessExecutor`: chunks go to a pool of local processes (fn must be picklable).
- `MPIExecutor`: every rank holds its own copy of the model; ranks are split into
  groups of `procs_per_model` (colour = rank % n_groups, as OpenMDAO's population
  drivers do); each group evaluates its chunk and the results are all-gathered,
  so every rank sees the whole generation and the algorithm stays in lock-step.
"""
from __future__ import annotations

import signal
from concurrent.futures import ProcessPoolExecutor
from typing import Callable, Protocol

import numpy as np

from mdo.blas_threads import limit_blas_threads


class Executor(Protocol):
    n_workers: int

    def map_batch(self, fn: Callable[[np.ndarray], np.ndarray], x: np.ndarray) -> np.ndarray: ...


def split_rows(n: int, parts: int) -> list[slice]:
    """Contiguous, nearly equal slices of range(n), one per part (some may be empty)."""
    edges = np.linspace(0, n, parts + 1).round().astype(int)
    return [slice(edges[i], edges[i + 1]) for i in range(parts)]


class SerialExecutor:
    n_workers = 1

    def map_batch(self, fn, x):
        return np.asarray(fn(x))


class ProcessExecutor:
    def __init__(self, n_workers: int = 2):
        self.n_workers = int(n_workers)
        self._pool = ProcessPoolExecutor(max_workers=self.n_workers, initializer=limit_blas_threads)

    def map_batch(self, fn, x):
        chunks = [x[s] for s in split_rows(len(x), self.n_workers) if s.stop > s.start]
        return np.concatenate([np.asarray(r) for r in self._pool.map(fn, chunks)])

    def close(self) -> None:
        self._pool.shutdown()


def split_for_population(procs_per_model: int = 1, comm=None):
    """(population communicator, model communicator) for running one model copy per group of ranks.

    Build the problem on the model communicator (`om.Problem(comm=model_comm)`) and
    give the population communicator to the driver: OpenMDAO then sees a serial
    (or `procs_per_model`-wide) model and needs no PETSc, while the driver spreads
    each generation over the groups. The colour rule matches `MPIExecutor`.
    """
    if comm is None:
        from mpi4py import MPI

        comm = MPI.COMM_WORLD
    if comm.size % procs_per_model:
        raise ValueError(f"{comm.size} MPI processes cannot be split into groups of "
                         f"procs_per_model = {procs_per_model}")
    n_groups = comm.size // procs_per_model
    return comm, comm.Split(comm.rank % n_groups)


class MPIExecutor:
    """Groups of ranks share a model; `comm` is the full (problem-level) communicator."""

    def __init__(self, comm, procs_per_model: int = 1):
        if comm.size % procs_per_model:
            raise ValueError(f"{comm.size} MPI processes cannot be split into groups of "
                             f"procs_per_model = {procs_per_model}")
        self.comm = comm
        self.n_workers = comm.size // procs_per_model
        self.color = comm.rank % self.n_workers
        self.is_group_root = comm.rank < self.n_workers

    def map_batch(self, fn, x):
        s = split_rows(len(x), self.n_workers)[self.color]
        local = np.asarray(fn(x[s])) if s.stop > s.start else None
        pieces = self.comm.allgather((s.start, local) if self.is_group_root else None)
        rows = sorted((p for p in pieces if p is not None and p[1] is not None), key=lambda p: p[0])
        return np.concatenate([r for _, r in rows]) if rows else np.empty(0)


EXECUTORS = ("serial", "local", "mpi")
MPI_INSTALL = "pip install spaceplane-mdo[mpi]"


def mpi_pool_executor(max_workers: int | None = None):
    """An mpi4py.futures.MPIPoolExecutor; InputError saying how to install the `mpi` extra without mpi4py.

    Under `mpiexec -n N python -m mpi4py.futures -m mdo.cli ...` the pool is the N - 1 ranks other than the
    one running the command; otherwise mpi4py spawns `max_workers` processes (MPI_Comm_spawn)."""
    try:
        from mpi4py.futures import MPIPoolExecutor
    except ImportError as err:
        from mdo.errors import InputError

        raise InputError(f"the MPI executor needs mpi4py and an MPI library, which do not import here ({err}); "
                         f"install the extra: {MPI_INSTALL}", key="--executor") from None
    return MPIPoolExecutor(max_workers=max_workers, initializer=limit_blas_threads)


def run_tasks(fn: Callable, tasks: list, workers: int = 1, on_result: Callable | None = None,
              executor: str = "local") -> list:
    """fn(task) for every task, serially (executor "serial", or "local" with workers == 1), on `workers` local
    processes ("local"), or on the ranks of an MPI pool ("mpi", mpi4py.futures: the pool's size is the MPI
    job's, `workers` caps it only when mpi4py spawns the workers itself); on_result(task, result) is called in
    this process as each one finishes (so finished work can be saved at once).

    A task whose fn raises gives that exception as its result; a task whose local worker process dies gives a
    `WorkerDied` and the pool is replaced for the tasks still to run: one bad task never ends the others (an
    MPI rank that dies ends the MPI job: MPI's rule; finished results are saved, a resume continues).
    Results come back in the order of `tasks` whatever the order they finished in.
    """
    results: list = [None] * len(tasks)

    def done(i, r):
        results[i] = r
        if on_result is not None:
            on_result(tasks[i], r)

    if executor not in EXECUTORS:
        raise ValueError(f"executor must be one of {EXECUTORS}, found {executor!r}")
    if executor == "mpi":
        if tasks:
            _run_mpi(fn, tasks, workers, done)
        return results
    if workers <= 1 or executor == "serial":
        for i, t in enumerate(tasks):
            try:
                r = fn(t)
            except (KeyboardInterrupt, SystemExit):
                raise
            except Exception as err:  # recorded as the task's failure
                r = err
            done(i, r)
        return results
    import multiprocessing as mp
    from concurrent.futures import FIRST_COMPLETED, wait
    from concurrent.futures.process import BrokenProcessPool

    pending = list(range(len(tasks)))
    ctx = mp.get_context("spawn")  # a clean interpreter per worker: no inherited threads or open FMUs
    while pending:
        pool = ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=limit_blas_threads)
        futs = {}
        try:
            for i in pending:
                futs[pool.submit(fn, tasks[i])] = i
            todo = set(futs)
            while todo:
                finished, todo = wait(todo, return_when=FIRST_COMPLETED)
                for f in finished:
                    i = futs[f]
                    try:
                        done(i, f.result())
                    except BrokenProcessPool:
                        raise
                    except Exception as err:
                        done(i, err)
                    pending.remove(i)
        except BrokenProcessPool:
            # the pool cannot tell which task killed it: run the unfinished ones alone, one by one, until the
            # culprit is found (it dies again and is recorded); then go back to running them side by side
            while pending:
                i = pending[0]
                with ProcessPoolExecutor(max_workers=1, mp_context=ctx, initializer=limit_blas_threads) as solo:
                    try:
                        r = solo.submit(fn, tasks[i]).result()
                    except BrokenProcessPool:
                        r = WorkerDied(f"the worker process running task {tasks[i]!r} died")
                    except Exception as err:
                        r = err
                done(i, r)
                pending.remove(i)
                if isinstance(r, WorkerDied):
                    break
        finally:
            pool.shutdown(wait=True, cancel_futures=True)
    return results


def _run_mpi(fn, tasks, workers, done) -> None:
    from concurrent.futures import FIRST_COMPLETED, wait

    pool = mpi_pool_executor(workers if workers > 1 else None)
    try:
        futs = {pool.submit(fn, t): i for i, t in enumerate(tasks)}
        todo = set(futs)
        while todo:
            finished, todo = wait(todo, return_when=FIRST_COMPLETED)
            for f in finished:
                try:
                    r = f.result()
                except Exception as err:  # recorded as the task's failure
                    r = err
                done(futs[f], r)
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


class WorkerDied(RuntimeError):
    """The process running a task ended without a result (a crash inside compiled code, a kill)."""


class Progress:
    """One line per finished task: through a tqdm bar on a terminal (`show`), else to `log` at INFO."""

    def __init__(self, total: int, unit: str, desc: str, show: bool, log):
        self.log = log
        self.bar = None
        if show and total:
            from tqdm import tqdm

            self.bar = tqdm(total=total, unit=unit, desc=desc)

    def done(self, msg: str) -> None:
        if self.bar is not None:
            self.bar.update(1)
            self.bar.write(msg)
        else:
            self.log.info(msg)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


class Interruptible:
    """`with Interruptible(what, out, log) as run:` around a batch of tasks: SIGTERM acts as Ctrl-C, and either
    ends the block with `run.interrupted` set and a warning that the finished `what` are saved in `out`
    (their results are written as they finish), instead of an exception."""

    def __init__(self, what: str, out: str, log):
        self.what, self.out, self.log = what, out, log
        self.interrupted = False
        self._signalled = False

    def _on_sigterm(self, signum, frame):
        # remembered as well as raised: a KeyboardInterrupt raised inside a finalizer (an FMU instance
        # released by the garbage collector) is ignored by Python, and the signal would be lost
        self._signalled = True
        raise KeyboardInterrupt

    def __enter__(self):
        self._old = signal.signal(signal.SIGTERM, self._on_sigterm)
        return self

    def __exit__(self, kind, value, tb):
        signal.signal(signal.SIGTERM, self._old)
        stopped = kind is not None and issubclass(kind, KeyboardInterrupt)
        if stopped or (kind is None and self._signalled):
            self.interrupted = True
            self.log.warning("interrupted: the finished %s are saved in %s; `--resume` continues", self.what, self.out)
        return stopped
