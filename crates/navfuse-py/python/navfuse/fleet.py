"""Whole fleets of logs on Dask (issue 21): one task per log, each the CLI's batch replay of
that log (``navfuse replay LOG --out-dir DIR``) with its solution written as Parquet by the
replay itself, and one summary table (one row per log, Parquet) returned as a pandas
DataFrame. A log that fails is a row with its error, never a lost batch.

    python -m navfuse.fleet LOG_OR_DIR... --out-dir DIR [--config FILE] [--scheduler ADDR]
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import Any, Iterable, List, Optional

from . import _navfuse

#: The summary table's columns, in order: those of `navfuse replay LOG... --out-dir DIR`'s
#: DIR/summary.parquet, from the list the Rust batch table writes
#: (crates/navfuse-io/src/batch_table.rs), with the same types.
COLUMNS = list(_navfuse.BATCH_COLUMNS)

#: The integer columns (nullable: a failed log's row holds nulls).
_INT_COLUMNS = ("imu_samples", "gnss_used", "gnss_rejected", "gnss_resets", "covariance_resets")
_FLOAT_COLUMNS = ("duration_s", "vs_onboard_m")


def _schema():
    """The Parquet schema of the summary, as the Rust batch table's."""
    import pyarrow as pa

    return pa.schema([(c, pa.int64() if c in _INT_COLUMNS else pa.float64() if c in _FLOAT_COLUMNS
                       else pa.string()) for c in COLUMNS])


#: The Dask settings of the fleet's own LocalCluster (``replay_many`` without a client, and
#: :func:`local_cluster`): a batch of CPU-bound tasks on the machine that also hosts the
#: scheduler and the client (and, with worker processes, the nannies), on the same cores as
#: the workers, so that every millisecond they spend per log is taken from a worker. Each is
#: a documented Dask option; measured with ``scripts/bench-fleet.py`` (scheduler + client CPU
#: per log about 4.5 ms with Dask's defaults, about 2 ms with these, worker processes):
LOCAL_CLUSTER_CONFIG = {
    # The system monitor (psutil: CPU, memory, disk and network counters) feeds the
    # dashboard's plots, which a fleet cluster does not start; Dask samples it every 500 ms in
    # the scheduler, each nanny and each worker. The memory limits of worker processes read
    # the process memory on their own, not this monitor.
    "distributed.admin.system-monitor.interval": "5s",
    "distributed.admin.system-monitor.disk": False,
    # The event-loop watchdog ("event loop unresponsive for N s" warnings, 3 s limit) ticks
    # every 20 ms in every server; 250 ms still catches a blocked loop long before the limit.
    "distributed.admin.tick.interval": "250ms",
    # The nanny's check of its worker process's memory against the terminate fraction, every
    # 100 ms: once a second still stops a runaway worker (a log is replayed in a bounded
    # memory). Threads (the default) have no nanny and no limit.
    "distributed.worker.memory.monitor-interval": "1s",
    # Work stealing rebalances tasks of unknown length between busy workers; with the
    # scheduler's queue (worker-saturation) each single-threaded worker holds at most one task
    # beyond the running one, so there is nothing to steal and only its bookkeeping per task.
    "distributed.scheduler.work-stealing": False,
    # The workers' statistical profiler (a stack sample every 10 ms, for the dashboard).
    "distributed.worker.profile.enabled": False,
}


def local_cluster(n_workers: int = 2, *, processes: bool = False):
    """The fleet's LocalCluster: ``n_workers`` single-threaded workers (a task is one log on
    one core), no dashboard, :data:`LOCAL_CLUSTER_CONFIG`. A cluster given by its scheduler
    address keeps its own settings and its own kind of workers.

    ``processes=False`` (the default): the workers are threads of this process, as Dask
    advises for tasks that release the GIL (a replay, its solution's Parquet included, holds
    it only to build its summary row). No task or row is pickled or
    sent over a socket, and no interpreter is started per worker: on two cores a batch of
    small logs ran about a third faster than on worker processes (``scripts/bench-fleet.py``). A log
    that raises, in Python or in Rust (a panic is an exception), is its row's error either way.

    ``processes=True``: each worker its own process under a nanny, which restarts it if it
    dies or outgrows its memory limit; its log then fails alone (``task failed: ...``) where
    a thread's would take this process with it. Worth it for logs that could exhaust the
    machine's memory."""
    import dask
    from dask.distributed import LocalCluster

    # The scheduler, the nannies and the workers read the config when they are made; the
    # nannies hand it to the worker processes they start.
    with dask.config.set(LOCAL_CLUSTER_CONFIG):
        # No memory limit for threads: theirs would be this whole process's memory (the
        # caller's own data included), and a worker over it pauses, with no nanny to restart.
        return LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=processes,
                            dashboard_address=None, **({} if processes else {"memory_limit": 0}))


_LOG_SUFFIXES = (".ulg", ".bin", ".tlog")


def _logs(paths: Iterable[Any]) -> List[str]:
    """Files as given; directories searched for logs (by suffix), sorted."""
    out: List[str] = []
    for p in paths:
        p = Path(p)
        if p.is_dir():
            out.extend(str(f) for f in sorted(p.rglob("*")) if f.suffix.lower() in _LOG_SUFFIXES)
        else:
            out.append(str(p))
    return out


def _size(path: str) -> int:
    """A log's size in bytes (0 when it cannot be read: its task reports why)."""
    try:
        return os.path.getsize(path)
    except OSError:
        return 0


def replay_one(path: str, out_dir: str, config: Optional[str] = None,
               out_rate_hz: Optional[float] = None, index: int = 0) -> dict:
    """One log: its summary row. The solution goes to ``out_dir/<index>-<name>.parquet``
    (the index keeps two logs of the same name apart), written by the replay itself with the
    GIL released: the columns of the CLI's solution CSV, to the bit."""
    parquet = Path(out_dir) / f"{index:05d}-{Path(path).stem}.parquet"
    try:
        row = _navfuse.batch_row(path, str(parquet), config, out_rate_hz)
    except Exception as e:  # the row carries any failure, never the batch
        row = {c: None for c in COLUMNS}
        row.update(log=path, warnings="", error=str(e))
    row["solution"] = str(parquet) if row.get("error") is None else None
    return row


def replay_many(paths: Iterable[Any], config: Any = None, *, client: Any = None,
                out_dir: Any = "navfuse-fleet", out_rate_hz: Optional[float] = None,
                n_workers: int = 2, processes: bool = False):
    """Replay every log (files, or directories of logs) as one Dask task each.

    ``client``: a ``dask.distributed.Client``, a scheduler address (``tcp://host:8786``), or
    None for :func:`local_cluster` (``n_workers`` single-threaded workers: threads of this
    process, or worker processes with ``processes=True``). Writes each
    solution and ``summary.parquet`` to ``out_dir``; returns the summary as a DataFrame (that
    table's: the integer columns as pandas' nullable Int64; a missing value is NA or NaN)."""
    import pandas as pd
    from dask.distributed import Client

    logs = _logs(paths)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    cfg = None if config is None else os.fspath(config)
    own = None
    if client is None:
        own = local_cluster(n_workers, processes=processes)
        client = Client(own)
    elif isinstance(client, str):
        client = Client(client)
    try:
        # One message for the batch (client.map) and one for the rows (gather), rather than
        # a scheduler round trip per log and per row: the scheduler's cost per log was about a
        # third of a small log's replay. The rows are small; solutions stay on disk.
        # The largest logs first (the scheduler runs the tasks in the order given): the batch
        # then ends on small logs, and no worker waits idle while another finishes a long one.
        # The file size stands for the replay's cost; the rows keep the order of `paths`.
        order = sorted(range(len(logs)), key=lambda k: -_size(logs[k]))
        submitted = client.map(replay_one, [logs[k] for k in order],
                               [str(out.resolve())] * len(logs), [cfg] * len(logs),
                               [out_rate_hz] * len(logs), order, pure=False)
        futures = [None] * len(logs)
        for k, f in zip(order, submitted):
            futures[k] = f
        # One call waits for the batch and brings its rows, by task key: a task that raised
        # (or lost its worker) is None there and gets its error row below.
        results = client.gather({f.key: f for f in futures}, errors="skip")
        rows = []
        for p, f in zip(logs, futures):
            if results.get(f.key) is not None:
                rows.append(results[f.key])
                continue
            try:  # a task that raised, or a worker lost: the row says so
                e = f.exception()
            except Exception as lost:
                e = lost
            r = {c: None for c in COLUMNS}
            r.update(log=p, warnings="", error=f"task failed: {e}")
            rows.append(r)
    finally:
        if own is not None:
            client.close()
            own.close()
    import pyarrow as pa
    import pyarrow.parquet as pq

    # The rows as one Arrow table of the batch table's schema, written as is; the DataFrame
    # is that table's (integers as pandas' nullable Int64, a missing value NA or NaN).
    table = pa.Table.from_pylist(rows, schema=_schema())
    pq.write_table(table, out / "summary.parquet")
    return table.to_pandas(types_mapper={pa.int64(): pd.Int64Dtype()}.get)


def main(argv: Optional[List[str]] = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m navfuse.fleet", description=__doc__.split("\n\n")[0])
    ap.add_argument("logs", nargs="+", help="log files or directories of logs")
    ap.add_argument("--out-dir", required=True)
    ap.add_argument("--config", help="sensor setup (TOML); the autopilot default when omitted")
    ap.add_argument("--scheduler", help="address of a Dask scheduler; a LocalCluster when omitted")
    ap.add_argument("--workers", type=int, default=2, help="LocalCluster workers (default 2)")
    ap.add_argument("--processes", action="store_true",
                    help="LocalCluster workers as processes under nannies, not threads")
    ap.add_argument("--out-rate", type=float, help="output rate (Hz)")
    a = ap.parse_args(argv)
    df = replay_many(a.logs, a.config, client=a.scheduler, out_dir=a.out_dir,
                     out_rate_hz=a.out_rate, n_workers=a.workers, processes=a.processes)
    import pandas as pd

    with pd.option_context("display.max_rows", None, "display.width", 200, "display.max_colwidth", 60):
        print(df.drop(columns=["solution", "warnings"]).to_string(index=False))
    return 0 if df["error"].isna().any() else 1


if __name__ == "__main__":
    sys.exit(main())
