#!/usr/bin/env bash
# Hostile-input table (issue 25): every input kind x empty / garbage / truncated / NaN / wrong
# columns / time backwards / output = input / missing directory / interrupted, run against the
# release binary. One markdown row per case: exit code, the error sentence, whether an input
# changed, what was left in the output directory, whether "NaN" was printed.
#
#   scripts/hostile.sh [--no-build] > hostile.md
#
# Inputs come from data/sample-car (shipped) and, for the drone-log and KF-GINS rows,
# ../shared/data when present (those rows are skipped otherwise, and the table says so).
set -u
cd "$(dirname "$0")/.."
REPO=$PWD
if [[ "${1:-}" != "--no-build" ]]; then
    cargo build --release -q -p navfuse || exit 1
fi
BIN=${NAVFUSE:-$REPO/target/release/navfuse}
SHARED=$REPO/../shared/data
WORK=$(mktemp -d)
trap 'rm -rf "$WORK"' EXIT

SAMPLE=$WORK/sample
mkdir -p "$SAMPLE"
cp data/sample-car/config.toml data/sample-car/gnss.csv data/sample-car/truth.csv "$SAMPLE/"
gzip -dc data/sample-car/imu.csv.gz > "$SAMPLE/imu.csv"
"$BIN" replay --config "$SAMPLE/config.toml" --imu "$SAMPLE/imu.csv" --gnss "$SAMPLE/gnss.csv" \
    --out "$SAMPLE/solution.csv" --out-rate 10 -q 2>/dev/null || { echo "sample replay failed" >&2; exit 1; }

garbage() { head -c "${2:-4096}" /dev/urandom > "$1"; }
# Keep the header and N rows, then half a row.
truncate_rows() { head -n "$2" "$1" > "$1.t"; head -n $(($2 + 1)) "$1" | tail -n 1 | cut -c1-17 | tr -d '\n' >> "$1.t"; mv "$1.t" "$1"; }
# Replace the second field of row N with NaN.
nan_row() { awk -F, -v OFS=, -v n="$2" 'NR==n{$2="NaN"}1' "$1" > "$1.t" && mv "$1.t" "$1"; }
# Swap rows N and N+1 (time goes backwards once).
swap_rows() { awk -v n="$2" 'NR==n{h=$0;next} NR==n+1{print;print h;next}1' "$1" > "$1.t" && mv "$1.t" "$1"; }
rename_header() { sed -i '1s/.*/time,a,b,c,d,e,f/' "$1"; }
cut_half() { local n; n=$(stat -c %s "$1"); head -c $((n / 2)) "$1" > "$1.t" && mv "$1.t" "$1"; }

echo "| # | case | exit | message | input changed | left in output dir | NaN printed |"
echo "|---|---|---|---|---|---|---|"
N=0
# case NAME SETUP CMD [signal]: SETUP runs in the case's in/ directory (inputs copied there),
# CMD runs with IN and OUT set; with a signal, CMD is sent it after 0.3 s.
case_() {
    local name=$1 setup=$2 cmd=$3 sig=${4:-} after_s=${5:-0.3}
    N=$((N + 1))
    local d=$WORK/case$N
    mkdir -p "$d/in" "$d/out"
    cp "$SAMPLE"/* "$d/in/"
    (cd "$d/in" && eval "$setup") >/dev/null 2>&1
    local before after rc
    before=$(cd "$d/in" && find . -type f -exec sha256sum {} + | sort)
    if [[ -n "$sig" ]]; then
        (cd "$d" && IN=$d/in OUT=$d/out eval "exec $cmd") >"$d/stdout" 2>"$d/stderr" &
        local pid=$!
        sleep "$after_s"
        kill "-$sig" "$pid" 2>/dev/null
        wait "$pid"; rc=$?
    else
        (cd "$d" && IN=$d/in OUT=$d/out timeout 120 bash -c "$cmd") >"$d/stdout" 2>"$d/stderr"
        rc=$?
    fi
    after=$(cd "$d/in" && find . -type f -exec sha256sum {} + | sort)
    local changed=no
    [[ "$before" != "$after" ]] && changed=YES
    local left
    left=$( (cd "$d/out" && find . -type f -printf '%P (%s B) ') ; (cd "$d/in" && find . -name '*.tmp' -printf 'in/%P (%s B) ') )
    [[ -z "$left" ]] && left="-"
    # The sentence a user reads: the error, else the first warning, else what the summary
    # reports as trouble (faults, skipped or rejected data), else the row count.
    local msg
    msg=$(grep -m1 '^error' "$d/stderr" || true)
    [[ -z "$msg" ]] && msg=$(grep -h -m1 '^warning' "$d/stderr" "$d/stdout" || true)
    [[ -z "$msg" ]] && msg=$(grep -h -E 'faults|cut|truncat|undecodable|skipped|rejected|backwards' "$d/stdout" "$d/stderr" \
        | grep -v -E '(: 0 |^[^0-9]*0 (used, )?0 rejected|0 non-finite, 0 duplicate, 0 backwards, 0 gaps coasted, 0 saturated)' | head -n 2 | tr '\n' ';' || true)
    [[ -z "$msg" ]] && msg=$(grep -h -m1 -E 'solution rows|epochs scored|written|wrote' "$d/stdout" "$d/stderr" || true)
    [[ -z "$msg" ]] && msg=$(grep -v '^\s*$' "$d/stderr" | tail -n 1)
    [[ -z "$msg" ]] && msg="(silent)"
    msg=$(printf '%s' "$msg" | sed "s#$WORK/case[0-9]*/##g; s#$REPO/##g" | tr '|' '/' | cut -c1-160)
    local nan=no
    grep -q -w -i 'nan' "$d/stdout" "$d/stderr" && nan=YES
    # NaN inside a written CSV counts too.
    if [[ -n "$(find "$d/out" -type f -name '*.csv' -exec grep -l -w -i nan {} + 2>/dev/null)" ]]; then nan=YES; fi
    echo "| $N | $name | $rc | $msg | $changed | $left | $nan |"
}

R="$BIN replay --config \$IN/config.toml --imu \$IN/imu.csv --gnss \$IN/gnss.csv"
# --- replay, CSV inputs
case_ "replay: reference run" ":" "$R --out \$OUT/s.csv"
case_ "replay: IMU empty" ": > imu.csv" "$R --out \$OUT/s.csv"
case_ "replay: IMU garbage" "garbage imu.csv" "$R --out \$OUT/s.csv"
case_ "replay: IMU header only" "head -n1 imu.csv > x && mv x imu.csv" "$R --out \$OUT/s.csv"
case_ "replay: IMU truncated mid-row (5 s)" "truncate_rows imu.csv 500" "$R --out \$OUT/s.csv"
case_ "replay: IMU NaN sample" "nan_row imu.csv 9000" "$R --out \$OUT/s.csv"
case_ "replay: IMU wrong columns" "rename_header imu.csv" "$R --out \$OUT/s.csv"
case_ "replay: IMU time backwards" "swap_rows imu.csv 9000" "$R --out \$OUT/s.csv"
case_ "replay: IMU missing file" "rm imu.csv" "$R --out \$OUT/s.csv"
case_ "replay: GNSS empty" ": > gnss.csv" "$R --out \$OUT/s.csv"
case_ "replay: GNSS garbage" "garbage gnss.csv" "$R --out \$OUT/s.csv"
case_ "replay: GNSS truncated mid-row" "truncate_rows gnss.csv 100" "$R --out \$OUT/s.csv"
case_ "replay: GNSS NaN fix" "nan_row gnss.csv 100" "$R --out \$OUT/s.csv"
case_ "replay: GNSS wrong columns" "rename_header gnss.csv" "$R --out \$OUT/s.csv"
case_ "replay: GNSS time backwards" "swap_rows gnss.csv 100" "$R --out \$OUT/s.csv"
case_ "replay: GNSS jump of 1 km" "awk -F, -v OFS=, 'NR==120{\$2=\$2+0.009}1' gnss.csv > x && mv x gnss.csv" "$R --out \$OUT/s.csv"
case_ "replay: all GNSS excluded, no [initial]" ":" "$R --gnss-outage 0:1000 --out \$OUT/s.csv"
case_ "replay: config empty" ": > config.toml" "$R --out \$OUT/s.csv"
case_ "replay: config garbage" "garbage config.toml 512" "$R --out \$OUT/s.csv"
case_ "replay: config unknown key" "printf '[imu]\nbogus_key = 1\n' >> config.toml" "$R --out \$OUT/s.csv"
case_ "replay: config NaN value" "sed -i '0,/= [0-9.e-]*/s//= nan/' config.toml" "$R --out \$OUT/s.csv"
case_ "replay: config truncated" "cut_half config.toml" "$R --out \$OUT/s.csv"
case_ "replay: --out = IMU" ":" "$R --out \$IN/imu.csv"
case_ "replay: --out = GNSS" ":" "$R --out \$IN/gnss.csv"
case_ "replay: --out = config" ":" "$R --out \$IN/config.toml"
case_ "replay: --out symlink to IMU" "ln -s imu.csv link.csv" "$R --out \$IN/link.csv"
case_ "replay: --out hard link to GNSS" "ln gnss.csv hard.csv" "$R --out \$IN/hard.csv"
case_ "replay: --innovations = IMU" ":" "$R --out \$OUT/s.csv --innovations \$IN/imu.csv"
case_ "replay: --out in a missing directory" ":" "$R --out \$OUT/new/dir/s.csv"
case_ "replay: --out is a directory" ":" "$R --out \$OUT"
case_ "replay: --start after --end" ":" "$R --start 200 --end 100 --out \$OUT/s.csv"
case_ "replay: span without data" ":" "$R --start 10000 --out \$OUT/s.csv"
case_ "replay: --out-rate 1e9" ":" "$R --out-rate 1e9 --end 70 --out \$OUT/s.csv"
case_ "replay: wrong --format (kf-gins on CSV)" ":" "$R --format kf-gins --out \$OUT/s.csv"

# --- KF-GINS text inputs
K=$SHARED/kfgins-track
if [[ -d "$K" ]]; then
    KR="$BIN replay --config $REPO/configs/kfgins-leador-a15.toml --format kf-gins -q"
    case_ "kf-gins: reference run (60 s)" ":" "$KR --imu $K/IMU-synth.txt.gz --gnss $K/GNSS-RTK-real.txt --end 456360 --out \$OUT/s.csv"
    case_ "kf-gins: GNSS garbage" "garbage g.txt" "$KR --imu $K/IMU-synth.txt.gz --gnss \$IN/g.txt --out \$OUT/s.csv"
    case_ "kf-gins: IMU garbage" "garbage i.txt" "$KR --imu \$IN/i.txt --gnss $K/GNSS-RTK-real.txt --out \$OUT/s.csv"
    case_ "kf-gins: IMU .gz cut in half" "cp $K/IMU-synth.txt.gz i.txt.gz && cut_half i.txt.gz" "$KR --imu \$IN/i.txt.gz --gnss $K/GNSS-RTK-real.txt --out \$OUT/s.csv"
    case_ "kf-gins: GNSS NaN row" "head -n 200 $K/GNSS-RTK-real.txt | awk 'NR==50{\$2=\"nan\"}1' > g.txt" "$KR --imu $K/IMU-synth.txt.gz --gnss \$IN/g.txt --end 456500 --out \$OUT/s.csv"
    case_ "kf-gins: SIGINT during a 56 min replay with --smooth" ":" "$KR --imu $K/IMU-synth.txt.gz --gnss $K/GNSS-RTK-real.txt --smooth --out \$OUT/s.csv" INT
    case_ "kf-gins: SIGTERM during a 56 min replay" ":" "$KR --imu $K/IMU-synth.txt.gz --gnss $K/GNSS-RTK-real.txt --out \$OUT/s.csv" TERM
    case_ "kf-gins: GNSS as --format csv" ":" "$BIN replay -q --config $REPO/configs/kfgins-leador-a15.toml --format csv --imu $K/IMU-synth.txt.gz --gnss $K/GNSS-RTK-real.txt --out \$OUT/s.csv"
else
    echo "| - | kf-gins rows skipped: ../shared/data absent | | | | | |"
fi

# --- drone logs
L=$SHARED/logs
if [[ -d "$L" ]]; then
    for log in px4_fmuv5_roboto/px4_fmuv5_roboto.ulg ap_copter_cuavv5_a/ap_copter_cuavv5_a.bin ap_copter_tlog_bruno/ap_copter_tlog_bruno.tlog; do
        f=$(basename "$log"); ext=${f##*.}
        case_ "log .$ext: reference replay" "cp $L/$log log.$ext" "$BIN replay --out \$OUT/s.csv \$IN/log.$ext"
        case_ "log .$ext: empty" ": > log.$ext" "$BIN replay --out \$OUT/s.csv \$IN/log.$ext"
        case_ "log .$ext: garbage" "garbage log.$ext 65536" "$BIN replay --out \$OUT/s.csv \$IN/log.$ext"
        case_ "log .$ext: cut in half" "cp $L/$log log.$ext && cut_half log.$ext" "$BIN replay --out \$OUT/s.csv \$IN/log.$ext"
        case_ "log .$ext: 4 kB of junk inside" "cp $L/$log log.$ext && n=\$(stat -c %s log.$ext) && { head -c \$((n/3)) log.$ext; head -c 4096 /dev/urandom; tail -c +\$((n/3+1)) log.$ext; } > x && mv x log.$ext" "$BIN replay --out \$OUT/s.csv \$IN/log.$ext"
        case_ "log .$ext: replay --out = log" "cp $L/$log log.$ext" "$BIN replay --out \$IN/log.$ext \$IN/log.$ext"
        case_ "log .$ext: compare --out-onboard = log" "cp $L/$log log.$ext" "$BIN compare --out-onboard \$IN/log.$ext \$IN/log.$ext"
        case_ "log .$ext: info on the cut log" "cp $L/$log log.$ext && cut_half log.$ext" "$BIN info \$IN/log.$ext"
    done
    case_ "compare: --out = log" "cp $L/px4_fmuv5_roboto/px4_fmuv5_roboto.ulg log.ulg" "$BIN compare --out \$IN/log.ulg \$IN/log.ulg"
    case_ "compare: a log without an onboard estimate" "cp $L/px4_fmuv5_roboto/px4_fmuv5_roboto.ulg log.ulg" "$BIN compare --out \$OUT/s.csv --out-onboard \$OUT/onboard.csv \$IN/log.ulg"
    case_ "compare: --out-onboard into report --onboard" "cp $L/px4_sitl_mission/px4_sitl_mission.ulg log.ulg" "$BIN compare --out \$OUT/s.csv --out-onboard \$OUT/onboard.csv \$IN/log.ulg && $BIN report --out \$OUT/rep --onboard \$OUT/onboard.csv \$OUT/s.csv"
    case_ "report: shipped estimate.csv as reference" "cp $L/px4_sitl_mission/estimate.csv est.csv" "$BIN report --out \$OUT/rep --reference \$IN/est.csv \$IN/solution.csv"
else
    echo "| - | drone-log rows skipped: ../shared/data absent | | | | | |"
fi

# --- evaluate / report / track on solution files
E="$BIN evaluate --truth \$IN/truth.csv --solution"
case_ "evaluate: reference" ":" "$E \$IN/solution.csv"
case_ "evaluate: solution empty" ": > solution.csv" "$E \$IN/solution.csv"
case_ "evaluate: solution garbage" "garbage solution.csv" "$E \$IN/solution.csv"
case_ "evaluate: solution NaN row" "nan_row solution.csv 500" "$E \$IN/solution.csv"
case_ "evaluate: solution truncated" "truncate_rows solution.csv 3" "$E \$IN/solution.csv"
case_ "evaluate: truth wrong columns" "rename_header truth.csv" "$E \$IN/solution.csv"
case_ "evaluate: --gaps outside the data" ":" "$E \$IN/solution.csv --gaps 5000:60"
case_ "report: solution garbage" "garbage solution.csv" "$BIN report --out \$OUT/rep \$IN/solution.csv"
case_ "report: solution NaN row" "nan_row solution.csv 500" "$BIN report --out \$OUT/rep \$IN/solution.csv"
case_ "report: --out = solution" ":" "$BIN report --out \$IN/solution.csv \$IN/solution.csv"
case_ "report: --track = solution" ":" "$BIN report --out \$OUT/rep --track \$IN/solution.csv \$IN/solution.csv"
case_ "report: missing parent directory" ":" "$BIN report --out \$OUT/a/b/rep --reference \$IN/truth.csv \$IN/solution.csv"
case_ "report: SIGINT" ":" "$BIN report --out \$OUT/rep --reference \$IN/truth.csv \$IN/solution.csv" INT 0.05
case_ "track: --out = solution" ":" "$BIN track --out \$IN/solution.csv \$IN/solution.csv"
case_ "track: solution NaN row" "nan_row solution.csv 500" "$BIN track --out \$OUT/t.geojson \$IN/solution.csv"
case_ "track: unknown extension" ":" "$BIN track --out \$OUT/t.xyz \$IN/solution.csv"
case_ "track: missing parent directory" ":" "$BIN track --out \$OUT/a/t.gpx \$IN/solution.csv"

# --- calibrate, allan, config, baseline, simulate, run
C="$BIN calibrate --config \$IN/config.toml --imu \$IN/imu.csv --gnss \$IN/gnss.csv -q"
case_ "calibrate: --out = config" ":" "$C --apply --out \$IN/config.toml"
case_ "calibrate: IMU garbage" "garbage imu.csv" "$C --apply --out \$OUT/c.toml"
case_ "allan: empty" ": > imu.csv" "$BIN allan \$IN/imu.csv"
case_ "allan: garbage" "garbage imu.csv" "$BIN allan \$IN/imu.csv"
case_ "allan: --out-dir = the IMU file" ":" "$BIN allan --out-dir \$IN/imu.csv \$IN/imu.csv"
case_ "config check: garbage" "garbage config.toml 512" "$BIN config check \$IN/config.toml"
case_ "config check: unknown key" "printf '[gnss]\nlever_arm = [0,0,0]\n' >> config.toml" "$BIN config check \$IN/config.toml"
case_ "baseline: speed garbage" "garbage speed.csv" "$BIN baseline --speed \$IN/speed.csv"
case_ "baseline: GNSS NaN fix" "nan_row gnss.csv 100" "$BIN baseline --gnss \$IN/gnss.csv"
case_ "simulate: --out-dir = a file" ":" "$BIN simulate --duration-s 10 --out-dir \$IN/imu.csv"
case_ "config from-log: garbage" "garbage log.bin 4096" "$BIN config from-log \$IN/log.bin"
case_ "run: missing serial ports" "printf '[sources.imu_serial]\nport = \"/dev/nonexistent-imu\"\nbaud = 115200\n[sources.gnss_nmea]\nport = \"/dev/nonexistent-gnss\"\nbaud = 9600\n[sinks]\ncsv = \"live.csv\"\n' > live.toml" "cd \$OUT && $BIN run --config \$IN/config.toml --live \$IN/live.toml --duration-s 2"
