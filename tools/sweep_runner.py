"""Where a sweep's lockstep runs go: a local process pool, a Dask LocalCluster, or a Dask cluster.

    results = run_all(jobs, workers=2)                                # a process pool
    results = run_all(jobs, workers=2, scheduler="local")            # a Dask LocalCluster
    results = run_all(jobs, workers=2, scheduler="tcp://host:8786")  # a running Dask cluster

A job is a picklable callable without arguments (``functools.partial(run_one, config)``), and
``run_all`` returns the jobs' results in the jobs' order, whichever worker finished first, so
the CSV a sweep writes from them is the same on every scheduler. A rich progress bar advances as
runs finish (``quiet`` hides it).

A Dask cluster's workers need the project installed (``pip install 'uavtrack[cluster]'``) but
not the tools: the modules under ``tools/`` that the jobs' functions live in are uploaded to
every worker (``Client.upload_file``). Dask is imported only when a scheduler is given.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from contextlib import contextmanager
from functools import partial
from pathlib import Path
from typing import Any, TypeVar

TOOLS = Path(__file__).resolve().parent
#: ``--scheduler local``: a Dask LocalCluster on this machine.
LOCAL = "local"

R = TypeVar("R")
Job = Callable[[], R]


def add_scheduler_argument(parser: Any) -> None:
    """The ``--scheduler`` flag a sweep tool offers (an ``argparse`` parser)."""
    parser.add_argument(
        "--scheduler",
        default=None,
        help="run on Dask: 'local' for a LocalCluster of --workers processes, or a scheduler's"
        " address (tcp://HOST:8786); default a local process pool",
    )


def _target(job: Callable[[], Any]) -> Callable[..., Any]:
    while isinstance(job, partial):
        job = job.func
    return job


def tool_modules(jobs: Sequence[Callable[[], Any]]) -> list[Path]:
    """The files under ``tools/`` that the jobs' functions are defined in (and so must be
    shipped to a Dask cluster's workers, which have the project but not its tools)."""
    found: dict[str, Path] = {}
    for job in jobs:
        module = sys.modules.get(getattr(_target(job), "__module__", ""))
        path = Path(getattr(module, "__file__", "") or "")
        if path.suffix == ".py" and path.resolve().parent == TOOLS:
            found[path.name] = path
    return sorted(found.values())


@contextmanager
def _progress(total: int, label: str, quiet: bool) -> Iterator[Callable[[], None]]:
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn

    with Progress(
        f"[bold]{label}", BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(), disable=quiet
    ) as bar:
        task = bar.add_task("runs", total=total)
        yield lambda: bar.advance(task)


def _run_pool(jobs: Sequence[Job[R]], workers: int, advance: Callable[[], None]) -> list[R]:
    results: dict[int, R] = {}
    with ProcessPoolExecutor(max_workers=workers) as pool:
        futures: dict[Future[R], int] = {pool.submit(job): i for i, job in enumerate(jobs)}
        for future in as_completed(futures):
            results[futures[future]] = future.result()
            advance()
    return [results[i] for i in range(len(jobs))]


def _client(scheduler: str, workers: int) -> Any:
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise SystemExit(
            "--scheduler needs Dask: pip install 'uavtrack[cluster]' (dask[distributed])"
        ) from None
    if scheduler == LOCAL:
        # One thread per worker process: a lockstep run is pure Python and holds the GIL.
        # distributed's constructors and as_completed carry no annotations
        cluster = LocalCluster(  # type: ignore[no-untyped-call]
            n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None
        )
        return Client(cluster)  # type: ignore[no-untyped-call]
    return Client(scheduler)  # type: ignore[no-untyped-call]


def _run_dask(
    jobs: Sequence[Job[R]], workers: int, scheduler: str, advance: Callable[[], None]
) -> list[R]:
    from distributed import as_completed as dask_completed

    client = _client(scheduler, workers)
    try:
        for path in tool_modules(jobs):
            # not imported at upload: a LocalCluster's scheduler shares this process, and
            # importing there would reload the module under the caller, whose classes (the
            # sweep's Config) would then no longer be the module's
            client.upload_file(str(path), load=False)
        futures = [client.submit(job, key=f"job-{i}", pure=False) for i, job in enumerate(jobs)]
        index = {f.key: i for i, f in enumerate(futures)}
        results: dict[int, R] = {}
        for future in dask_completed(futures):  # type: ignore[no-untyped-call]
            results[index[future.key]] = future.result()
            advance()
        return [results[i] for i in range(len(jobs))]
    finally:
        cluster = client.cluster if scheduler == LOCAL else None
        client.close()
        if cluster is not None:
            cluster.close()


def run_all(
    jobs: Sequence[Job[R]],
    *,
    workers: int,
    scheduler: str | None = None,
    label: str = "sweep",
    quiet: bool = False,
) -> list[R]:
    """Run every job and return their results in the jobs' order.

    Args:
        jobs: picklable callables without arguments.
        workers: processes of the local pool or of the LocalCluster (a running cluster has its
            own).
        scheduler: None for a local process pool, ``"local"`` for a Dask LocalCluster, or a Dask
            scheduler's address.
        label: the progress bar's label.
        quiet: no progress bar.
    """
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    if not jobs:
        return []
    with _progress(len(jobs), label, quiet) as advance:
        if scheduler is None:
            return _run_pool(jobs, workers, advance)
        return _run_dask(jobs, workers, scheduler, advance)
