#!/usr/bin/env python3
"""Fleet throughput on a LocalCluster of 1 and of 2 workers (issue 21; goal >= 1.8x).

Every log in ../shared/data/logs, repeated to a batch of at least 40 (``--times``), replayed by
``navfuse.fleet.replay_many`` on a LocalCluster of single-threaded worker processes
(``processes=True``, 1 thread each: a task is one log on one core; the tasks release the GIL,
and each returns only its summary row, the solution going to disk, so no array crosses the
scheduler). What is kept out of the clock: starting the cluster, a first small batch, and each worker's first
import of navfuse and pyarrow and its first replay (``client.run`` of one log on every
worker before timing). Both cluster sizes are up at once and their runs alternate, ``--repeat`` times each; the
best and the median wall time are printed with the load average (the machine is shared), the tasks' own compute
time from Dask's task stream (so the overhead of scheduling shows), and the same batch replayed
in this process without Dask (``fleet.replay_one`` in a loop) as the one-core reference.
The workers' CPU time (all their threads, ``time.process_time`` on each) over the wall time
says how many cores the cluster actually obtained: on a shared machine the wall-time speed-up
is bounded by that, not by Dask.

The serial part, which no second worker divides: the scheduler's CPU per log (its event-loop
thread, ``time.thread_time`` through ``client.run_on_scheduler``; in a LocalCluster that thread
also runs the nannies and this client's messages) and this whole process's CPU per log (the
scheduler, the nannies and the client). Both clusters are ``fleet.local_cluster`` (the fleet's
Dask settings, ``fleet.LOCAL_CLUSTER_CONFIG``); ``--dask-defaults`` makes them with Dask's
defaults instead, for comparison.

Usage: python scripts/bench-fleet.py [--times 4] [--repeat 3] [--out-rate HZ] [--dask-defaults]
"""

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path

from dask.distributed import Client, LocalCluster, get_task_stream

from navfuse import fleet

ROOT = Path(__file__).resolve().parents[1]


def warm(log: str, out_dir: str) -> None:
    """On a worker: the imports and one replay, outside the clock."""
    fleet.replay_one(log, out_dir, None, None, 90000 + os.getpid() % 10000)  # one per worker


def load() -> str:
    return "load average " + " ".join(f"{x:.2f}" for x in os.getloadavg())


def cpu_s(client) -> float:
    """The CPU time (s) the worker processes have used so far (all their threads)."""
    return sum(client.run(time.process_time).values())


def cluster(n_workers: int, defaults: bool):
    """The fleet's LocalCluster, or (``defaults``) the same cluster with Dask's settings."""
    if not defaults:
        return fleet.local_cluster(n_workers)
    return LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                        dashboard_address=None)


def compute_s(stream) -> float:
    """The tasks' compute time (s) in a Dask task stream."""
    return sum(ss["stop"] - ss["start"] for t in stream for ss in t.get("startstops", ())
               if ss.get("action") == "compute")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--times", type=int, default=4, help="repeat the shared logs this often")
    ap.add_argument("--repeat", type=int, default=3, help="timed runs per cluster size")
    ap.add_argument("--out-rate", type=float, default=None, help="output rate (Hz)")
    ap.add_argument("--dask-defaults", action="store_true",
                    help="clusters with Dask's default settings, not the fleet's")
    a = ap.parse_args()
    shared = fleet._logs([ROOT.parent / "shared" / "data" / "logs"])
    logs = shared * a.times
    print(f"{len(logs)} logs ({len(shared)} shared x {a.times}), out rate "
          f"{a.out_rate or 'the IMU rate'}; {os.cpu_count()} cores "
          f"({len(os.sched_getaffinity(0))} usable here); {load()}")

    with tempfile.TemporaryDirectory() as out:
        warm(shared[0], out)
        walls = []
        for _ in range(a.repeat):
            t0 = time.perf_counter()
            for k, p in enumerate(logs):
                fleet.replay_one(p, out, None, a.out_rate, k)
            walls.append(time.perf_counter() - t0)
        print(f"no Dask, this process: best {min(walls):.2f} s, median "
              f"{statistics.median(walls):.2f} s; {load()}")

    # Both clusters up at once and the runs alternated (1, 2, 1, 2, ...), so that the two
    # sizes see the same load from the machine's other users; the speed-up is the median of
    # the per-pair ratios, and the ratio of the best times.
    print("Dask settings: " + ("Dask's defaults" if a.dask_defaults else
                               "the fleet's (fleet.LOCAL_CLUSTER_CONFIG)"))
    with cluster(1, a.dask_defaults) as c1, Client(c1) as client1, \
            cluster(2, a.dask_defaults) as c2, Client(c2) as client2:
        clients = {1: client1, 2: client2}
        walls = {1: [], 2: []}
        computes = {1: [], 2: []}
        cpus = {1: [], 2: []}
        sched = {1: [], 2: []}  # the scheduler's event-loop thread, CPU s per batch
        here = {1: [], 2: []}  # this process (scheduler, nannies, client), CPU s per batch
        for client in clients.values():  # this process's first batch (imports), untimed
            with tempfile.TemporaryDirectory() as out:
                fleet.replay_many(shared[:2], client=client, out_dir=out)
        for _ in range(a.repeat):
            for workers, client in clients.items():
                with tempfile.TemporaryDirectory() as out:
                    client.run(warm, shared[0], out)
                    c0 = cpu_s(client)
                    with get_task_stream(client) as ts:
                        s0 = client.run_on_scheduler(time.thread_time)
                        p0 = time.process_time()
                        t0 = time.perf_counter()
                        df = fleet.replay_many(logs, client=client, out_dir=out,
                                               out_rate_hz=a.out_rate)
                        walls[workers].append(time.perf_counter() - t0)
                        here[workers].append(time.process_time() - p0)
                        sched[workers].append(client.run_on_scheduler(time.thread_time) - s0)
                    cpus[workers].append(cpu_s(client) - c0)
                    computes[workers].append(compute_s(ts.data))
                    assert df["error"].isna().all(), df[df["error"].notna()]
        for workers in (1, 2):
            w = walls[workers]
            print(f"{workers} worker(s): best {min(w):.2f} s, median {statistics.median(w):.2f} s "
                  f"({len(logs) / min(w):.1f} logs/s); tasks' wall "
                  f"{statistics.median(computes[workers]):.2f} s, workers' CPU "
                  f"{statistics.median(cpus[workers]):.2f} s (CPU obtained: "
                  f"{statistics.median(cpus[workers]) / statistics.median(w):.2f} cores); "
                  f"per log: workers' CPU {statistics.median(cpus[workers]) / len(logs) * 1e3:.1f}"
                  f" ms, scheduler CPU {statistics.median(sched[workers]) / len(logs) * 1e3:.2f} "
                  f"ms, this process's (scheduler, nannies, client) CPU "
                  f"{statistics.median(here[workers]) / len(logs) * 1e3:.2f} ms")
    pairs = [one / two for one, two in zip(walls[1], walls[2])]
    print(f"speed-up 2 vs 1 worker: median of {len(pairs)} alternated pairs "
          f"{statistics.median(pairs):.2f}x (pairs {', '.join(f'{p:.2f}' for p in pairs)}), "
          f"best times {min(walls[1]) / min(walls[2]):.2f}x; {load()}")

if __name__ == "__main__":
    main()
