"""Running a campaign's points: one by one in this process, or on dask.distributed.

``workers=1`` runs the points in this process, in order. Otherwise the points are tasks on a
dask cluster: an embedded ``LocalCluster`` of ``workers`` single-threaded worker processes
(0: one per core) bound to 127.0.0.1, its scheduler's HTTP server on 127.0.0.1 and a free port
with dask's dashboard on it only when asked (never distributed's default port 8787, which
``dashboard_address=None`` still took), or the existing cluster whose scheduler
is at ``scheduler`` (its workers must see the campaign's directory: a shared filesystem). The
scheduler reruns the tasks of a worker that is lost; a task that loses
``distributed.scheduler.allowed-failures`` workers is recorded as an error of its point.
Ctrl-C cancels the points that have not finished and propagates; the embedded workers ignore
SIGINT (they start with it ignored), so the points they are running end when the cluster
closes, not with a traceback.
"""

from __future__ import annotations

import contextlib
import logging
import signal
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

from hil.campaign.point_run import POINT_FILE, point_dir, read_row, run_point
from hil.campaign.points import Point
from hil.data.record import METRICS_FILE, write_json
from hil.errors import HilError
from hil.sim.run import cores

OnDone = Callable[[dict[str, Any]], None]
"""Called with each point's summary row as the point finishes."""

OnDashboard = Callable[[str], None]
"""Called with the address of the cluster's dashboard once the cluster is up."""


def run_points(base: Mapping[str, Any], file: str, points: Sequence[Point], out_dir: Path,
               on_done: OnDone, workers: int = 0, scheduler: str = "",
               dashboard: bool = False, on_dashboard: OnDashboard | None = None) -> None:
    """Run every point of ``points`` (config data ``base`` read from ``file``) into
    ``out_dir``; ``on_done(row)`` as each finishes, in the order they finish. With
    ``dashboard``, the embedded cluster serves dask's dashboard on 127.0.0.1 (a free port);
    ``on_dashboard(address)`` is told where it is (an existing cluster's own, if it has one)."""
    if not points:
        return
    if workers == 1 and not scheduler:
        for point in points:
            on_done(run_point(base, file, point, str(out_dir)))
        return
    with cluster_client(workers or cores(), scheduler, dashboard) as client:
        if dashboard and on_dashboard is not None and client.dashboard_link:
            on_dashboard(str(client.dashboard_link))
        _run_on(client, base, file, points, out_dir, on_done)


@contextlib.contextmanager
def cluster_client(workers: int, scheduler: str = "", dashboard: bool = False
                   ) -> Iterator[Any]:
    """A dask client of the cluster at ``scheduler``, or of an embedded LocalCluster of
    ``workers`` processes on 127.0.0.1 (its dashboard on 127.0.0.1 and a free port with
    ``dashboard``, else none)."""
    from distributed import Client, LocalCluster

    if scheduler:
        try:
            client = Client(scheduler, timeout="10s")
        except (OSError, TimeoutError) as err:
            raise HilError(f"cannot reach the dask scheduler at {scheduler}: {err}") from None
        with client:
            yield client
        return
    with _sigint_ignored():  # inherited by the worker processes: Ctrl-C is for this one
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               host="127.0.0.1", scheduler_port=0,
                               # the scheduler's HTTP server (health, metrics, and the
                               # dashboard's pages when asked) on loopback and a free port:
                               # None would be distributed's 8787, taken by a second campaign
                               dashboard_address="127.0.0.1:0",
                               scheduler_kwargs={"dashboard": dashboard},
                               worker_dashboard_address=None, silence_logs=logging.ERROR)
    with cluster, Client(cluster) as client:
        yield client


@contextlib.contextmanager
def _sigint_ignored() -> Iterator[None]:
    """SIGINT ignored while inside (main thread only; elsewhere nothing changes)."""
    try:
        previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    except ValueError:
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def _run_on(client: Any, base: Mapping[str, Any], file: str, points: Sequence[Point],
            out_dir: Path, on_done: OnDone) -> None:
    from distributed import as_completed

    data = client.scatter(dict(base), broadcast=True)
    futures = {client.submit(run_point, data, file, point, str(out_dir), pure=False,
                             key=f"point-{point.name}"): point for point in points}
    try:
        for future in as_completed(list(futures)):
            point = futures.pop(future)
            try:
                row = future.result()
            except KeyboardInterrupt:
                raise
            except Exception as err:  # noqa: BLE001 - a lost worker (KilledWorker), a crash
                row = record_failure(out_dir, point, f"{type(err).__name__}: {err}")
            future.release()  # else a lost worker's finished points would run again
            on_done(row)
    except BaseException:
        client.cancel(list(futures), force=True)
        raise


def record_failure(out_dir: Path, point: Point, error: str) -> dict[str, Any]:
    """Mark ``point`` as failed with ``error`` (its task never returned) and return its row."""
    where = point_dir(out_dir, point)
    where.mkdir(parents=True, exist_ok=True)
    write_json(where / METRICS_FILE, {"status": "error", "error": error})
    write_json(where / POINT_FILE, {**point.to_data(), "status": "error", "error": error})
    row = read_row(where)
    assert row is not None
    return row
