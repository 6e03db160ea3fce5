"""Write the gnss-ins-sim car_mems set as ROS bags with the `rosbags` package.

Usage: python write_rosbags.py CAR_MEMS_DIR OUT_DIR

An independent writer for tests/ros.rs: the data published the way a ROS driver would
(REP-103/105: IMU body x forward, y left, z up; NavSatFix with its ENU covariance; GNSS
velocity as an ENU geometry_msgs/TwistWithCovarianceStamped; the sensors' frames on
/tf_static), serialised by rosbags' own type stores (CDR for ROS 2, ROS 1 for ROS 1), in
three containers:

- OUT_DIR/car_mcap/   ROS 2 bag, MCAP storage (Jazzy message definitions)
- OUT_DIR/car_db3/    ROS 2 bag, SQLite3 storage (Humble message definitions)
- OUT_DIR/car.bag     ROS 1 bag v2.0, lz4 chunks (Noetic message definitions)

Prints one JSON line: the storage file of each bag and the message count per topic.
"""

import csv
import json
import sys
from decimal import ROUND_HALF_EVEN, Decimal
from pathlib import Path

import numpy as np
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Writer2
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

IMU = "sensor_msgs/msg/Imu"
FIX = "sensor_msgs/msg/NavSatFix"
TWIST = "geometry_msgs/msg/TwistWithCovarianceStamped"
TF = "tf2_msgs/msg/TFMessage"


def rows(path):
    """The CSV's data rows as (time text, floats of the other columns)."""
    with open(path, newline="") as f:
        r = csv.reader(f)
        next(r)
        return [(c[0].strip(), [float(x) for x in c[1:]]) for c in r]


def stamp(t_text):
    """(sec, nanosec) of a CSV time, exactly as written (no binary float on the way)."""
    t = Decimal(t_text)
    sec = int(t // 1)
    nsec = int(((t - sec) * 1_000_000_000).to_integral_value(ROUND_HALF_EVEN))
    return sec, nsec


def make_header(ts, st, frame):
    """A std_msgs/Header at (sec, nsec); ROS 1's carries a sequence number too."""
    m = ts.types
    H = m["std_msgs/msg/Header"]
    extra = {"seq": 0} if "seq" in H.__dataclass_fields__ else {}
    return H(stamp=m["builtin_interfaces/msg/Time"](sec=st[0], nanosec=st[1]), frame_id=frame, **extra)


def messages(d):
    """(topic, type, (sec, nsec), build(typestore)) in time order, as the CSV replay sees them."""
    imu, gnss = rows(d / "imu.csv"), rows(d / "gnss.csv")
    out = []

    def tf(ts):
        m = ts.types
        ident = m["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)

        def one(child):
            # The simulation has no lever arm and no mounting: both sensors sit at the
            # base's origin with its axes.
            return m["geometry_msgs/msg/TransformStamped"](
                header=make_header(ts, (0, 0), "base_link"),
                child_frame_id=child,
                transform=m["geometry_msgs/msg/Transform"](
                    translation=m["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0),
                    rotation=ident,
                ),
            )

        # One message holding both transforms, as robot_state_publisher latches them.
        return m[TF](transforms=[one("imu_link"), one("gps")])

    out.append(("/tf_static", TF, (0, 0), tf))

    def header(ts, st, frame):
        return make_header(ts, st, frame)

    def fix(st, r):
        def build(ts):
            m = ts.types
            # NED std -> ENU variances on the diagonal (row-major 3x3).
            cov = np.zeros(9)
            cov[0], cov[4], cov[8] = r[7] ** 2, r[6] ** 2, r[8] ** 2
            S = m["sensor_msgs/msg/NavSatStatus"]
            return m[FIX](
                header=header(ts, st, "gps"),
                status=S(status=S.STATUS_FIX, service=S.SERVICE_GPS),
                latitude=r[0],
                longitude=r[1],
                altitude=r[2],
                position_covariance=cov,
                position_covariance_type=m[FIX].COVARIANCE_TYPE_DIAGONAL_KNOWN,
            )

        return build

    def vel(st, r):
        def build(ts):
            m = ts.types
            V = m["geometry_msgs/msg/Vector3"]
            # NED velocity -> ENU; the linear part of the 6x6 covariance (row-major).
            cov = np.zeros(36)
            cov[0], cov[7], cov[14] = r[10] ** 2, r[9] ** 2, r[11] ** 2
            return m[TWIST](
                header=header(ts, st, "gps"),
                twist=m["geometry_msgs/msg/TwistWithCovariance"](
                    twist=m["geometry_msgs/msg/Twist"](
                        linear=V(x=r[4], y=r[3], z=-r[5]), angular=V(x=0.0, y=0.0, z=0.0)
                    ),
                    covariance=cov,
                ),
            )

        return build

    def imu_msg(st, r):
        def build(ts):
            m = ts.types
            V = m["geometry_msgs/msg/Vector3"]
            ocov = np.zeros(9)
            ocov[0] = -1.0  # no orientation estimate (REP-145)
            # FRD -> FLU: y and z change sign.
            return m[IMU](
                header=header(ts, st, "imu_link"),
                orientation=m["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
                orientation_covariance=ocov,
                angular_velocity=V(x=r[0], y=-r[1], z=-r[2]),
                angular_velocity_covariance=np.zeros(9),
                linear_acceleration=V(x=r[3], y=-r[4], z=-r[5]),
                linear_acceleration_covariance=np.zeros(9),
            )

        return build

    i = g = 0
    while i < len(imu) or g < len(gnss):
        if g < len(gnss) and (i >= len(imu) or float(gnss[g][0]) <= float(imu[i][0])):
            st = stamp(gnss[g][0])
            out.append(("/fix", FIX, st, fix(st, gnss[g][1])))
            out.append(("/vel", TWIST, st, vel(st, gnss[g][1])))
            g += 1
        else:
            # The simulator's row k holds over [t_k, t_k+1); a ROS IMU message's rates hold
            # over the interval ending at its stamp: row k is published at t_k+1, and the
            # first message (at t_0) only starts the clock, as the CSV's first row does.
            st = stamp(imu[i][0])
            out.append(("/imu/data", IMU, st, imu_msg(st, imu[max(i - 1, 0)][1])))
            i += 1
    return out


def ns(st):
    return st[0] * 1_000_000_000 + st[1]


def write2(path, plugin, store, msgs):
    ts = get_typestore(store)
    with Writer2(path, version=Writer2.VERSION_LATEST, storage_plugin=plugin) as w:
        conns = {}
        for topic, ty, st, build in msgs:
            if topic not in conns:
                conns[topic] = w.add_connection(topic, ty, typestore=ts)
            w.write(conns[topic], ns(st), ts.serialize_cdr(build(ts), ty))
    files = sorted(p for p in Path(path).iterdir() if p.suffix in (".mcap", ".db3"))
    assert len(files) == 1, files
    return str(files[0])


def write1(path, msgs):
    ts = get_typestore(Stores.ROS1_NOETIC)
    # rosbags' Noetic store lacks tf2_msgs: its one-line definition from the ROS 1 package.
    ts.register(get_types_from_msg("geometry_msgs/TransformStamped[] transforms", TF))
    w = Writer1(path)
    w.set_compression(Writer1.CompressionFormat.LZ4)
    with w:
        conns = {}
        for topic, ty, st, build in msgs:
            if topic not in conns:
                conns[topic] = w.add_connection(topic, ty, typestore=ts)
            w.write(conns[topic], ns(st), ts.serialize_ros1(build(ts), ty))
    return str(path)


def main():
    d, out = Path(sys.argv[1]), Path(sys.argv[2])
    out.mkdir(parents=True, exist_ok=True)
    msgs = messages(d)
    counts = {}
    for topic, *_ in msgs:
        counts[topic] = counts.get(topic, 0) + 1
    bags = {
        "mcap": write2(out / "car_mcap", StoragePlugin.MCAP, Stores.ROS2_JAZZY, msgs),
        "db3": write2(out / "car_db3", StoragePlugin.SQLITE3, Stores.ROS2_HUMBLE, msgs),
        "bag": write1(out / "car.bag", msgs),
    }
    print(json.dumps({"bags": bags, "counts": counts}))


if __name__ == "__main__":
    main()
