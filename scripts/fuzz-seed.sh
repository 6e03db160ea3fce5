#!/usr/bin/env bash
# Seed the cargo-fuzz corpora from the real logs and reference files in ../shared/data (and
# the sample drive in data/): heads of each file, a few kB to 64 kB, so that inputs start
# with real definitions and records. Corpora go to $CARGO_TARGET_DIR/corpus/<target>, never
# into the repository. Usage: scripts/fuzz-seed.sh   (then scripts/fuzz.sh)
set -euo pipefail
cd "$(dirname "$0")/.."
D=${SHARED_DATA:-../shared/data}
C=${CARGO_TARGET_DIR:-fuzz/target}/corpus
[ -d "$D" ] || { echo "skipped: $D not found"; exit 0; }
mkdir -p "$C"/{tlog,ulog,dataflash,nmea,imu_line,kfgins,csv,solution,config}
for f in "$D"/logs/*/*.tlog; do b=$(basename "$f" .tlog)
    head -c 65536 "$f" >"$C/tlog/$b-64k"; head -c 4096 "$f" >"$C/tlog/$b-4k"; done
for f in "$D"/logs/*/*.ulg; do b=$(basename "$f" .ulg)
    head -c 65536 "$f" >"$C/ulog/$b-64k"; head -c 16384 "$f" >"$C/ulog/$b-16k"; done
for f in "$D"/logs/*/*.bin; do b=$(basename "$f" .bin)
    head -c 65536 "$f" >"$C/dataflash/$b-64k"; head -c 8192 "$f" >"$C/dataflash/$b-8k"; done
K=$D/kfgins-track
head -c 4096 "$K/GNSS-synth.txt" >"$C/kfgins/gnss"
head -c 4096 "$K/GNSS-RTK-real.txt" >"$C/kfgins/rtk"
head -c 4096 "$K/truth-synth-10hz.nav" >"$C/kfgins/truth"
{ zcat "$K/IMU-synth.txt.gz" || true; } | head -c 4096 >"$C/kfgins/imu"
head -c 1024 "$C/kfgins/imu" | gzip -c >"$C/kfgins/imu-gz"
for s in car_mems drone_mems; do
    for k in imu gnss truth; do head -c 4096 "$D/gnss-ins-sim/$s/$k.csv" >"$C/csv/$s-$k"; done
    head -c 4096 "$D/gnss-ins-sim/$s/imu.csv" >"$C/imu_line/$s"
    tail -c 2048 "$D/gnss-ins-sim/$s/imu.csv" >"$C/imu_line/$s-tail"
done
head -c 4096 data/sample-car/gnss.csv >"$C/csv/sample-gnss"
{ zcat data/sample-car/imu.csv.gz || true; } | head -c 4096 >"$C/csv/sample-imu"
head -c 2048 "$C/csv/sample-imu" | gzip -c >"$C/csv/sample-imu-gz"
cp configs/*.toml "$C/config/"
cp data/sample-car/config.toml "$C/config/sample-car.toml"
# NMEA: GGA + RMC + GST epochs made from the sample drive's fixes.
python3 - "$C/nmea" <<'PY'
import csv, math, sys
def cs(body):
    c = 0
    for ch in body[1:]:
        c ^= ord(ch)
    return f"{body}*{c:02X}\r\n"
def ddmm(deg, pos, neg, wd):
    d = abs(deg); D = int(d)
    return f"{D:0{wd}d}{(d - D) * 60:09.6f},{pos if deg >= 0 else neg}"
def hms(t):
    t %= 86400
    return f"{int(t // 3600):02d}{int(t % 3600 // 60):02d}{t % 60:05.2f}"
out = []
for r in csv.DictReader(open("data/sample-car/gnss.csv")):
    t = float(r["t_s"]); la = ddmm(float(r["lat_deg"]), "N", "S", 2)
    lo = ddmm(float(r["lon_deg"]), "E", "W", 3)
    vn, ve = float(r["vel_n"]), float(r["vel_e"])
    sog = math.hypot(vn, ve) / 0.514444; cog = math.degrees(math.atan2(ve, vn)) % 360
    out.append(cs(f"$GPGGA,{hms(t)},{la},{lo},1,12,0.8,{float(r['height_m']):.3f},M,0.0,M,,"))
    out.append(cs(f"$GPRMC,{hms(t)},A,{la},{lo},{sog:.4f},{cog:.3f},010126,,,A"))
    out.append(cs(f"$GPGST,{hms(t)},1.0,1.5,1.5,0.0,{r['std_n']},{r['std_e']},{r['std_d']}"))
for i in range(0, 60, 6):
    open(f"{sys.argv[1]}/sample-{i}", "w").write("".join(out[i * 3:(i + 6) * 3]))
PY
echo "corpora seeded under $C:"; for t in "$C"/*; do echo "  $(basename "$t"): $(ls "$t" | wc -l) files"; done
echo "the solution corpus needs a solution CSV: head -c 4096 SOLUTION.csv > $C/solution/head"
