#!/usr/bin/env python3
"""Starts in motion: replay each shared set from many --start times without [initial] and
score each against the truth and against the run from rest over the same span.

For every start: when alignment was done (s after the start), then from alignment + 30 s to
the end the roll/pitch/yaw and horizontal RMS, the from-rest run's horizontal RMS over the
same span, GNSS resets and rejections. Prints one table per set.

Usage: scripts/starts.py [--bin PATH] [--sets car,drone,kfgins,kfgins-mems] [--starts LIST]
Needs ../shared/data beside the checkout. Everything generated goes to a temporary directory.
"""
import argparse
import json
import os
import re
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DATA = os.path.join(ROOT, "..", "shared", "data")

SETS = {
    "car": dict(
        config="configs/gnss-ins-sim-car-mems.toml", fmt="csv",
        imu="gnss-ins-sim/car_mems/imu.csv", gnss="gnss-ins-sim/car_mems/gnss.csv",
        truth="gnss-ins-sim/car_mems/truth.csv", truth_fmt="csv",
        starts=list(range(70, 521, 30)), grade="mems"),
    "drone": dict(
        config="configs/gnss-ins-sim-drone-mems.toml", fmt="csv",
        imu="gnss-ins-sim/drone_mems/imu.csv", gnss="gnss-ins-sim/drone_mems/gnss.csv",
        truth="gnss-ins-sim/drone_mems/truth.csv", truth_fmt="csv",
        starts=list(range(40, 221, 20)), grade="mems"),
    "kfgins": dict(
        config="configs/kfgins-leador-a15.toml", fmt="kf-gins", no_initial=True,
        imu="kfgins-track/IMU-synth.txt.gz", gnss="kfgins-track/GNSS-synth.txt",
        truth="kfgins-track/truth-synth-10hz.nav", truth_fmt="kf-gins",
        starts=list(range(456400, 459401, 300)), grade="tactical"),
    "kfgins-mems": dict(
        config="configs/kfgins-track-mems.toml", fmt="kf-gins", no_initial=True,
        imu="kfgins-track-mems/IMU-synth.txt.gz", gnss="kfgins-track-mems/GNSS-synth.txt",
        truth="kfgins-track-mems/truth-synth-10hz.nav", truth_fmt="kf-gins",
        starts=list(range(456400, 459401, 300)), grade="mems"),
}


def strip_initial(src, dst):
    """The config without its [initial] table (the filter then aligns itself)."""
    out, skip = [], False
    for line in open(src):
        s = line.strip()
        if s.startswith("["):
            skip = s.startswith("[initial")
        if not skip:
            out.append(line)
    open(dst, "w").write("".join(out))


def run(binary, cfg, st, start, out):
    cmd = [binary, "replay", "--config", cfg, "--format", st["fmt"],
           "--imu", os.path.join(DATA, st["imu"]), "--gnss", os.path.join(DATA, st["gnss"]),
           "--out", out, "--out-rate", "10"]
    if start is not None:
        cmd += ["--start", str(start)]
    p = subprocess.run(cmd, capture_output=True, text=True)
    text = p.stdout + p.stderr
    # The last alignment counts: a realignment replaces a first attempt GNSS disagreed with.
    aligned = (re.findall(r"(?:re)?alignment done at ([-0-9.]+) s", text) or [None])[-1]
    realigned = re.search(r"realignments: (\d+)", text)
    resets = re.search(r"gnss resets: (\d+)", text)
    rej = re.search(r"gnss position: (\d+) used, (\d+) rejected", text)
    method = re.search(r"alignment: (.*)", text)
    return dict(ok=p.returncode == 0, text=text,
                aligned=float(aligned) if aligned else None,
                realigned=int(realigned.group(1)) if realigned else 0,
                resets=int(resets.group(1)) if resets else -1,
                rejected=int(rej.group(2)) if rej else -1,
                method=method.group(1)[:40] if method else "?")


def score(binary, st, sol, start):
    cmd = [binary, "evaluate", "--json", "--solution", sol,
           "--reference", os.path.join(DATA, st["truth"]), "--reference-format", st["truth_fmt"],
           "--start", str(start)]
    p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode != 0:
        return None
    return json.loads(p.stdout)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", default=os.path.join(ROOT, "target", "release", "navfuse"))
    ap.add_argument("--sets", default="car,drone,kfgins,kfgins-mems")
    ap.add_argument("--starts", default=None, help="comma-separated, overrides the set's")
    a = ap.parse_args()
    if not os.path.isdir(DATA):
        print("skipped: ../shared/data not found")
        return 0
    tmp = tempfile.mkdtemp()
    for name in a.sets.split(","):
        st = SETS[name]
        cfg = os.path.join(ROOT, st["config"])
        if not os.path.exists(cfg):
            print(f"{name}: {st['config']} missing, skipped")
            continue
        if st.get("no_initial"):
            c2 = os.path.join(tmp, name + ".toml")
            strip_initial(cfg, c2)
            cfg = c2
        rest_sol = os.path.join(tmp, name + "-rest.csv")
        rest = run(a.bin, cfg, st, None, rest_sol)
        starts = [float(x) for x in a.starts.split(",")] if a.starts else st["starts"]
        print(f"\n{name}: from rest aligned at {rest['aligned']}, resets {rest['resets']}, "
              f"rejected {rest['rejected']} ({rest['method']})")
        print(f"{'start':>9} {'align_s':>7} {'roll':>6} {'pitch':>6} {'yaw':>6} {'hor_m':>7} "
              f"{'rest_m':>7} {'ratio':>5} {'resets':>6} {'rej':>4} {'realign':>7}  method")
        for s in starts:
            sol = os.path.join(tmp, f"{name}-{s}.csv")
            r = run(a.bin, cfg, st, s, sol)
            if not r["ok"] or r["aligned"] is None:
                print(f"{s:>9} FAILED {r['text'][-300:]}")
                continue
            t = r["aligned"] + 30.0
            m = score(a.bin, st, sol, t)
            ref = score(a.bin, st, rest_sol, t)
            if m is None or ref is None:
                print(f"{s:>9} no score")
                continue
            h, hr = m["horizontal_m"]["rms"], ref["horizontal_m"]["rms"]
            print(f"{s:>9} {r['aligned'] - s:7.1f} {m['roll_deg']['rms']:6.3f} "
                  f"{m['pitch_deg']['rms']:6.3f} {m['yaw_deg']['rms']:6.3f} {h:7.3f} {hr:7.3f} "
                  f"{h / max(hr, 1e-9):5.2f} {r['resets']:6d} {r['rejected']:4d} {r['realigned']:7d}  {r['method']}")
            sys.stdout.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
