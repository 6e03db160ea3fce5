#!/usr/bin/env python3
"""Play a gnss-ins-sim set (imu.csv, gnss.csv) as a MAVLink 2 autopilot over UDP with pymavlink.

An independent MAVLink implementation for navfuse's live test: HEARTBEAT at 1 Hz (of sample
time), HIGHRES_IMU for every IMU row and GPS_RAW_INT for every GNSS row, in time order, sent
`--speed` times faster than real time to 127.0.0.1. It answers COMMAND_LONG with COMMAND_ACK
(accepted) and, at the end, prints one JSON line saying what it sent and which
SET_MESSAGE_INTERVAL requests it saw.

With `--reboot-at-s T` the autopilot "reboots" T seconds into the data: from there its clock
(time_usec of every message) starts again at 0.5 s while the data go on, as after a reboot in
flight. With `--tlog FILE` every frame sent is also written to FILE as a tlog (an 8-byte
big-endian microsecond stamp, then the frame), so the same bytes can be replayed.

Only loopback addresses are accepted; the run is bounded by the data and `--max-wall-s`.
"""

import argparse
import csv
import json
import math
import os
import struct
import sys
import time

os.environ["MAVLINK20"] = "1"  # before pymavlink is imported: GPS_RAW_INT extensions need v2
from pymavlink import mavutil  # noqa: E402
from pymavlink.dialects.v20 import ardupilotmega as mav  # noqa: E402

HIGHRES_ACC_GYRO = 0x3F  # HIGHRES_IMU fields_updated: xacc..zacc, xgyro..zgyro


def rows(path):
    with open(path, newline="") as f:
        r = csv.reader(f)
        next(r)
        for row in r:
            yield [float(x) for x in row]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", required=True, help="folder with imu.csv and gnss.csv")
    ap.add_argument("--port", type=int, required=True, help="navfuse's udpin port on 127.0.0.1")
    ap.add_argument("--speed", type=float, default=20.0)
    ap.add_argument("--wait-s", type=float, default=1.0, help="heartbeats before the data")
    ap.add_argument("--max-wall-s", type=float, default=120.0)
    ap.add_argument("--reboot-at-s", type=float, default=None)
    ap.add_argument("--tlog", default=None)
    a = ap.parse_args()

    conn = mavutil.mavlink_connection(
        f"udpout:127.0.0.1:{a.port}", source_system=1, source_component=1, dialect="ardupilotmega"
    )
    m = conn.mav
    tlog = open(a.tlog, "wb") if a.tlog else None
    stamp = [0]

    def logged(send, *fields):
        """Send one message and, with --tlog, write its bytes with the current stamp."""
        msg = send(*fields)
        m.send(msg)
        if tlog is not None:
            tlog.write(struct.pack(">Q", stamp[0]) + bytes(msg.get_msgbuf()))

    seen_intervals = []
    commands = 0

    def service():
        nonlocal commands
        while True:
            msg = conn.recv_match(blocking=False)
            if msg is None:
                return
            if msg.get_type() == "COMMAND_LONG":
                commands += 1
                if msg.command == mav.MAV_CMD_SET_MESSAGE_INTERVAL:
                    seen_intervals.append([int(msg.param1), float(msg.param2)])
                logged(m.command_ack_encode, msg.command, mav.MAV_RESULT_ACCEPTED)

    def heartbeat():
        logged(m.heartbeat_encode, mav.MAV_TYPE_QUADROTOR, mav.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0, mav.MAV_STATE_ACTIVE)

    # Announce ourselves so navfuse learns our address and asks for streams.
    end = time.monotonic() + a.wait_s
    while time.monotonic() < end:
        heartbeat()
        time.sleep(0.1)
        service()

    imu = list(rows(os.path.join(a.data, "imu.csv")))
    gnss = list(rows(os.path.join(a.data, "gnss.csv")))
    sent = {"HIGHRES_IMU": 0, "GPS_RAW_INT": 0, "HEARTBEAT": 0}
    start = time.monotonic()
    t0 = imu[0][0]
    next_hb = t0
    g = 0
    # The autopilot's clock: the data's time, restarted at 0.5 s by the reboot.
    reboot = None if a.reboot_at_s is None else t0 + a.reboot_at_s
    clock = lambda t: t if reboot is None or t < reboot else t - reboot + 0.5  # noqa: E731
    for r in imu:
        t = r[0]
        stamp[0] = int(round(t * 1e6))
        if time.monotonic() - start > a.max_wall_s:
            break
        # Pace: never ahead of sample time / speed.
        lag = (t - t0) / a.speed - (time.monotonic() - start)
        if lag > 0.002:
            time.sleep(lag)
            service()
        while g < len(gnss) and gnss[g][0] <= t:
            c = gnss[g]
            vn, ve = c[4], c[5]
            speed = (vn * vn + ve * ve) ** 0.5
            cog = math.degrees(math.atan2(ve, vn)) % 360.0
            logged(
                m.gps_raw_int_encode,
                int(round(clock(c[0]) * 1e6)),
                mav.GPS_FIX_TYPE_3D_FIX,
                int(round(c[1] * 1e7)),
                int(round(c[2] * 1e7)),
                int(round(c[3] * 1e3)),
                100,  # eph: HDOP 1.0
                100,
                int(round(speed * 100)),
                int(round(cog * 100)) % 36000,
                12,
                int(round(c[3] * 1e3)),  # alt_ellipsoid
                int(round(c[7] * 1e3)),  # h_acc
                int(round(c[9] * 1e3)),  # v_acc
                int(round(c[10] * 1e3)),  # vel_acc
                0,
                0,
            )
            sent["GPS_RAW_INT"] += 1
            g += 1
        if t >= next_hb:
            heartbeat()
            sent["HEARTBEAT"] += 1
            next_hb += 1.0
        logged(
            m.highres_imu_encode,
            int(round(clock(t) * 1e6)),
            r[4], r[5], r[6],
            r[1], r[2], r[3],
            0.0, 0.0, 0.0,
            0.0, 0.0, 0.0, 0.0,
            HIGHRES_ACC_GYRO,
            0,
        )
        sent["HIGHRES_IMU"] += 1
    service()
    if tlog is not None:
        tlog.close()
    print(json.dumps({
        "sent": sent,
        "wall_s": round(time.monotonic() - start, 3),
        "commands": commands,
        "set_message_interval": seen_intervals,
    }))
    sys.stdout.flush()


if __name__ == "__main__":
    main()
