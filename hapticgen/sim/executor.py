"""One way to run independent simulation cases: serially, on a local process pool, or on a Dask cluster.

A compiled :class:`~hapticgen.sim.simulate.Simulator` holds a loaded C library and cannot be sent to
another process; a :class:`SimSpec` (device, controller, model, parameterization options) can, and every
worker builds its simulator from it once (:func:`hapticgen.sim.experiments.simulator_for`; derivations come
from the on-disk cache).
The cases of a sweep are plain picklable values and a module-level function maps one case to its result,
so that the serial run, the process pool and Dask give the same results in the same order.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field


@dataclass(frozen=True)
class SimSpec:
    """What a worker needs to build the same simulator: :func:`hapticgen.sim.experiments.simulator`'s arguments.

    Attributes
    ----------
    device : str
        A built-in name or a device file's path (absolute, so that workers find it).
    controller, model : str
    par_kwargs : tuple of (str, object)
        Options of :func:`~hapticgen.identification.parameterization.parameterize`, sorted by name.
    """

    device: str
    controller: str = "admittance"
    model: str = "full"
    par_kwargs: tuple = field(default=())


def run_cases(fn: Callable, cases: Sequence, jobs: int | None = 1, scheduler: str | None = None) -> list:
    """``[fn(case) for case in cases]``, in order, run serially, on ``jobs`` local processes, or on Dask.

    Parameters
    ----------
    fn : callable
        A module-level function (it is sent to the workers by reference).
    cases : sequence
        Picklable arguments, one per call.
    jobs : int or None
        Local worker processes; 1 runs in this process; None uses every core.
    scheduler : str, optional
        Address of a Dask distributed scheduler (``tcp://host:port``); overrides ``jobs``.  Needs the
        optional extra ``dask[distributed]``.

    Returns
    -------
    list
        The results, in the order of ``cases``.
    """
    cases = list(cases)
    if scheduler is not None:
        try:
            from distributed import Client
        except ImportError as exc:   # the optional extra
            raise RuntimeError("--scheduler needs Dask distributed: pip install 'hapticgen[dask]'") from exc
        with Client(scheduler) as client:
            return client.gather(client.map(fn, cases, pure=False))
    workers = (os.cpu_count() or 1) if jobs is None else int(jobs)
    if workers <= 1 or len(cases) <= 1:
        return [fn(c) for c in cases]
    with ProcessPoolExecutor(max_workers=min(workers, len(cases))) as pool:
        return list(pool.map(fn, cases))
