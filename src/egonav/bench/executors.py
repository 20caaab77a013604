"""Where a benchmark's episodes run: processes of this machine (``local``) or the workers of a Ray cluster (``ray``).

An executor runs a task, ``task(spec, options) -> record``, on every episode spec and yields each
:class:`Outcome` as it finishes, in any order; the driver (:func:`egonav.bench.runner.run_benchmark`) is
the only writer of the results file. Every worker is one long-lived process that keeps the agents and
worlds it built (weights loaded once) for all its episodes.

An episode whose worker dies (killed, out of memory, its Ray node lost) runs again once on a new worker;
when that one dies too, the episode comes back lost, with the reason, and the run goes on. An exception
raised by an episode itself (a bug, a bad configuration) ends the run.
"""

from __future__ import annotations

import multiprocessing as mp
import os
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import Any, Protocol

__all__ = ["EXECUTORS", "MAX_ATTEMPTS", "EpisodeTask", "Executor", "LocalExecutor", "Outcome", "RayExecutor",
           "WorkerLost", "init_worker", "make_executor"]

EXECUTORS = ("local", "ray")
MAX_ATTEMPTS = 2
"""How often an episode is started on a worker before it is given up as lost (a worker death, then one retry)."""

EpisodeTask = Callable[[Any, Any], dict]
"""``task(spec, options) -> record``: one episode (an EpisodeSpec under RunOptions) to its result record."""


@dataclass(frozen=True)
class Outcome:
    """What became of job ``index``: its ``record``, or None and the reason it was ``lost``."""

    index: int
    record: dict | None
    lost: str | None = None


class Executor(Protocol):
    """Runs ``task`` on every spec under ``options``; yields the outcomes as they finish."""

    def run(self, task: EpisodeTask, specs: Sequence[Any], options: Any) -> Iterator[Outcome]: ...


def worker_environment(threads: int) -> dict[str, str]:
    """Environment of a benchmark worker: headless rendering and ``threads`` OpenMP threads (set before torch loads)."""
    return {"MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"), "OMP_NUM_THREADS": str(threads)}


def init_worker(threads: int) -> None:
    """Make this process a benchmark worker: :func:`worker_environment`, and ``threads`` inference threads."""
    from egonav.runtime import set_threads

    os.environ.update(worker_environment(threads))
    set_threads(threads)


class WorkerLost(Exception):
    """The worker running an episode died before it returned."""


class _Workers(Protocol):
    """How an executor starts workers, hands one an episode and collects what comes back."""

    def start(self) -> Any: ...

    def submit(self, worker: Any, spec: Any) -> Any: ...

    def first_done(self, pending: list) -> Any: ...

    def result(self, future: Any) -> dict: ...  # raises WorkerLost

    def stop(self, worker: Any) -> None: ...


def _run_on(workers: _Workers, count: int, specs: Sequence[Any]) -> Iterator[Outcome]:
    """Run every spec on ``count`` workers, one episode each at a time; an episode whose worker died runs again on a
    new worker, up to :data:`MAX_ATTEMPTS` starts, and then comes back lost."""
    idle = [workers.start() for _ in range(count)]
    waiting, attempts = deque(range(len(specs))), [0] * len(specs)
    running: dict[Any, tuple[int, Any]] = {}
    try:
        while waiting or running:
            while idle and waiting:
                index, worker = waiting.popleft(), idle.pop()
                attempts[index] += 1
                running[workers.submit(worker, specs[index])] = (index, worker)
            done = workers.first_done(list(running))
            index, worker = running.pop(done)
            try:
                record = workers.result(done)
            except WorkerLost as err:
                workers.stop(worker)
                idle.append(workers.start())
                if attempts[index] < MAX_ATTEMPTS:
                    waiting.appendleft(index)
                else:
                    yield Outcome(index, None, f"its worker died {attempts[index]} times (last: {err})")
                continue
            idle.append(worker)
            yield Outcome(index, record)
    finally:
        for worker in idle + [w for _, w in running.values()]:
            workers.stop(worker)


@dataclass(frozen=True)
class _LocalProcesses:
    """Spawned worker processes, each a one-process pool (so that a death names its episode)."""

    task: EpisodeTask
    options: Any
    threads: int

    def start(self) -> ProcessPoolExecutor:
        return ProcessPoolExecutor(1, mp_context=mp.get_context("spawn"), initializer=init_worker,
                                   initargs=(self.threads,))

    def submit(self, worker: ProcessPoolExecutor, spec: Any) -> Future:
        return worker.submit(self.task, spec, self.options)

    def first_done(self, pending: list) -> Future:
        done, _ = wait(pending, return_when=FIRST_COMPLETED)
        return next(f for f in pending if f in done)

    def result(self, future: Future) -> dict:
        try:
            return future.result()
        except BrokenProcessPool as err:
            raise WorkerLost(str(err) or "the worker process ended") from None

    def stop(self, worker: ProcessPoolExecutor) -> None:
        worker.shutdown(wait=False, cancel_futures=True)


@dataclass(frozen=True)
class LocalExecutor:
    """``workers`` spawned processes of ``threads`` inference threads each (one worker: this process itself)."""

    workers: int = 1
    threads: int = 1

    def run(self, task: EpisodeTask, specs: Sequence[Any], options: Any) -> Iterator[Outcome]:
        if self.workers <= 1:
            init_worker(self.threads)
            for index, spec in enumerate(specs):
                yield Outcome(index, task(spec, options))
            return
        yield from _run_on(_LocalProcesses(task, options, self.threads), self.workers, specs)


def _import_ray():
    try:
        import ray
    except ImportError:
        raise ImportError("the ray executor needs Ray: pip install 'egonav[ray]'") from None
    return ray


class EpisodeWorker:
    """A Ray actor: one worker process running episodes one at a time."""

    def __init__(self, task: EpisodeTask, threads: int) -> None:
        init_worker(threads)
        self._task = task

    def run(self, spec: Any, options: Any) -> dict:
        return self._task(spec, options)


@dataclass(frozen=True)
class _RayActors:
    """Ray actors of ``actor_class`` (``threads`` CPUs each), with the options put in the object store once."""

    ray: Any
    actor_class: Any
    task: EpisodeTask
    options: Any
    threads: int

    def start(self) -> Any:
        return self.actor_class.remote(self.task, self.threads)

    def submit(self, worker: Any, spec: Any) -> Any:
        return worker.run.remote(spec, self.options)

    def first_done(self, pending: list) -> Any:
        [done], _ = self.ray.wait(pending, num_returns=1)
        return done

    def result(self, future: Any) -> dict:
        try:
            return self.ray.get(future)
        except (self.ray.exceptions.RayActorError, self.ray.exceptions.WorkerCrashedError) as err:
            raise WorkerLost(str(err).strip().splitlines()[0][:200]) from None

    def stop(self, worker: Any) -> None:
        self.ray.kill(worker)


@dataclass(frozen=True)
class RayExecutor:
    """``workers`` Ray actors of ``threads`` CPUs each, on the cluster at ``address`` (``auto``: the one this
    machine belongs to; None: a local instance started for the run, of workers × threads CPUs, and stopped after
    it). Every node needs egonav installed, with the extras its configurations use."""

    address: str | None = None
    workers: int = 2
    threads: int = 1

    def run(self, task: EpisodeTask, specs: Sequence[Any], options: Any) -> Iterator[Outcome]:
        ray = _import_ray()
        started_here = not ray.is_initialized()
        if started_here:
            ray.init(address=self.address, num_cpus=None if self.address else self.workers * self.threads,
                     include_dashboard=False, logging_level="WARNING")
        actor_class = ray.remote(EpisodeWorker).options(
            num_cpus=self.threads, max_restarts=0, max_task_retries=0,
            runtime_env={"env_vars": worker_environment(self.threads)})
        try:
            yield from _run_on(_RayActors(ray, actor_class, task, ray.put(options), self.threads), self.workers, specs)
        finally:
            if started_here:
                ray.shutdown()


def make_executor(name: str, *, workers: int, threads: int, address: str | None = None) -> Executor:
    """The executor called ``name`` (one of :data:`EXECUTORS`); ``address`` is the Ray cluster's."""
    if name not in EXECUTORS:
        raise ValueError(f"unknown executor {name!r}; allowed: {', '.join(EXECUTORS)}")
    if name == "local":
        if address is not None:
            raise ValueError("--address names a Ray cluster; it needs --executor ray")
        return LocalExecutor(workers, threads)
    _import_ray()  # without Ray installed, say so before anything runs
    return RayExecutor(address, workers, threads)
