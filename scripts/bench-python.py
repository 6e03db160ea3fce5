#!/usr/bin/env python3
"""Python replay time against the CLI's on the 56-minute kfgins-track (issue 21).

The KF-GINS increments are written once as the CSV rate format (row k holding over
[t_k, t_k+1)), so both paths read the same values: the CLI the CSV file, `navfuse.replay`
the same columns held in memory. Prints the best of N wall times of each, the ratio, and
the wall time of two Python threads replaying at once against one (the GIL is released).

Usage: python scripts/bench-python.py [--repeat N]; needs the navfuse package installed
(maturin develop --release), numpy, and NAVFUSE_BIN (default target/release/navfuse).
"""

import argparse
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

import navfuse

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(os.environ.get("DATA", ROOT.parent / "shared" / "data" / "kfgins-track"))
CONFIG = ROOT / "configs" / "kfgins-leador-a15.toml"
BIN = Path(os.environ.get("NAVFUSE_BIN", ROOT / "target" / "release" / "navfuse"))


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    raw = np.loadtxt(DATA / "IMU-synth.txt.gz")
    t, inc = raw[:, 0], raw[:, 1:7]
    dt = np.diff(t)
    rates = inc[1:] / dt[:, None]
    imu = {"t_s": t[:-1]}
    for k, n in enumerate(["gyro_x", "gyro_y", "gyro_z", "accel_x", "accel_y", "accel_z"]):
        imu[n] = np.ascontiguousarray(rates[:, k])
    g = np.loadtxt(DATA / "GNSS-synth.txt")
    gnss = {"t_s": g[:, 0], "lat_deg": g[:, 1], "lon_deg": g[:, 2], "height_m": g[:, 3],
            "std_n": g[:, 4], "std_e": g[:, 5], "std_d": g[:, 6]}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for name, table in (("imu", imu), ("gnss", gnss)):
            cols = list(table)
            np.savetxt(tmp / f"{name}.csv", np.column_stack([table[c] for c in cols]), fmt="%.17g",
                       delimiter=",", header=",".join(cols), comments="")
        cli = []
        for _ in range(a.repeat):
            t0 = time.perf_counter()
            subprocess.run([str(BIN), "-q", "replay", "--config", str(CONFIG), "--imu", str(tmp / "imu.csv"),
                            "--gnss", str(tmp / "gnss.csv"), "--out", str(tmp / "sol.csv"), "--out-rate", "10"],
                           check=True, capture_output=True)
            cli.append(time.perf_counter() - t0)
        py = []
        for _ in range(a.repeat):
            t0 = time.perf_counter()
            sol, summary = navfuse.replay(imu, gnss, CONFIG, out_rate_hz=10)
            py.append(time.perf_counter() - t0)
        # The CLI's CSV read as text and converted exactly (an empty cell is NaN).
        with open(tmp / "sol.csv", encoding="utf-8") as f:
            header = f.readline().strip().split(",")
            cells = list(zip(*(line.rstrip("\n").split(",") for line in f)))
        same = True
        for n, col in zip(header, cells):
            if n == "status":
                same &= list(sol[n]) == list(col)
            else:
                want = np.array([float(c) if c else np.nan for c in col])
                same &= bool(np.array_equal(sol[n], want, equal_nan=True))
    two = []
    for _ in range(a.repeat):
        ths = [threading.Thread(target=navfuse.replay, args=(imu, gnss, CONFIG), kwargs={"out_rate_hz": 10})
               for _ in range(2)]
        t0 = time.perf_counter()
        for th in ths:
            th.start()
        for th in ths:
            th.join()
        two.append(time.perf_counter() - t0)
    print(f"kfgins-track: {len(imu['t_s'])} IMU rows, {summary['rows']} solution rows, "
          f"Python solution equal to the CLI's: {same}")
    print(f"CLI replay (reads the CSV):        best {min(cli):.3f} s of {a.repeat}")
    print(f"navfuse.replay (arrays in memory): best {min(py):.3f} s of {a.repeat} "
          f"({min(py) / min(cli):.3f} x the CLI)")
    print(f"two Python threads at once:        best {min(two):.3f} s ({min(two) / min(py):.2f} x one replay)")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
