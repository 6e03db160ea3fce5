"""Decode every message of an MCAP written by `navfuse replay --out FILE.mcap` with the
independent Python readers (mcap, mcap-ros2-support, mcap-ros1-support) and compare its
positions with the solution CSV of the same run.

Usage: check_mcap.py SOLUTION.mcap SOLUTION.csv; prints one JSON object; exit 1 on any
message that does not decode."""

import csv
import json
import sys
from collections import Counter

from mcap.reader import make_reader
from mcap_ros1.decoder import DecoderFactory as Ros1Decoders
from mcap_ros2.decoder import DecoderFactory as Ros2Decoders


def main():
    mcap_path, csv_path = sys.argv[1], sys.argv[2]
    factories = {"cdr": Ros2Decoders(), "ros1": Ros1Decoders()}
    decoders = {}
    counts, failures = Counter(), Counter()
    fixes, navsat = [], []
    with open(mcap_path, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages():
            try:
                if channel.message_encoding == "json":
                    m = json.loads(message.data)
                else:
                    key = channel.id
                    if key not in decoders:
                        decoders[key] = factories[channel.message_encoding].decoder_for(
                            channel.message_encoding, schema
                        )
                    m = decoders[key](message.data)
            except Exception as e:  # noqa: BLE001 - every failure is counted and reported
                failures[channel.topic] += 1
                continue
            counts[channel.topic] += 1
            if channel.topic == "/navfuse/fix":
                fixes.append((m["latitude"], m["longitude"]))
            elif channel.topic == "/navfuse/navsatfix":
                navsat.append((m.latitude, m.longitude, m.altitude))
    with open(csv_path) as f:
        rows = [(float(r["lat_deg"]), float(r["lon_deg"]), float(r["height_m"])) for r in csv.DictReader(f)]
    d_fix = max((max(abs(a[0] - b[0]), abs(a[1] - b[1])) for a, b in zip(fixes, rows)), default=None)
    d_nav = max(
        (max(abs(a[0] - b[0]), abs(a[1] - b[1]), abs(a[2] - b[2]) * 1e-5) for a, b in zip(navsat, rows)),
        default=None,
    )
    print(
        json.dumps(
            {
                "counts": counts,
                "failures": failures,
                "rows": len(rows),
                "max_fix_diff_deg": d_fix,
                "max_navsatfix_diff_deg": d_nav,
            }
        )
    )
    sys.exit(1 if failures else 0)


main()
