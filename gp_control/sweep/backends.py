"""Where the cells run: in this process, in local worker processes, or on a Ray cluster — with the same numbers.

Every backend calls :func:`run_cell` (``module.run(Config.from_dict(overrides))`` under one BLAS thread) and
yields ``(cell, record)`` as cells finish; the driver writes the records (:mod:`gp_control.sweep.store`).

* ``serial`` – one cell after the other in this process.
* ``process`` (default) – ``concurrent.futures.ProcessPoolExecutor`` with ``spawn``ed workers (fresh
  interpreters: no state inherited from the driver, as on Ray). The worker initializer sets one BLAS/OpenMP
  thread (environment variables for libraries loaded later, ``threadpoolctl`` for those loaded) and ignores
  SIGINT: Ctrl-C is the driver's to handle, which cancels the queue and terminates the workers.
* ``ray`` – ``ray.init()`` starts a local instance with ``workers`` CPUs, or ``address`` joins an existing
  cluster (whose nodes must have the same gp-control installed); one task per cell with ``num_cpus=1`` and no
  automatic retry (a failing cell is recorded, not retried behind the user's back). Install with
  ``pip install 'gp-control[ray]'``.

Identical results: a cell's computation depends only on its config (seeded generators, no clock); the serial
backend runs it under the same one-thread BLAS limit as the workers, so the three backends give bit-identical
metrics (``tests/sweep/test_backends.py``).
"""
from __future__ import annotations

import os
import socket
import time
import traceback

__all__ = ["run_cell", "make_backend", "BACKENDS", "BackendError", "SerialBackend", "ProcessBackend",
           "RayBackend"]

BACKENDS = ("serial", "process", "ray")
_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "BLIS_NUM_THREADS",
                "NUMEXPR_NUM_THREADS")


class BackendError(RuntimeError):
    """A backend could not be started or lost a worker (finished cells are kept)."""


def run_cell(module_name: str, overrides: dict) -> dict:
    """Run one cell; never raises for an error of the experiment (it is recorded with type and message).

    ``KeyboardInterrupt``/``SystemExit`` propagate (an interrupted cell is not a result).

    Parameters
    ----------
    module_name : str
        Dotted path of the experiment module.
    overrides : dict
        The cell's config overrides.

    Returns
    -------
    dict
        A JSON-able record: ``status`` ("ok" | "failed"), ``overrides``, ``config`` (resolved), ``metrics``
        and ``units`` (ok) or ``error`` {type, message, traceback} (failed), ``wall_time_s``, ``cpu_time_s``
        (CPU time of the worker process during the cell), ``worker`` (host:pid), ``version``.
    """
    import importlib

    from threadpoolctl import threadpool_limits

    from gp_control import __version__
    from gp_control.experiments.results import jsonable, units_of

    record = {"overrides": overrides, "version": __version__, "worker": f"{socket.gethostname()}:{os.getpid()}"}
    t0, c0 = time.perf_counter(), time.process_time()
    try:
        module = importlib.import_module(module_name)
        config = module.Config.from_dict(overrides)
        with threadpool_limits(1):
            results = module.run(config, progress=False)
        record.update(status="ok", config=jsonable(config.to_dict()), metrics=jsonable(results.metrics),
                      units=units_of(results, config))
    except Exception as exc:  # noqa: BLE001 - a failing cell is a result to record, the sweep goes on
        tb = traceback.format_exc().strip().splitlines()
        record.update(status="failed", error={"type": type(exc).__name__, "message": str(exc)[:2000],
                                              "traceback": "\n".join(tb[-12:])})
    record["wall_time_s"] = time.perf_counter() - t0
    record["cpu_time_s"] = time.process_time() - c0      # < wall time: the cell waited for a CPU
    return record


class SerialBackend:
    """Run the cells one after the other in this process (a context manager).

    Parameters
    ----------
    workers : int, optional
        Ignored (one cell at a time).
    address : str, optional
        Not accepted (the ray backend's).
    """
    name = "serial"

    def __init__(self, workers: int | None = None, address: str | None = None):
        if address:
            raise BackendError("--address is for the ray backend only")

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def run(self, module_name: str, cells):
        """Run the cells; yield each with its record as it finishes.

        Parameters
        ----------
        module_name : str
            Dotted path of the experiment module.
        cells : iterable of gp_control.sweep.Cell
            The cells to run.

        Yields
        ------
        cell : gp_control.sweep.Cell
            A finished cell.
        record : dict
            Its record (:func:`run_cell`).
        """
        for cell in cells:
            yield cell, run_cell(module_name, cell.overrides)


def _init_worker() -> None:
    import signal

    from threadpoolctl import threadpool_limits

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    for var in _THREAD_VARS:
        os.environ[var] = "1"
    global _LIMITS
    _LIMITS = threadpool_limits(1)   # kept alive for the worker's lifetime


class ProcessBackend:
    """Run the cells in a pool of spawned worker processes (a context manager).

    Parameters
    ----------
    workers : int, optional
        Pool size (default: the CPU count).
    address : str, optional
        Not accepted (the ray backend's).
    """
    name = "process"

    def __init__(self, workers: int | None = None, address: str | None = None):
        if address:
            raise BackendError("--address is for the ray backend only")
        self.workers = workers or os.cpu_count() or 1
        self._ex = None
        self._futures = {}

    def __enter__(self):
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        self._ex = ProcessPoolExecutor(max_workers=self.workers, mp_context=multiprocessing.get_context("spawn"),
                                       initializer=_init_worker)
        return self

    def run(self, module_name: str, cells):
        """Run the cells; yield each with its record as it finishes.

        Parameters
        ----------
        module_name : str
            Dotted path of the experiment module.
        cells : iterable of gp_control.sweep.Cell
            The cells to run.

        Yields
        ------
        cell : gp_control.sweep.Cell
            A finished cell.
        record : dict
            Its record (:func:`run_cell`).
        """
        from concurrent.futures import as_completed
        from concurrent.futures.process import BrokenProcessPool

        self._futures = {self._ex.submit(run_cell, module_name, c.overrides): c for c in cells}
        for fut in as_completed(self._futures):
            try:
                rec = fut.result()
            except BrokenProcessPool as exc:
                raise BackendError(f"a worker process died ({exc}); the finished cells are kept, run the same "
                                   "command again to resume") from None
            yield self._futures[fut], rec

    def __exit__(self, exc_type, exc, tb):
        if self._ex is None:
            return False
        if exc_type is None:
            self._ex.shutdown(wait=True)
        else:   # interrupted or failed: drop the queue and stop the running cells now
            for f in self._futures:
                f.cancel()
            # the executor offers no way to stop running tasks; its worker processes are ours to end
            procs = list((getattr(self._ex, "_processes", None) or {}).values())
            self._ex.shutdown(wait=False, cancel_futures=True)
            for p in procs:
                p.terminate()
            for p in procs:
                p.join(10)
        self._ex = None
        return False


class RayBackend:
    """Run the cells as Ray tasks, one CPU each, locally or on a cluster (a context manager).

    Parameters
    ----------
    workers : int, optional
        CPUs of a local Ray instance (default: the CPU count).
    address : str, optional
        Address of a running Ray cluster (default: start a local one).
    """
    name = "ray"

    def __init__(self, workers: int | None = None, address: str | None = None):
        try:
            import ray  # noqa: F401
        except ImportError:
            raise BackendError("the ray backend needs Ray: pip install 'gp-control[ray]'") from None
        self.workers = workers
        self.address = address
        self._started = False
        self._pending = []

    def __enter__(self):
        import logging

        import ray

        if not ray.is_initialized():
            kw = dict(logging_level=logging.WARNING, log_to_driver=False, configure_logging=True)
            try:
                if self.address:
                    ray.init(address=self.address, **kw)
                else:
                    ray.init(num_cpus=self.workers or os.cpu_count(), include_dashboard=False, **kw)
            except Exception as exc:  # noqa: BLE001 - Ray raises many types; one line for the user
                raise BackendError(f"could not start Ray{' at ' + self.address if self.address else ''}: "
                                   f"{type(exc).__name__}: {exc}") from None
            self._started = True
        return self

    def run(self, module_name: str, cells):
        """Run the cells; yield each with its record as it finishes.

        Parameters
        ----------
        module_name : str
            Dotted path of the experiment module.
        cells : iterable of gp_control.sweep.Cell
            The cells to run.

        Yields
        ------
        cell : gp_control.sweep.Cell
            A finished cell.
        record : dict
            Its record (:func:`run_cell`).
        """
        import ray

        task = ray.remote(num_cpus=1, max_retries=0)(run_cell)
        refs = {task.remote(module_name, c.overrides): c for c in cells}
        self._pending = list(refs)
        while self._pending:
            done, self._pending = ray.wait(self._pending, num_returns=1)
            for ref in done:
                try:
                    rec = ray.get(ref)
                except ray.exceptions.RayError as exc:
                    raise BackendError(f"a Ray worker failed ({type(exc).__name__}: {str(exc)[:200]}); the "
                                       "finished cells are kept, run the same command again to resume") from None
                yield refs[ref], rec

    def __exit__(self, exc_type, exc, tb):
        import ray

        if exc_type is not None:
            for ref in self._pending:
                ray.cancel(ref, force=True)
        self._pending = []
        if self._started:
            ray.shutdown()
            self._started = False
        return False


def make_backend(name: str, workers: int | None = None, address: str | None = None):
    """A backend by name (``serial``, ``process``, ``ray``); use it as a context manager.

    Parameters
    ----------
    name : {"serial", "process", "ray"}
        The backend.
    workers : int, optional
        Parallel workers (>= 1; default: the backend's).
    address : str, optional
        Ray cluster address (``ray`` only; default: a local cluster).

    Returns
    -------
    object
        The backend; :class:`BackendError` names a bad name or worker count.
    """
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise BackendError(f"--workers must be an integer >= 1; got {workers!r}")
    classes = {"serial": SerialBackend, "process": ProcessBackend, "ray": RayBackend}
    if name not in classes:
        raise BackendError(f"--backend must be one of {', '.join(BACKENDS)}; got {name!r}")
    return classes[name](workers, address)
