#!/usr/bin/env python3
"""Fleet throughput on a LocalCluster of 1 and of 2 workers (issue 21; goal >= 1.8x).

Every log in ../shared/data/logs, repeated to a batch of at least 40 (``--times``), replayed by
``navfuse.fleet.replay_many`` on ``fleet.local_cluster`` (single-threaded workers: threads of
this process by default, worker processes under nannies with ``--processes``; each task
returns only its summary row, the solution going to disk). What is kept out of the clock:
starting the clusters, a first small batch, and each worker's first replay (``client.run`` of
one log on every worker before each timed batch). Both cluster sizes are up at once and their
runs alternate (1, 2, 2, 1, 1, 2, ...: neither size always goes first), ``--repeat`` times
each, so that both see the same load from the machine's other users; the speed-up is the
median of the per-pair ratios, with the ratio of the best times. The same batch replayed in
this process without Dask, on one plain thread and on two (alternated pairs too), is the
machine's own ceiling: what two replays side by side give on these cores.

The timed batches run without Dask's task stream (its plugin is scheduler work per task).
One more batch per cluster size, untimed, records it: the tasks' compute time and each
worker's wait between two of its tasks. The CPU of every process of the cluster (this one,
which holds the scheduler, the client, the nannies or the worker threads, and any worker
process) over the wall time says how many cores the cluster obtained; this process's
event-loop thread (``time.thread_time`` through ``client.run_on_scheduler``), what the
scheduler's loop took per log. ``--dask-defaults`` makes the clusters with Dask's settings
instead of the fleet's.

Usage: python scripts/bench-fleet.py [--times 4] [--repeat 5] [--processes] [--out-rate HZ]
       [--dask-defaults]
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
    """On a worker: one replay outside the clock (each worker thread or process its own)."""
    import threading

    fleet.replay_one(log, out_dir, None, None, 90000 + (os.getpid() + threading.get_ident()) % 10000)


def plain_threads(n: int, logs, out: str, out_rate) -> float:
    """The batch on ``n`` plain threads of this process taking the logs in turn, without
    Dask: wall s."""
    import threading

    todo = list(enumerate(logs))
    lock = threading.Lock()

    def run():
        while True:
            with lock:
                if not todo:
                    return
                k, p = todo.pop(0)
            fleet.replay_one(p, out, None, out_rate, k)

    threads = [threading.Thread(target=run) for _ in range(n)]
    t0 = time.perf_counter()
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    return time.perf_counter() - t0


def load() -> str:
    return "load average " + " ".join(f"{x:.2f}" for x in os.getloadavg())


def _cpu() -> tuple:
    return os.getpid(), time.process_time()


def cpu_s(client) -> float:
    """The CPU time (s) used so far by every process of the cluster: this one (scheduler,
    client, nannies or worker threads) and each worker process, counted once."""
    seen = dict(client.run(_cpu).values())
    seen[os.getpid()] = time.process_time()
    return sum(seen.values())


def cluster(n_workers: int, processes: bool, defaults: bool):
    """The fleet's LocalCluster, or (``defaults``) the same kind with Dask's settings."""
    if not defaults:
        return fleet.local_cluster(n_workers, processes=processes)
    return LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=processes,
                        dashboard_address=None)


def stream_stats(stream):
    """The tasks' compute time (s) and the median wait (s) of a worker between two of its
    tasks, from a Dask task stream."""
    runs = {}
    for t in stream:
        for ss in t.get("startstops", ()):
            if ss.get("action") == "compute":
                runs.setdefault(t["worker"], []).append((ss["start"], ss["stop"]))
    compute = sum(b - a for r in runs.values() for a, b in r)
    gaps = []
    for r in runs.values():
        r.sort()
        gaps += [b[0] - a[1] for a, b in zip(r, r[1:])]
    return compute, statistics.median(gaps) if gaps else float("nan")


def batch(client, logs, out_rate):
    """One timed batch: wall s, CPU s of the cluster, CPU s of the event-loop thread."""
    with tempfile.TemporaryDirectory() as out:
        client.run(warm, logs[0], out)
        c0 = cpu_s(client)
        s0 = client.run_on_scheduler(time.thread_time)
        t0 = time.perf_counter()
        df = fleet.replay_many(logs, client=client, out_dir=out, out_rate_hz=out_rate)
        wall = time.perf_counter() - t0
        loop = client.run_on_scheduler(time.thread_time) - s0
        cpu = cpu_s(client) - c0
        assert df["error"].isna().all(), df[df["error"].notna()]
    return wall, cpu, loop


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--times", type=int, default=4, help="repeat the shared logs this often")
    ap.add_argument("--repeat", type=int, default=5, help="timed runs per cluster size")
    ap.add_argument("--processes", action="store_true",
                    help="worker processes under nannies (fleet.local_cluster(processes=True))")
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
        walls = {1: [], 2: []}
        for r in range(a.repeat):
            for n in ((1, 2) if r % 2 == 0 else (2, 1)):
                walls[n].append(plain_threads(n, logs, out, a.out_rate))
        pairs = [one / two for one, two in zip(walls[1], walls[2])]
        print(f"no Dask, this process: one thread best {min(walls[1]):.2f} s, median "
              f"{statistics.median(walls[1]):.2f} s; two threads median "
              f"{statistics.median(walls[2]):.2f} s, speed-up median of {len(pairs)} alternated "
              f"pairs {statistics.median(pairs):.2f}x (the machine's own ceiling); {load()}")

    print(f"workers: {'processes' if a.processes else 'threads'}; Dask settings: "
          + ("Dask's defaults" if a.dask_defaults else "the fleet's (fleet.LOCAL_CLUSTER_CONFIG)"))
    with cluster(1, a.processes, a.dask_defaults) as c1, Client(c1) as client1, \
            cluster(2, a.processes, a.dask_defaults) as c2, Client(c2) as client2:
        clients = {1: client1, 2: client2}
        walls, cpus, loops = {1: [], 2: []}, {1: [], 2: []}, {1: [], 2: []}
        for client in clients.values():  # the first batch (imports), untimed
            with tempfile.TemporaryDirectory() as out:
                fleet.replay_many(shared[:2], client=client, out_dir=out)
        for r in range(a.repeat):
            for workers in ((1, 2) if r % 2 == 0 else (2, 1)):
                wall, cpu, loop = batch(clients[workers], logs, a.out_rate)
                walls[workers].append(wall)
                cpus[workers].append(cpu)
                loops[workers].append(loop)
        streams = {}
        for workers, client in clients.items():  # untimed: the task stream's view
            with tempfile.TemporaryDirectory() as out, get_task_stream(client) as ts:
                fleet.replay_many(logs, client=client, out_dir=out, out_rate_hz=a.out_rate)
            streams[workers] = stream_stats(ts.data)
    for workers in (1, 2):
        w, c, lp = (statistics.median(x[workers]) for x in (walls, cpus, loops))
        compute, gap = streams[workers]
        print(f"{workers} worker(s): best {min(walls[workers]):.2f} s, median {w:.2f} s "
              f"({len(logs) / min(walls[workers]):.1f} logs/s); cluster CPU {c:.2f} s "
              f"({c / w:.2f} cores obtained), per log {c / len(logs) * 1e3:.1f} ms, of which "
              f"the event-loop thread {lp / len(logs) * 1e3:.2f} ms; task stream: tasks' "
              f"compute {compute:.2f} s, a worker's median wait between tasks {gap * 1e3:.2f} ms")
    pairs = [one / two for one, two in zip(walls[1], walls[2])]
    print(f"speed-up 2 vs 1 worker: median of {len(pairs)} alternated pairs "
          f"{statistics.median(pairs):.2f}x (pairs {', '.join(f'{p:.2f}' for p in pairs)}), "
          f"best times {min(walls[1]) / min(walls[2]):.2f}x; {load()}")


if __name__ == "__main__":
    main()
