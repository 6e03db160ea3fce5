#!/usr/bin/env bash
# Self-alignment and outage figures over simulator seeds: data the tests do not hold.
#
# For each scenario (car 600 s, drone 300 s) and seed, `navfuse simulate` writes a MEMS data
# set; it is replayed with data/sample-car/config.toml (noise model only: no initial state,
# so the filter aligns itself), once whole and once with two 30 s GNSS outages. Printed per
# scenario, mean / worst over the seeds:
#   early  roll, pitch, yaw RMS over 30-180 s (alignment and its aftermath)
#   late   horizontal RMS and accel-bias error RMS per axis over the second half
#   gaps   max horizontal error in each outage
#
# Usage: scripts/seeds.sh [--no-build] [--seeds N]   (default 8 seeds)
# Environment: NAVFUSE_BIN (a binary to use instead of target/release/navfuse), TMPDIR.
# Everything generated goes to a temporary directory, removed on exit.
set -euo pipefail

root=$(cd "$(dirname "$0")/.." && pwd)
bin=${NAVFUSE_BIN:-$root/target/release/navfuse}
build=1
[ -n "${NAVFUSE_BIN:-}" ] && build=0
seeds=8
while [ $# -gt 0 ]; do
    case $1 in
        --no-build) build=0 ;;
        --seeds) seeds=$2; shift ;;
        -h|--help) sed -n '2,15p' "$0"; exit 0 ;;
        *) echo "unknown argument $1" >&2; exit 2 ;;
    esac
    shift
done
[ $build = 1 ] && cargo build --release -q -p navfuse --manifest-path "$root/Cargo.toml"

tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
config=$root/data/sample-car/config.toml

for sc in car drone; do
    if [ $sc = car ]; then dur=600; gaps="200:30 400:30"; else dur=300; gaps="120:30 220:30"; fi
    half=$((dur / 2))
    # The same windows: dropped by replay, scored by evaluate.
    outage=()
    for g in $gaps; do outage+=(--gnss-outage "$g"); done
    for s in $(seq 1 "$seeds"); do
        d=$tmp/$sc$s
        "$bin" simulate --scenario $sc --duration-s $dur --imu-grade mems --seed "$s" --out-dir "$d" >/dev/null
        "$bin" replay -q --config "$config" --imu "$d/imu.csv" --gnss "$d/gnss.csv" --out "$d/sol.csv" >/dev/null
        "$bin" replay -q --config "$config" --imu "$d/imu.csv" --gnss "$d/gnss.csv" --out "$d/gap.csv" "${outage[@]}" >/dev/null
        "$bin" evaluate --json --solution "$d/sol.csv" --reference "$d/truth.csv" --start 30 --end 180 >"$d/early.json"
        "$bin" evaluate --json --solution "$d/sol.csv" --reference "$d/truth.csv" --start $half >"$d/late.json"
        "$bin" evaluate --json --solution "$d/gap.csv" --reference "$d/truth.csv" "${outage[@]}" >"$d/gaps.json"
    done
    python3 - "$tmp" $sc "$seeds" <<'PY'
import json, sys
tmp, sc, n = sys.argv[1], sys.argv[2], int(sys.argv[3])
load = lambda s, k: json.load(open(f"{tmp}/{sc}{s}/{k}.json"))
def show(name, values, scale=1.0, fmt="{:.3f}"):
    v = [x * scale for x in values]
    return f"{name} " + fmt.format(sum(v) / len(v)) + "/" + fmt.format(max(v))
runs = range(1, n + 1)
e = [load(s, "early") for s in runs]
l = [load(s, "late") for s in runs]
g = [load(s, "gaps") for s in runs]
print(f"{sc} ({n} seeds, mean/worst)")
print("  early 30-180 s deg:", ", ".join(show(k, [d[f"{k}_deg"]["rms"] for d in e]) for k in ("roll", "pitch", "yaw")))
print("  late half:", show("horizontal m", [d["horizontal_m"]["rms"] for d in l]) + ",",
      ", ".join(show(f"accel bias {a} mm/s^2", [d["accel_bias_mps2"][i]["rms"] for d in l], 1e3, "{:.2f}") for i, a in enumerate("xyz")))
print("  gaps m:", ", ".join(show(f"gap {i + 1}", [d["gaps"][i]["max_horizontal_m"] for d in g]) for i in range(len(g[0]["gaps"]))))
PY
done
