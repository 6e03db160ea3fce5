"""A Foxglove WebSocket client for tests/live.rs, on the `websockets` package (independent of
navfuse's server): connects with the subprotocol foxglove.websocket.v1 (retrying until the
server listens), reads the server info and the advertisement, subscribes to every channel,
prints "subscribed", then decodes every message-data frame (opcode 0x01, subscription id
uint32 LE, timestamp uint64 LE ns, payload) as JSON and checks it against the JSON schema its
channel advertised (every property present, of its type). Prints "first" when the first
message arrives, and at the end (the server closed, or --max-wall-s) one JSON report line.
"""

import argparse
import json
import math
import struct
import sys
import time

from websockets.exceptions import ConnectionClosed, InvalidHandshake
from websockets.sync.client import connect

SUBPROTOCOL = "foxglove.websocket.v1"


def schema_errors(value, schema, path="$"):
    """What in `value` does not fit `schema` (type, properties, array length)."""
    errors = []
    kind = schema.get("type")
    if kind == "object":
        if not isinstance(value, dict):
            return [f"{path}: not an object"]
        for name, sub in schema.get("properties", {}).items():
            if name not in value:
                errors.append(f"{path}.{name}: missing")
            else:
                errors += schema_errors(value[name], sub, f"{path}.{name}")
    elif kind == "number":
        if not isinstance(value, (int, float)) or isinstance(value, bool):
            errors.append(f"{path}: not a number")
        elif not math.isfinite(value):
            errors.append(f"{path}: not finite")
    elif kind == "integer":
        if not isinstance(value, int) or isinstance(value, bool):
            errors.append(f"{path}: not an integer")
    elif kind == "string":
        if not isinstance(value, str):
            errors.append(f"{path}: not a string")
    elif kind == "array":
        if not isinstance(value, list):
            return [f"{path}: not an array"]
        if "minItems" in schema and len(value) < schema["minItems"]:
            errors.append(f"{path}: too short")
        for i, item in enumerate(value):
            errors += schema_errors(item, schema.get("items", {}), f"{path}[{i}]")
    if "enum" in schema and value not in schema["enum"]:
        errors.append(f"{path}: {value!r} not in {schema['enum']}")
    return errors


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--url", required=True)
    ap.add_argument("--max-wall-s", type=float, default=60.0)
    a = ap.parse_args()
    end = time.monotonic() + a.max_wall_s

    ws = None
    while ws is None:
        try:
            ws = connect(a.url, subprotocols=[SUBPROTOCOL], open_timeout=2, max_size=2**24)
        except (OSError, InvalidHandshake, TimeoutError):
            if time.monotonic() > end:
                print(json.dumps({"error": "could not connect"}))
                return 1
            time.sleep(0.1)
    with ws:
        report = session(ws, end)
    print(json.dumps(report), flush=True)
    return 0


def session(ws, end):
    """Hello, subscribe to everything, decode until the server closes or `end`."""
    report = {"subprotocol": ws.subprotocol, "texts": [], "errors": [], "closed": False}
    info = json.loads(ws.recv(timeout=10))
    report["server"] = info.get("name")
    report["first_op"] = info.get("op")
    adv = json.loads(ws.recv(timeout=10))
    report["second_op"] = adv.get("op")
    channels = {c["id"]: c for c in adv["channels"]}
    schemas = {}
    subscriptions = []
    for i, (cid, c) in enumerate(sorted(channels.items())):
        if c.get("encoding") != "json" or c.get("schemaEncoding") != "jsonschema":
            report["errors"].append(f"channel {cid}: encoding {c.get('encoding')}")
        schemas[100 + i] = (c["topic"], c["schemaName"], json.loads(c["schema"]))
        subscriptions.append({"id": 100 + i, "channelId": cid})
    ws.send(json.dumps({"op": "subscribe", "subscriptions": subscriptions}))
    print("subscribed", flush=True)

    counts = {topic: 0 for topic, _, _ in schemas.values()}
    fixes, statuses = [], []
    first = True
    while time.monotonic() < end:
        try:
            m = ws.recv(timeout=1)
        except TimeoutError:
            continue
        except ConnectionClosed:
            report["closed"] = True
            break
        if isinstance(m, str):
            report["texts"].append(json.loads(m).get("op"))
            continue
        if first:
            print("first", flush=True)
            first = False
        if m[0] != 0x01 or len(m) < 13:
            report["errors"].append(f"binary opcode {m[0]}, {len(m)} bytes")
            continue
        sub, t_ns = struct.unpack_from("<IQ", m, 1)
        if sub not in schemas:
            report["errors"].append(f"unknown subscription {sub}")
            continue
        topic, name, schema = schemas[sub]
        try:
            msg = json.loads(m[13:])
        except ValueError as e:
            report["errors"].append(f"{topic}: {e}")
            continue
        errs = schema_errors(msg, schema)
        if errs:
            report["errors"].append(f"{topic} ({name}): {errs[:3]}")
        ts = msg.get("timestamp", {})
        if ts.get("sec", -1) * 1_000_000_000 + ts.get("nsec", -1) != t_ns:
            report["errors"].append(f"{topic}: timestamp {ts} is not the frame's {t_ns} ns")
        counts[topic] += 1
        if name == "foxglove.LocationFix":
            fixes.append([t_ns, msg["latitude"], msg["longitude"], msg["altitude"]])
        elif name == "navfuse.Status":
            statuses.append(msg["status"])
    report["counts"] = counts
    report["fixes"] = fixes
    report["statuses"] = sorted(set(statuses))
    report["errors"] = report["errors"][:20]
    return report


if __name__ == "__main__":
    sys.exit(main())
