#!/usr/bin/env bash
# The robustness matrix of issue 18 over more draws than CI runs, with the distribution.
#
# Runs crates/navfuse/tests/robustness.rs (the same code, criteria and scoring as the CI test)
# with N draws of each vehicle (stop-and-go car, seeded drone) on seeds FIRST..FIRST+N-1
# instead of its fixed seeds. Each draw is replayed self-aligned from rest and from a time in
# motion drawn from its seed, zero-velocity updates on and off. Prints one row per run and,
# per vehicle and start, the median / 90% / max of the maximum horizontal error after
# alignment + 60 s, of the alignment delay and of the ZUPT on/off error ratio, and the
# counts of failures by criterion.
#
# Usage: scripts/robustness.sh [N] [FIRST]   (default 50 draws of each vehicle, from seed 1)
# Exit status: 0 when every run meets every criterion, 1 otherwise, 2 on a usage error.
# Builds the test in the test profile (as CI does) if needed.
set -uo pipefail

root=$(cd "$(dirname "$0")/.." && pwd)
case ${1:-} in -h|--help) sed -n '2,14p' "$0"; exit 0 ;; esac
n=${1:-50}
first=${2:-1}
for v in "$n" "$first"; do
    case $v in ''|*[!0-9]*) echo "N and FIRST must be non-negative integers, got $v" >&2; exit 2 ;; esac
done
out=$(mktemp)
trap 'rm -f "$out"' EXIT
NAVFUSE_ROBUSTNESS_DRAWS=$n NAVFUSE_ROBUSTNESS_FIRST_SEED=$first \
    cargo test -q --manifest-path "$root/Cargo.toml" -p navfuse --test robustness -- --nocapture >"$out" 2>/dev/null
status=$?
# The test's own report: from the legend line to the end of the distribution.
sed -n '/^start: rest/,/^$/p; /^\(Car\|Drone\) from/,/failures:/p' "$out"
[ $status = 0 ] && exit 0
grep -q '^start: rest' "$out" || { echo "the robustness test did not run (exit $status)" >&2; exit 2; }
exit 1
