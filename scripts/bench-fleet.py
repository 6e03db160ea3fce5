#!/usr/bin/env python3
"""Fleet throughput on a LocalCluster of 1 and of 2 workers (issue 21): every shared log
repeated to a batch of at least 40, `navfuse.fleet.replay_many` timed on each cluster (the
cluster started before the clock). Usage: python scripts/bench-fleet.py [--times 4]."""

import argparse
import tempfile
import time
from pathlib import Path

from dask.distributed import Client, LocalCluster

from navfuse import fleet

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--times", type=int, default=4)
    a = ap.parse_args()
    logs = fleet._logs([ROOT.parent / "shared" / "data" / "logs"]) * a.times
    for workers in (1, 2):
        with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                          dashboard_address=None) as cluster, Client(cluster) as client, \
                tempfile.TemporaryDirectory() as out:
            client.submit(sum, [1]).result()  # workers up
            t0 = time.perf_counter()
            df = fleet.replay_many(logs, client=client, out_dir=out)
            wall = time.perf_counter() - t0
            print(f"{workers} worker(s): {len(df)} logs in {wall:.2f} s ({len(df) / wall:.1f} logs/s), "
                  f"{df['error'].isna().sum()} replayed")


if __name__ == "__main__":
    main()
