"""Where benchmark episodes run: in this process, or on Dask workers (a local cluster of worker
processes, or any scheduler by address).

Every executor takes a picklable function and its argument lists and yields ``(index, result,
error)`` as episodes finish, in completion order. On Dask a worker process that dies takes only the
episode it was running with it: its nanny starts a fresh process and the scheduler runs the lost
episode again (up to ``allowed-failures`` times, then it is reported as an error).
"""

from __future__ import annotations

import importlib.util
import logging
import threading
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from typing import Any

from interpomdp.errors import ConfigError

log = logging.getLogger(__name__)

Outcome = tuple[int, Any, BaseException | None]
CONNECT_TIMEOUT = 10.0  # seconds to wait for a --scheduler (connect and handshake) before giving up
LOOPBACK = "127.0.0.1"
DASHBOARD = f"{LOOPBACK}:0"  # the local cluster's dashboard: this machine only, a free port


def run_serial(fn: Callable, calls: Sequence[tuple]) -> Iterator[Outcome]:
    """Run each call in this process, one after the other."""
    for i, args in enumerate(calls):
        try:
            yield i, fn(*args), None
        except KeyboardInterrupt:
            raise
        except Exception as exc:  # an episode's failure is reported, the bench goes on
            log.error("episode %d failed: %s: %s", i, type(exc).__name__, exc)
            log.debug("episode %d traceback", i, exc_info=True)
            yield i, None, exc


@contextmanager
def dask_client(workers: int | None = None, scheduler: str | None = None,
                dashboard: str | None = DASHBOARD, on_dashboard: Callable[[str], None] | None = None):
    """A ``distributed.Client``: connected to ``scheduler``, or to a new ``LocalCluster`` of
    ``workers`` single-threaded worker processes (closed on exit).

    The local cluster's scheduler, workers and nannies listen on loopback only. Its dashboard (pages
    with call stacks and logs) is served at ``dashboard``, by default on loopback at a free port;
    ``None`` turns it off; another address (``0.0.0.0:8787``) opens it to the network, deliberately.
    ``on_dashboard`` is called with its link once it is up (it needs the ``bokeh`` package)."""
    try:
        from distributed import Client, LocalCluster
    except ImportError as exc:  # pragma: no cover - distributed is a core dependency
        raise ConfigError(f"the Dask executor needs the 'distributed' package ({exc})") from None
    if scheduler is not None:
        client = _connect(Client, scheduler)
        try:
            yield client
        finally:
            client.close()
        return
    if workers is None or workers < 1:
        raise ConfigError(f"a local cluster needs at least one worker, got {workers}")
    if dashboard is not None and importlib.util.find_spec("bokeh") is None:
        # asked for by address: say so; the default dashboard is a convenience
        log.log(logging.INFO if dashboard == DASHBOARD else logging.WARNING,
                "no Dask dashboard: it needs the 'bokeh' package (pip install bokeh)")
        dashboard = None
    logging.getLogger("distributed").setLevel(logging.WARNING)
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, host=LOOPBACK,
                      dashboard_address=dashboard, silence_logs=logging.ERROR) as cluster, \
            Client(cluster) as client:
        if dashboard is not None and on_dashboard is not None:
            on_dashboard(cluster.dashboard_link)
        yield client


def _connect(Client, scheduler: str):
    """A client of ``scheduler``, or one ConfigError within :data:`CONNECT_TIMEOUT` seconds, whatever
    listens there: nothing, a listener that never answers, an HTTP server, a garbage replier."""
    if scheduler.startswith("tls://"):
        import dask

        if not dask.config.get("distributed.comm.tls.client.cert", None):
            raise ConfigError(f"--scheduler {scheduler}: a tls:// scheduler needs Dask's TLS settings "
                              "(distributed.comm.tls.ca-file, .client.cert and .client.key in the "
                              "Dask configuration)")
    outcome: dict = {}

    def connect() -> None:
        try:
            outcome["client"] = Client(scheduler, timeout=f"{CONNECT_TIMEOUT}s")
        except BaseException as exc:  # handed to the caller's thread
            outcome["error"] = exc

    # a listener that accepts and stays silent holds Dask's handshake past its own timeout: this
    # thread is left to it (a daemon), the caller gets its answer at the deadline
    thread = threading.Thread(target=connect, name="dask-connect", daemon=True)
    thread.start()
    thread.join(CONNECT_TIMEOUT + 1.0)
    where = f"cannot reach the Dask scheduler at {scheduler!r}"
    if thread.is_alive():
        raise ConfigError(f"{where}: no Dask handshake within {CONNECT_TIMEOUT:g} s (is a Dask "
                          "scheduler listening there?)")
    error = outcome.get("error")
    if isinstance(error, (OSError, TimeoutError)):
        raise ConfigError(f"{where}: {str(error)[:200]}")
    if error is not None:  # struct.error, ValueError, ...: whatever answered does not speak Dask
        raise ConfigError(f"{where}: its answer is not Dask's ({type(error).__name__}: "
                          f"{str(error)[:120]})")
    return outcome["client"]


def run_dask(client, fn: Callable, calls: Sequence[tuple]) -> Iterator[Outcome]:
    """Submit every call to ``client`` and yield results as they complete.

    Tasks are submitted with ``pure=False`` (each is an episode to run, not a value to share) and
    ``retries=1``: an exception raised inside an episode is tried once more, then reported.
    """
    from distributed import as_completed

    futures = {}
    for i, args in enumerate(calls):
        future = client.submit(fn, *args, pure=False, retries=1, key=f"episode-{i}-{id(calls)}")
        futures[future] = i
    try:
        for future in as_completed(futures):
            i = futures[future]
            try:
                yield i, future.result(), None
            except Exception as exc:  # KilledWorker, or the episode's own exception
                log.error("episode %d failed: %s", i, exc)
                yield i, None, exc
    finally:
        for future in futures:
            future.cancel()
