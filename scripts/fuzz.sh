#!/usr/bin/env bash
# Run every cargo-fuzz target for a bounded time (needs nightly and cargo-fuzz; see
# docs/FUZZING.md). Usage: scripts/fuzz.sh [SECONDS_PER_TARGET] [TARGET...]
# Corpora live under $CARGO_TARGET_DIR/corpus/<target> (seed them first, see docs/FUZZING.md);
# the hand-made seeds in fuzz/seeds/<target> are read as a second corpus. Crashes go to
# $CARGO_TARGET_DIR/artifacts/<target>/. Prints the libFuzzer "Done N runs" line per target.
set -euo pipefail
cd "$(dirname "$0")/.."
secs=${1:-90}
shift || true
targets=("$@")
if [ ${#targets[@]} -eq 0 ]; then
    targets=(tlog ulog dataflash nmea ubx imu_line kfgins csv solution config)
fi
target_dir=${CARGO_TARGET_DIR:-fuzz/target}
for t in "${targets[@]}"; do
    case $t in
        # 16 KB holds a log's definitions (ULog formats, DataFlash FMTs) and its first records,
        # and many tlog frames; longer inputs mostly cost executions.
        tlog|ulog|dataflash) max_len=16384 ;;
        *) max_len=8192 ;;
    esac
    corpus=$target_dir/corpus/$t
    artifacts=$target_dir/artifacts/$t
    mkdir -p "$corpus" "$artifacts"
    seeds=()
    [ -d "fuzz/seeds/$t" ] && seeds=("fuzz/seeds/$t")
    extra=()
    # The KF-GINS IMU reader parses on a thread of its own that outlives a dropped reader for
    # a moment; LeakSanitizer reports that thread's TLS registration (32 bytes from
    # __cxa_thread_atexit_impl) as a leak at exit. Not a per-input leak: leak checks off here.
    [ "$t" = kfgins ] && extra=(-detect_leaks=0)
    log=$target_dir/fuzz-$t.log
    # Hostile length fields must not buy memory: libFuzzer fails the run on a single
    # allocation over malloc_limit_mb or a resident set over rss_limit_mb.
    cargo +nightly fuzz run -O "$t" "$corpus" "${seeds[@]}" -- \
        -max_total_time="$secs" -rss_limit_mb=512 -malloc_limit_mb=512 -max_len="$max_len" \
        -timeout=10 -artifact_prefix="$artifacts/" -print_final_stats=1 "${extra[@]}" >"$log" 2>&1 || {
        echo "$t: FAILED, see $log"; continue; }
    runs=$(grep -o 'Done [0-9]* runs in [0-9]* second(s)' "$log" | tail -1)
    echo "$t: $runs; corpus $(ls "$corpus" | wc -l) inputs; peak rss $(grep -o 'peak_rss_mb: *[0-9]*' "$log" | tail -1)"
done
