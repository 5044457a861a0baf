"""The one executor of run requests: in this process, in a pool of local worker processes, or
on a Dask cluster.

:func:`execute` runs the :class:`cases.plan.RunRequest` values a study planned, with one
:class:`cases.plan.RunOptions`, and hands each result to ``done`` as it finishes (this process
alone records results; workers only write their run folders). On an interrupt the local
workers are stopped at once (their checkpoints stay on disk) and the interrupt is re-raised,
so the command that planned the runs can say which of them to resume.
"""

from __future__ import annotations

import signal
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import replace
from multiprocessing import get_context
from typing import Any

from cases.case import CaseError
from cases.errors import EnvironmentFaultError, describe_os_error
from cases.harness import run_case
from cases.plan import RunOptions, RunRequest

Done = Callable[[int, dict[str, Any]], None]


def numba_thread_limit() -> int:
    """The most numba threads a process gets here ($NUMBA_NUM_THREADS, else the cores)."""
    import numba

    return int(numba.config.NUMBA_NUM_THREADS)


def run_request(request: RunRequest, options: RunOptions) -> dict[str, Any]:
    """Make one run (a module-level function, so worker processes can unpickle it)."""
    import numba

    most = numba_thread_limit()
    numba.set_num_threads(min(options.threads, most) if options.threads > 0 else most)
    try:
        return run_case(
            request.case,
            request.params(),
            request.out,
            tier=request.tier,
            force=options.force,
            progress=options.progress,
            vtk_every=options.vtk_every,
            resume=options.resume,
            checkpoint_every_s=options.checkpoint_every_s,
        )
    except OSError as err:  # the run's own files: named, and plain text across processes
        err.filename = err.filename or str(request.out)
        raise EnvironmentFaultError(
            describe_os_error(err, "run folder", options.out_flag)
        ) from None


def execute(
    requests: Sequence[RunRequest],
    options: RunOptions,
    *,
    jobs: int = 1,
    scheduler: str | None = None,
    done: Done | None = None,
) -> list[dict[str, Any]]:
    """Run every request and return the results in request order.

    ``jobs == 1`` runs them one by one in this process; more, in that many spawned worker
    processes; ``scheduler`` (an address), on that dask.distributed cluster. ``done(index,
    result)`` is called here as each run finishes."""
    results: list[dict[str, Any]] = [{} for _ in requests]

    def finish(k: int, result: dict[str, Any]) -> None:
        results[k] = result
        if done is not None:
            done(k, result)

    if scheduler or jobs > 1:
        # runs side by side would interleave their progress bars
        options = replace(options, progress=False)
    if scheduler:
        _run_on_dask(scheduler, requests, options, finish)
    else:
        _run_local(requests, options, jobs, finish)
    return results


def _ignore_sigint() -> None:
    # workers leave the decision to the parent, which stops them (a terminal's Ctrl-C reaches
    # the whole process group)
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _run_local(requests: Sequence[RunRequest], options: RunOptions, jobs: int, done: Done) -> None:
    """One by one (``jobs == 1``) or in ``jobs`` spawned workers; on KeyboardInterrupt the
    workers are terminated (no run is left computing) and the interrupt is re-raised."""
    if jobs == 1:
        for k, request in enumerate(requests):
            done(k, run_request(request, options))
        return
    # spawn, not fork: a forked child of a process whose OpenMP threads already ran dies
    pool = ProcessPoolExecutor(
        max_workers=jobs, mp_context=get_context("spawn"), initializer=_ignore_sigint
    )
    try:
        futures = {pool.submit(run_request, r, options): k for k, r in enumerate(requests)}
        for fut in as_completed(futures):
            done(futures[fut], fut.result())
    except BaseException:
        processes = list(getattr(pool, "_processes", {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        for proc in processes:
            if proc.is_alive():
                proc.terminate()
        for proc in processes:
            proc.join(timeout=10)
        raise
    pool.shutdown(wait=True)


def _run_on_dask(
    address: str, requests: Sequence[RunRequest], options: RunOptions, done: Done
) -> None:
    """Submit the requests to the Dask cluster at ``address``; results come back here."""
    try:
        import distributed
    except ImportError as err:
        raise CaseError(
            "--scheduler needs dask.distributed, which is not installed (pip install distributed)"
        ) from err
    try:
        # waits up to dask's distributed.comm.timeouts.connect (30 s unless configured)
        client = distributed.Client(address)
    except (OSError, TimeoutError, ValueError) as err:
        raise CaseError(f"--scheduler {address!r}: no Dask scheduler answers ({err})") from err
    with client:
        # pure=False: a run is not a pure function of its arguments (it reads and writes its
        # folder), so identical calls are not deduplicated
        futures = {
            client.submit(run_request, r, options, pure=False): k for k, r in enumerate(requests)
        }
        for fut in distributed.as_completed(list(futures)):
            done(futures[fut], fut.result())
