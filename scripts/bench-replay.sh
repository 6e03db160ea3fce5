#!/usr/bin/env bash
# End-to-end replay benchmark: wall time, CPU time and peak resident memory of
#   navfuse replay -q --config configs/kfgins-leador-a15.toml --imu IMU-synth.txt.gz \
#       --gnss GNSS-synth.txt --out <tmp>/kf.csv --out-rate 10
# on the 56-minute kfgins-track, then on a 4x longer input made by concatenating the IMU and
# GNSS files with time offsets (memory must stay flat: the replay streams its input).
#
# Usage: scripts/bench-replay.sh [--no-build] [--repeat N] [--times K]
#   --no-build   use target/release/navfuse as it is
#   --repeat N   runs per input (default 3; the best and the median are reported)
#   --times K    length factor of the long input (default 4)
# Environment: DATA (default ../shared/data/kfgins-track), TMPDIR, NAVFUSE_BIN (a binary to
# time instead of target/release/navfuse; implies --no-build).
#
# Everything generated (the long input, the solutions) goes to a temporary directory outside
# the repository, removed on exit.
set -euo pipefail

root=$(cd "$(dirname "$0")/.." && pwd)
data=${DATA:-$root/../shared/data/kfgins-track}
bin=${NAVFUSE_BIN:-$root/target/release/navfuse}
config=$root/configs/kfgins-leador-a15.toml
build=1
[ -n "${NAVFUSE_BIN:-}" ] && build=0
repeat=3
times=4
while [ $# -gt 0 ]; do
    case $1 in
        --no-build) build=0 ;;
        --repeat) repeat=$2; shift ;;
        --times) times=$2; shift ;;
        -h|--help) sed -n '2,17p' "$0"; exit 0 ;;
        *) echo "unknown argument $1" >&2; exit 2 ;;
    esac
    shift
done

imu=$data/IMU-synth.txt.gz
gnss=$data/GNSS-synth.txt
for f in "$imu" "$gnss" "$config"; do
    [ -r "$f" ] || { echo "missing $f" >&2; exit 1; }
done
[ -x /usr/bin/time ] || { echo "needs /usr/bin/time (GNU time) for the memory figure" >&2; exit 1; }

if [ $build = 1 ]; then
    (cd "$root" && cargo build --release -p navfuse --quiet)
fi

tmp=$(mktemp -d "${TMPDIR:-/tmp}/navfuse-bench.XXXXXX")
trap 'rm -rf "$tmp"' EXIT

# Run one input $repeat times; print wall (best, median), user+sys CPU of the best run,
# peak RSS (largest over the runs), IMU samples and the replay's own samples/s.
run() {
    local label=$1 imu=$2 gnss=$3
    local walls=() rss_max=0 best_wall= best_cpu= samples= rate=
    for _ in $(seq "$repeat"); do
        /usr/bin/time -v "$bin" replay -q --config "$config" --imu "$imu" --gnss "$gnss" \
            --out "$tmp/kf.csv" --out-rate 10 >"$tmp/summary.txt" 2>"$tmp/time.txt"
        local wall user sys rss
        wall=$(awk -F': ' '/Elapsed \(wall clock\)/ {
            n = split($2, p, ":"); s = 0; for (i = 1; i <= n; i++) s = s * 60 + p[i]; print s }' "$tmp/time.txt")
        user=$(awk -F': ' '/User time/ {print $2}' "$tmp/time.txt")
        sys=$(awk -F': ' '/System time/ {print $2}' "$tmp/time.txt")
        rss=$(awk -F': ' '/Maximum resident set size/ {print $2}' "$tmp/time.txt")
        walls+=("$wall")
        [ "$rss" -gt "$rss_max" ] && rss_max=$rss
        if [ -z "$best_wall" ] || awk -v a="$wall" -v b="$best_wall" 'BEGIN {exit !(a < b)}'; then
            best_wall=$wall
            best_cpu=$(awk -v u="$user" -v s="$sys" 'BEGIN {printf "%.2f", u + s}')
            samples=$(awk '/^imu samples:/ {print $3}' "$tmp/summary.txt")
            rate=$(sed -n 's/^wall time: .*(\([0-9]*\) samples\/s)$/\1/p' "$tmp/summary.txt")
        fi
    done
    local median
    median=$(printf '%s\n' "${walls[@]}" | sort -g | awk '{a[NR] = $1} END {print a[int((NR + 1) / 2)]}')
    printf '%-22s %10s %9ss %9ss %9ss %9.1f MB %12s\n' "$label" "$samples" "$best_wall" "$median" \
        "$best_cpu" "$(awk -v k="$rss_max" 'BEGIN {print k / 1024}')" "$rate"
}

# The long input: copy k of the IMU file shifted by k * span, where span runs from the first
# sample to one nominal interval past the last (so the copies join without a gap); GNSS
# epochs shifted alike. Only the time column is rewritten (fields are re-joined with single
# spaces, which the whitespace-separated format does not mind). Each IMU copy is its own gzip
# member (the reader takes multi-member files).
shift_time() {
    awk -v off="$1" 'NF == 0 || $1 ~ /^#/ {print; next} {$1 = sprintf("%.9f", $1 + off); print}'
}

make_long() {
    local span
    span=$(gzip -dc "$imu" | awk 'NR == 1 {t0 = $1} NR == 2 {dt = $1 - t0} {t = $1}
        END {printf "%.9f", t - t0 + dt}')
    : >"$tmp/imu-long.txt.gz"
    : >"$tmp/gnss-long.txt"
    for k in $(seq 0 $((times - 1))); do
        local off
        off=$(awk -v k="$k" -v s="$span" 'BEGIN {printf "%.9f", k * s}')
        gzip -dc "$imu" | shift_time "$off" | gzip -1 >>"$tmp/imu-long.txt.gz"
        shift_time "$off" <"$gnss" >>"$tmp/gnss-long.txt"
    done
    echo "$span"
}

echo "navfuse replay benchmark ($(nproc) cores, load average $(cut -d' ' -f1-3 /proc/loadavg))"
echo "binary: $bin"
printf '%-22s %10s %10s %10s %10s %12s %12s\n' input "imu samples" "best wall" "median" "cpu" "peak RSS" "samples/s"
run "kfgins-track (1x)" "$imu" "$gnss"
span=$(make_long)
run "kfgins-track (${times}x)" "$tmp/imu-long.txt.gz" "$tmp/gnss-long.txt"
echo "(${times}x input: copies shifted by ${span} s; cpu = user + sys of the fastest run)"
