"""The local Dask cluster of a sweep: a scheduler in this process, its workers in sessions of their own.

A terminal's Ctrl-C goes to every process of its foreground process group.
Worker processes started in that group (as ``LocalCluster``'s nannies start
them) get it too, and each prints a ``KeyboardInterrupt`` traceback from
wherever it is, for the seconds their start takes, before any code of ours
could run in them to ignore it. Workers started in a session of their own
are outside that group from their first instruction: a Ctrl-C never reaches
them, and this process, which gets it, stops them (:meth:`LocalWorkers.close`).
If this process is killed outright, a worker that loses its scheduler
exits by itself after :data:`DEATH_TIMEOUT`.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from typing import IO, Any, Mapping

from quadmpc.engine.interrupt import interrupt_pending, sigint_deferred

__all__ = ["DEATH_TIMEOUT", "START_TIMEOUT", "LocalWorkers"]

#: Seconds the workers have to connect to the scheduler before the start fails.
START_TIMEOUT = 120.0

#: Seconds a worker that has lost its scheduler waits for it before exiting.
DEATH_TIMEOUT = 30.0

#: Seconds the retired workers have to exit, before they are terminated.
_RETIRE_TIMEOUT = 3.0

#: Seconds terminated workers have to exit, before they are killed.
_STOP_TIMEOUT = 10.0


class LocalWorkers:
    """A scheduler in this process and ``n`` single-threaded worker processes, each in a session of its own.

    Parameters
    ----------
    n : int
        Worker processes, >= 1.
    env : mapping of str to str
        Added to this process's environment for the workers.

    Attributes
    ----------
    client : distributed.Client or None
        The client of the scheduler once :meth:`start` ed.
    """

    def __init__(self, n: int, env: Mapping[str, str]) -> None:
        self.n = int(n)
        self.env = dict(env)
        self.client: Any = None
        self._cluster: Any = None
        self._procs: list[subprocess.Popen] = []
        self._logs: list[IO[bytes]] = []

    def __enter__(self) -> Any:
        return self.start()

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def start(self) -> Any:
        """Start the scheduler and the workers; the client once every worker has connected.

        Returns
        -------
        distributed.Client

        Raises
        ------
        RuntimeError
            If a worker exits before it connects, with the end of its log, or
            the workers do not connect within :data:`START_TIMEOUT`.
        """
        from distributed import Client, LocalCluster

        try:
            # A half-built cluster cannot be closed again: a Ctrl-C here waits for the constructor.
            with sigint_deferred():
                self._cluster = LocalCluster(n_workers=0, host="127.0.0.1", dashboard_address=None,
                                             # Its HTTP server (health, metrics) on a free port, so that
                                             # concurrent clusters never collide on 8787.
                                             scheduler_kwargs={"dashboard_address": "127.0.0.1:0"})
                self.client = Client(self._cluster)
            address = self._cluster.scheduler_address
            env = {**os.environ, **self.env,
                   # The workers' own INFO lines (start, connect) are not the sweep's to show.
                   "DASK_LOGGING__DISTRIBUTED": "warning"}
            memory = _memory_per_worker(self.n)
            for i in range(self.n):
                log = tempfile.TemporaryFile()
                self._logs.append(log)
                self._procs.append(subprocess.Popen(
                    [sys.executable, "-m", "distributed.cli.dask_worker", address, "--nthreads", "1",
                     "--name", f"quadmpc-{i}", "--no-dashboard", "--memory-limit", str(memory),
                     "--death-timeout", str(DEATH_TIMEOUT)],
                    stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT, env=env,
                    start_new_session=True))
            self._wait_for_workers()
        except BaseException:
            self.close()
            raise
        return self.client

    def _wait_for_workers(self) -> None:
        deadline = time.monotonic() + START_TIMEOUT
        while len(self.client.scheduler_info()["workers"]) < self.n:
            for proc, log in zip(self._procs, self._logs):
                if proc.poll() is not None:
                    raise RuntimeError(f"a Dask worker exited with status {proc.returncode} before it "
                                       f"connected: {_tail(log)}")
            if time.monotonic() > deadline:
                raise RuntimeError(f"the {self.n} Dask workers did not connect within {START_TIMEOUT:g} s")
            time.sleep(0.05)

    def close(self) -> None:
        """Stop the workers (terminated, then killed, if they do not exit), then the client and the scheduler.

        After a Ctrl-C, Dask's errors while closing are not reported: the
        interrupt is what the user is told about.
        """
        client, cluster, procs, logs = self.client, self._cluster, self._procs, self._logs
        self.client, self._cluster, self._procs, self._logs = None, None, [], []
        # After a Ctrl-C no run is waited for: the workers are terminated at once.
        graceful = client is not None and bool(procs) and not interrupt_pending()
        try:
            if graceful:
                try:
                    # Closed by the scheduler, each worker's process exits by itself.
                    client.retire_workers(list(client.scheduler_info()["workers"]), close_workers=True)
                except Exception:  # noqa: BLE001 - the workers are terminated below in any case
                    pass
            _stop(procs, _RETIRE_TIMEOUT if graceful else 0.0)
            for closable in (client, cluster):
                if closable is None:
                    continue
                try:
                    closable.close()
                except Exception:  # noqa: BLE001 - see the docstring
                    if not interrupt_pending():
                        raise
        finally:
            for log in logs:
                log.close()


def _stop(procs: list[subprocess.Popen], grace: float) -> None:
    """Wait up to ``grace`` s for ``procs`` to exit (retired workers exit by themselves); terminate, then kill, the rest."""
    deadline = time.monotonic() + grace
    for proc in procs:
        try:
            proc.wait(max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            proc.terminate()
    for proc in procs:
        try:
            proc.wait(_STOP_TIMEOUT)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def _memory_per_worker(n: int) -> int:
    """Bytes each of ``n`` workers may use: the machine's share, as ``LocalCluster`` gives its workers."""
    from distributed.system import MEMORY_LIMIT

    return max(1, int(MEMORY_LIMIT // max(1, n)))


def _tail(log: IO[bytes], limit: int = 600) -> str:
    """The last ``limit`` characters of a worker's log, on one line."""
    log.seek(0)
    text = log.read().decode(errors="replace")
    return " ".join(text[-limit:].split()) or "(no output)"
