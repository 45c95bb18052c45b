"""Monte-Carlo campaigns of fault scenarios, run on Dask.

A :class:`~quadmpc.experiments.sweep_spec.SweepSpec` says which controllers, which fault scenario
(:data:`quadmpc.experiments.names.FAULT_NAMES`), how many runs per controller, from
which master seed and on which flight :class:`~quadmpc.experiments.scenario.Scenario`;
:func:`~quadmpc.experiments.sweep_spec.expand` turns it into one picklable
:class:`~quadmpc.experiments.sweep_spec.RunSpec` per run. Run ``i`` of every controller gets the same seed
(derived from the master seed and ``i`` with :class:`numpy.random.SeedSequence`),
so the controllers are compared on identical gust storms and mass draws.

:func:`run_sweep` executes the runs on a ``distributed`` cluster (a
local one it starts and stops itself, :class:`~quadmpc.experiments.sweep_cluster.LocalWorkers`,
or an existing scheduler), or
in-process with ``serial=True``. Each worker builds its own controller and
plant from the RunSpec: ctypes handles do not pickle, and the native kernels
come from the content-hash cache (rebuilt from the hash where absent). Every
finished run is written at once, atomically, to
``out_dir/runs/<controller>-<index>.json``, so an interrupted campaign keeps
its finished runs and a rerun with the same ``out_dir`` resumes: runs whose
record exists are not run again. A run that raises is recorded with status
``"error"`` and the message, never dropped.

:func:`~quadmpc.experiments.sweep_report.aggregate` summarises the records per controller and
:meth:`~quadmpc.experiments.sweep_report.SweepResult.write` writes ``sweep.json``, ``sweep.md`` and
``sweep_rmse.png``.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import logging
import math
import os
import socket
import time
import traceback
from pathlib import Path
from typing import Any, Callable, Optional, Union
from urllib.parse import urlsplit

from quadmpc.engine.interrupt import interrupt_pending, raise_if_interrupted, sigint_deferred
from quadmpc.engine.io import atomic_write_text, strict_json
from quadmpc.engine.progress import Heartbeat, during
from quadmpc.engine.validation import InstanceOf, Int, OrNone, Real
from quadmpc.experiments.faults import fault_scenario, run_scenario
from quadmpc.experiments.footprint import check_sweep
from quadmpc.experiments.sweep_report import SweepResult, aggregate
from quadmpc.experiments.sweep_spec import RunSpec, SweepSpec, expand

__all__ = ["RECORD_KEYS", "SCHEDULER_TIMEOUT", "SchedulerUnreachable", "connect_scheduler",
           "prebuild", "run_one", "run_sweep"]

PathLike = Union[str, "os.PathLike[str]"]

_LOG = logging.getLogger("quadmpc.sweep")

#: Keys of every run record, in order.
RECORD_KEYS: tuple[str, ...] = (
    "controller", "index", "scenario", "seed", "horizon", "kmax", "duration", "plant", "offset_free",
    "status", "message", "rmse_m", "rmse_after_5s_m", "max_error_m", "fallbacks", "fallback_rate",
    "bound_violations", "degraded", "rotor_saturation_share", "wall_s", "rotorpy_wind",
    "rate", "discretization", "first_interval", "estimator", "estimator_bandwidth", "rotorpy", "mass_scale",
    "preset", "mocap_noise", "latency", "compensate_latency",
)  # fmt: skip

# Record fields that identify a run (checked when resuming from files).
_IDENTITY_KEYS = ("controller", "index", "scenario", "seed", "horizon", "kmax", "duration", "plant", "offset_free",
                  "rotorpy_wind", "rate", "discretization", "first_interval", "estimator", "estimator_bandwidth",
                  "rotorpy", "preset", "mocap_noise", "latency", "compensate_latency")

#: Seconds to wait for an external Dask scheduler before giving up (distributed's own default is 30 s).
SCHEDULER_TIMEOUT = 5.0


class SchedulerUnreachable(ConnectionError):
    """The Dask scheduler of a sweep cannot be reached; the message names its address and why."""


# ------------------------------------------------------------------------ a run
def _error_record(run: RunSpec, message: str, wall_s: float) -> dict:
    record = dict(run.identity())
    record.update(status="error", message=message, rmse_m=None, rmse_after_5s_m=None, max_error_m=None,
                  fallbacks=None, fallback_rate=None, bound_violations=None,
                  degraded=None, rotor_saturation_share=None, wall_s=wall_s, mass_scale=None)
    return strict_json({k: record[k] for k in RECORD_KEYS})


def run_one(run: RunSpec, build_dir: Optional[PathLike] = None) -> dict:
    """Build and run one scenario; return its JSON-serialisable record.

    Parameters
    ----------
    run : RunSpec
    build_dir : path, optional
        Native kernel cache; default :func:`quadmpc.engine.native.default_build_dir`
        (``$QUADMPC_BUILD_DIR`` where set).

    Returns
    -------
    dict
        Keys :data:`RECORD_KEYS`: the run identity, ``status`` (an
        :class:`~quadmpc.quadrotor.results.ExitStatus` value, or ``"error"`` if the run
        raised), ``message``, ``rmse_m``, ``rmse_after_5s_m``,
        ``max_error_m`` (m), ``fallbacks``, ``fallback_rate``,
        ``bound_violations``, ``degraded`` and ``rotor_saturation_share``
        (:func:`~quadmpc.quadrotor.results.compute_metrics`) and ``wall_s`` (wall time of the whole call,
        including building the controller, s). Non-finite numbers are None.

    Raises
    ------
    KeyboardInterrupt
        If the run was interrupted (no record: a resumed sweep reruns it).
    """
    t0 = time.perf_counter()
    try:
        from quadmpc.quadrotor.results import ExitStatus, compute_metrics

        scenario = fault_scenario(run.scenario, seed=run.seed, duration=run.flight.duration)
        result = run_scenario(scenario, run.controller_config(), plant=run.flight.plant, build_dir=build_dir,
                              plant_kwargs=run.plant_kwargs(), measurement=run.flight.measurement(seed=run.seed))
        if result.status is ExitStatus.INTERRUPTED:
            # The simulator turns Ctrl-C into a status; for a sweep it must
            # stop the campaign and leave no record, so a resume reruns it.
            raise KeyboardInterrupt(result.message)
        metrics = compute_metrics(result)
        record = dict(run.identity())
        record.update(
            status=result.status.value,
            message=result.message,
            rmse_m=metrics["rmse_m"],
            rmse_after_5s_m=metrics["rmse_after_5s_m"],
            max_error_m=metrics["max_error_m"],
            fallbacks=metrics["fallbacks"],
            fallback_rate=metrics["fallback_rate"],
            bound_violations=metrics["bound_violations"],
            degraded=metrics["degraded"],
            rotor_saturation_share=metrics["rotor_saturation_share"],
            wall_s=time.perf_counter() - t0,
            mass_scale=scenario.mass_scale,
        )
        return strict_json({k: record[k] for k in RECORD_KEYS})
    except Exception as exc:  # noqa: BLE001 - a failed run is data, never dropped
        if interrupt_pending():
            # Native code turned a Ctrl-C into this error: no record (a resume reruns the run).
            raise KeyboardInterrupt from exc
        tb = traceback.format_exception_only(type(exc), exc)[-1].strip()
        return _error_record(run, tb, time.perf_counter() - t0)


def prebuild(spec: SweepSpec, build_dir: Optional[PathLike] = None,
             beat: Optional[Callable[[], None]] = None) -> None:
    """Build (or find in the cache) the kernels the sweep's runs share.

    Done once in the driver before a local cluster starts, so that the
    workers load the libraries instead of compiling the same kernel in
    parallel. Plants with per-run parameters (``mass-mismatch``) are left to
    the workers. ``beat``, if given, is called after each kernel.
    """
    from quadmpc.quadrotor.controllers import make_controller

    scenario = fault_scenario(spec.scenario, seed=0, duration=spec.flight.duration)
    firsts = {run.controller: run for run in expand(dataclasses.replace(spec, runs=1))}
    for run in firsts.values():
        make_controller(run.controller_config(), build_dir=build_dir)
        if beat is not None:
            beat()  # between kernels: loading one holds the interpreter, so the heartbeat thread cannot print
    if spec.scenario != "mass-mismatch":
        run = next(iter(firsts.values()))
        vehicle = run.flight.nominal_vehicle().scaled(scenario.mass_scale, scenario.inertia_scale)
        run.flight.make_plant(vehicle, seed=run.seed).compile(build_dir=build_dir)


# ------------------------------------------------------------ before the sweep
def connect_scheduler(address: str, timeout: float = SCHEDULER_TIMEOUT) -> Any:
    """A ``distributed.Client`` of the scheduler at ``address``, or :class:`SchedulerUnreachable` within ``timeout`` s.

    A TCP address is first probed with a plain socket, so that a closed port is
    refused at once (``distributed`` would retry it until its timeout).

    Raises
    ------
    SchedulerUnreachable
        Naming the address and the reason (refused, timed out, no such host).
    """
    from distributed import Client

    timeout = Real(lo=0.0, lo_open=True, unit="s").check("timeout", timeout)
    parts = urlsplit(address)
    try:
        host, port = parts.hostname, parts.port
    except ValueError as exc:  # a port that is not a number
        raise SchedulerUnreachable(f"cannot reach the Dask scheduler at {address!r}: {exc}") from None
    if parts.scheme in ("tcp", "tls", "ws", "wss") and host and port:
        try:
            with socket.create_connection((host, port), timeout=timeout):
                pass
        except OSError as exc:
            reason = "timed out" if isinstance(exc, TimeoutError) else (exc.strerror or str(exc))
            raise SchedulerUnreachable(f"cannot reach the Dask scheduler at {address!r}: {reason} "
                                       f"(waited up to {timeout:g} s)") from None
    client = None
    try:
        # A Client half-built when a Ctrl-C lands cannot be closed (its finaliser fails with a traceback
        # at exit): the signal waits for the constructor, and the finished client is closed.
        with sigint_deferred():
            client = Client(address, timeout=timeout)
    except (OSError, TimeoutError) as exc:
        raise SchedulerUnreachable(f"cannot reach the Dask scheduler at {address!r}: {exc}") from None
    except BaseException:
        if client is not None:
            client.close()
        raise
    return client


# --------------------------------------------------------------------- the sweep
def _load_existing(path: Path, run: RunSpec) -> Optional[dict]:
    """The record at ``path`` if it exists and is readable; ValueError if it is another run's."""
    if not path.is_file():
        return None
    try:
        record = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        # Writes are atomic, so this is a foreign or damaged file: run again.
        return None
    if not isinstance(record, dict) or any(k not in record for k in RECORD_KEYS):
        return None
    expected = strict_json(run.identity())
    got = {k: record[k] for k in _IDENTITY_KEYS}
    if got != expected:
        raise ValueError(
            f"out_dir holds a record of a different sweep at {path}: {got} (expected {expected}); "
            "use another out_dir"
        )
    return record


def _write_record(runs_dir: Path, run: RunSpec, record: dict) -> None:
    atomic_write_text(runs_dir / run.file_name, json.dumps(record, indent=1, allow_nan=False) + "\n")


def run_sweep(
    spec: SweepSpec,
    out_dir: PathLike,
    scheduler: Optional[str] = None,
    workers: Optional[int] = None,
    progress: Optional[Callable[[int, int, dict], None]] = None,
    *,
    serial: bool = False,
    build_dir: Optional[PathLike] = None,
    timeout: Optional[float] = None,
    write: bool = True,
) -> SweepResult:
    """Run a campaign, writing every run's record as it completes.

    Parameters
    ----------
    spec : SweepSpec
    out_dir : path
        Output directory; records go to ``out_dir/runs/<controller>-<index>.json``.
        Existing records of the same runs are reused (resume); a record of a
        different run under the same name is a ValueError.
    scheduler : str, optional
        Address of a running Dask scheduler (``"tcp://HOST:PORT"``). None:
        start a local cluster (:class:`~quadmpc.experiments.sweep_cluster.LocalWorkers`) of ``workers`` single-threaded
        worker processes and stop it at the end.
    workers : int, optional
        Local worker processes, >= 1; default ``os.cpu_count()``. Ignored with
        ``scheduler`` or ``serial``.
    progress : callable, optional
        ``progress(done, total, record)`` after each finished (or resumed) run.
    serial : bool, default False
        Run in this process, one run after the other, without Dask.
    build_dir : path, optional
        Native kernel cache; default :func:`quadmpc.engine.native.default_build_dir`.
        Local workers get it as ``$QUADMPC_BUILD_DIR``; workers of an
        external scheduler use their own environment's cache.
    timeout : float, optional
        Seconds to wait for the runs on the cluster (``as_completed``
        timeout); None waits indefinitely.
    write : bool, default True
        Also write ``sweep.json``, ``sweep.md`` and the plot (:meth:`SweepResult.write`).

    Returns
    -------
    SweepResult

    Raises
    ------
    ValueError
        Bad arguments, or ``out_dir`` holding another sweep's records.
    quadmpc.engine.memory.MemoryLimitError
        If the runs flying at once on this machine (``workers``; one with
        ``serial``; none on an external scheduler) would not fit in memory,
        before anything is created.
    SchedulerUnreachable
        If ``scheduler`` cannot be reached within :data:`SCHEDULER_TIMEOUT`, before anything is created.
    TimeoutError
        If ``timeout`` expires (the records finished so far are on disk).
    """
    InstanceOf(SweepSpec).check("spec", spec)
    if workers is not None:
        workers = Int(lo=1, hi=4096).check("workers", workers)
    if scheduler is not None and not isinstance(scheduler, str):
        raise ValueError(f"scheduler must be an address string such as 'tcp://HOST:PORT', got {scheduler!r}")
    timeout = OrNone(Real(lo=0.0, lo_open=True, unit="s")).check("timeout", timeout)
    t_start = time.perf_counter()
    # Before anything is created: the memory of the runs flying here, and the scheduler.
    check_sweep(spec, 1 if serial else None if scheduler is not None else workers or os.cpu_count() or 1)
    client = connect_scheduler(scheduler) if scheduler is not None and not serial else None
    out = Path(out_dir)
    created = [folder for folder in (out, out / "runs") if not folder.exists()]
    try:
        return _sweep(spec, out, client, workers, progress, serial, build_dir, timeout, write, t_start)
    except BaseException:
        # A sweep stopped (Ctrl-C) or failed before any run finished leaves no empty folder behind.
        for folder in reversed(created):
            try:
                folder.rmdir()  # only if empty: finished runs' records stay for a resume
            except OSError:
                pass
        raise
    finally:
        if client is not None:
            client.close()


def _sweep(spec: SweepSpec, out: Path, client: Any, workers: Optional[int],
           progress: Optional[Callable[[int, int, dict], None]], serial: bool, build_dir: Optional[PathLike],
           timeout: Optional[float], write: bool, t_start: float) -> SweepResult:
    """:func:`run_sweep` once its arguments are checked (``client``: of the external scheduler, or None)."""
    from quadmpc.engine import native

    runs_dir = out / "runs"
    runs_dir.mkdir(parents=True, exist_ok=True)
    build = Path(build_dir) if build_dir is not None else native.default_build_dir()
    build = build.expanduser().resolve()

    runs = expand(spec)
    total = len(runs)
    done: dict[int, dict] = {}
    for i, run in enumerate(runs):
        record = _load_existing(runs_dir / run.file_name, run)
        if record is not None:
            done[i] = record
    resumed = len(done)
    if progress is not None:
        for count, i in enumerate(sorted(done), start=1):
            progress(count, total, done[i])
    todo = [i for i in range(total) if i not in done]

    def finish(i: int, record: dict) -> None:
        _write_record(runs_dir, runs[i], record)
        done[i] = record
        if progress is not None:
            progress(len(done), total, record)

    where = ("in this process" if serial else "on the scheduler's workers" if client is not None
             else f"on {workers or os.cpu_count() or 1} local worker(s)")
    if todo:
        # Said at once: loading the kernels and starting the workers take seconds before any run ends.
        _LOG.info(f"sweep: {len(todo)} run(s) to fly {where}" + (f", {resumed} found done" if resumed else ""))
    if todo and serial:
        # Without a progress callback (no bar), a line between runs at most every second.
        beat = Heartbeat(f"sweep: runs flown {where}") if progress is None else None
        for k, i in enumerate(todo, 1):
            # A run's own phases each stay quiet for their first second; a heartbeat over the whole run keeps
            # the gaps between lines near one second from the controller's build to the run's record.
            with during(f"sweep: run {k} of {len(todo)} {where}") if beat is not None else contextlib.nullcontext():
                record = run_one(runs[i], build_dir=build)
            finish(i, record)
            if beat is not None:
                beat(len(done), total)
    elif todo:
        beat = Heartbeat(f"sweep: runs flown {where}") if progress is None else None
        _run_on_dask(runs, todo, finish, client, workers, spec, build, timeout, beat)

    records = tuple(done[i] for i in range(total))
    result = SweepResult(spec=spec, records=records, aggregate=aggregate(records),
                         wall_s=time.perf_counter() - t_start, resumed=resumed)
    if write:
        raise_if_interrupted()  # last chance before the sweep's own files: a swallowed Ctrl-C writes none
        result.write(out)
    return result


def _run_on_dask(runs: list[RunSpec], todo: list[int], finish: Callable[[int, dict], None],
                 scheduler: Any, workers: Optional[int], spec: SweepSpec, build: Path,
                 timeout: Optional[float], beat: Optional[Heartbeat] = None) -> None:
    """Submit ``runs[todo]`` to a cluster and hand each record to ``finish`` as it completes.

    ``scheduler`` is the client of an external scheduler (closed by the caller), or None for a local cluster;
    ``beat``, if given, is called with the runs finished while the driver waits.
    """
    from distributed import as_completed

    from quadmpc.experiments.sweep_cluster import LocalWorkers

    workers_here = None
    client = None
    try:
        if scheduler is None:
            # Compile shared kernels once here rather than in every worker at once.
            with during("sweep: loading the kernels") as loading:
                prebuild(spec, build_dir=build, beat=loading)
            # Workers in sessions of their own, so that a Ctrl-C reaches only this process, which stops
            # them; they share the driver's kernel cache and use single-threaded BLAS (one run each).
            workers_here = LocalWorkers(workers or os.cpu_count() or 1, env={
                "QUADMPC_BUILD_DIR": str(build), "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1",
                "MKL_NUM_THREADS": "1"})
            starting = f"sweep: starting {workers or os.cpu_count() or 1} local worker(s)"
            _LOG.info(starting + " ...")  # at once: their start takes seconds, and the heartbeat's first line one more
            with during(starting):
                client = workers_here.start()
            build_arg: Optional[str] = str(build)
        else:
            client = scheduler
            # A remote worker resolves its own cache ($QUADMPC_BUILD_DIR there).
            build_arg = None
        # pure=False: a rerun is a new computation, never a cached key.
        futures = client.map(run_one, [runs[i] for i in todo], build_dir=build_arg, pure=False)
        index_of = {f.key: i for f, i in zip(futures, todo)}
        pending = as_completed(futures)
        deadline = math.inf if timeout is None else time.monotonic() + timeout
        while not pending.is_empty():
            # The runs fly elsewhere: a Ctrl-C that a library here swallowed (CasADi does, while the
            # command loads) is noticed only by asking the command's handler.
            raise_if_interrupted()
            if not pending.has_ready():
                if beat is not None:
                    beat(len(todo) - pending.count(), len(todo))
                if time.monotonic() > deadline:
                    raise TimeoutError(f"the sweep's runs did not finish within {timeout:g} s "
                                       "(the finished ones are on disk)")
                time.sleep(0.05)
                continue
            for future in pending.next_batch(block=False):
                i = index_of[future.key]
                try:
                    record = future.result()
                except Exception as exc:  # noqa: BLE001 - e.g. KilledWorker: record it, never drop the run
                    if interrupt_pending():
                        raise KeyboardInterrupt from exc  # a worker lost to the Ctrl-C: no record (a resume reruns it)
                    record = _error_record(runs[i], f"{type(exc).__name__}: {exc}", math.nan)
                finish(i, record)
                # Release the finished task's result on the cluster.
                future.release()
    finally:
        # An external scheduler's client is the caller's to close.
        if workers_here is not None:
            _LOG.info("sweep: stopping the local workers ...")
            with during("sweep: stopping the local workers"):
                workers_here.close()
