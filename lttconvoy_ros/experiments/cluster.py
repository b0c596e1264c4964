"""Batch studies on a Dask cluster: the runs of ``lttconvoy-batch`` on other machines.

    dask scheduler                                   # on one machine: tcp://<host>:8786
    dask worker tcp://<host>:8786 --nthreads 1       # on every machine, one per core
    lttconvoy-batch --scheduler tcp://<host>:8786 --seeds 1000 ...

Dask distributed's client is a :class:`concurrent.futures.Executor`
(``Client.get_executor``), so the batch submits the same jobs to it as to
the local process pool, and each job is the same pure function of its case
and seeds: the records are the ones a local run of the same seeds gives.
That holds only if every worker runs the same code, so before the first job
each worker's ``lttconvoy_ros`` sources are compared with the client's
(:func:`package_digest`) and a worker with others is refused by name.
Workers run single-threaded jobs best (``--nthreads 1``, one worker process
per core): a job is numpy and one QP solver, which holds the GIL.
"""

from __future__ import annotations

import hashlib
from concurrent.futures import Executor
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterator

from ..core.errors import ConvoyError

CONNECT_TIMEOUT_S = 20.0
INSTALL_HINT = ('pip install "distributed>=2024.1" (Ubuntu: apt install python3-distributed) on this machine and '
                'on every worker')


def package_digest() -> str:
    """SHA-256 of this installation's ``lttconvoy_ros`` Python sources and
    packaged data (scenarios, suites), in path order."""
    root = Path(__file__).resolve().parents[1]
    digest = hashlib.sha256()
    for path in sorted(p for p in root.rglob('*') if p.suffix in ('.py', '.yaml') and p.is_file()):
        digest.update(path.relative_to(root).as_posix().encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()


@contextmanager
def cluster_executor(address: str) -> Iterator[Executor]:
    """A concurrent.futures executor over the Dask scheduler at ``address``
    (e.g. tcp://10.0.0.5:8786), every worker checked to run this code;
    ConvoyError when the scheduler is not there or a worker differs."""
    try:
        from distributed import Client
    except ImportError:
        raise ConvoyError(f'--scheduler needs Dask distributed: {INSTALL_HINT}') from None
    try:
        client = Client(address, timeout=CONNECT_TIMEOUT_S)
    except (OSError, TimeoutError) as exc:
        raise ConvoyError(f'cannot reach the Dask scheduler at {address} within {CONNECT_TIMEOUT_S:.0f} s '
                          f'({exc}); start one with `dask scheduler`, and workers with `dask worker {address}`'
                          ) from None
    try:
        _check_workers(client, address)
        executor = client.get_executor()
        try:
            yield executor
        finally:
            executor.shutdown(wait=False)  # after Ctrl-C: cancel what has not run
    finally:
        client.close()


def _check_workers(client: Any, address: str) -> None:
    """Refuse a cluster without workers, or with a worker whose sources differ from these."""
    workers = client.scheduler_info().get('workers', {})
    if not workers:
        raise ConvoyError(f'the Dask scheduler at {address} has no workers: start some with `dask worker {address}`')
    ours = package_digest()
    try:
        theirs = client.run(package_digest)
    except Exception as exc:  # a worker that cannot import the package at all
        raise ConvoyError(f'a Dask worker of {address} cannot run lttconvoy_ros ({type(exc).__name__}: {exc}): '
                          'install the same lttconvoy_ros on every worker') from None
    differing = sorted(worker for worker, digest in theirs.items() if digest != ours)
    if differing:
        raise ConvoyError(f'Dask worker(s) {", ".join(differing)} run other lttconvoy_ros sources than this machine: '
                          'their results would not be this code\'s; install the same commit on every worker')


__all__ = ['cluster_executor', 'package_digest']
