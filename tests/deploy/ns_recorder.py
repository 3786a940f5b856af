"""A read-only observer process: records what the robot publishes, as seen from its "host".

The deployment tests run it inside a network namespace (the test process itself is outside
every namespace), with the ``monitor`` identity. It writes:

- ``PREFIX.status.jsonl``: one JSON line per ``status`` (flushed at once, so that a test can
  wait on it while it runs);
- ``PREFIX.refs`` (with ``--references``): every ``reference`` payload as received, each behind
  a ``<ddI`` record header (monotonic receive time, wall-clock receive time, length).

Receive times are ``time.monotonic()``: one clock for every namespace of the machine, so they
compare with the relay's partition times.

    python ns_recorder.py --zenoh-config monitor.json5 --connect tls/10.77.1.1:7447 --out DIR/op [--references]
"""

from __future__ import annotations

import argparse
import json
import signal
import struct
import threading
import time

import zenoh

from seiko.protocol import Keys, ProtocolError, Status

RECORD = struct.Struct("<ddI")


class Recorder:
    def __init__(self, session: zenoh.Session, keys: Keys, prefix: str, references: bool) -> None:
        self._lock = threading.Lock()
        self._status = open(f"{prefix}.status.jsonl", "w")
        self._refs = open(f"{prefix}.refs", "wb") if references else None
        self._token = session.liveliness().declare_token(keys.alive("monitor", "recorder"))
        self._subscribers = [session.declare_subscriber(keys.status, self._on_status)]
        if references:
            self._subscribers.append(session.declare_subscriber(keys.reference, self._on_reference))

    def _on_status(self, sample: zenoh.Sample) -> None:
        now, wall = time.monotonic(), time.time()
        try:
            status = Status.decode(sample.payload.to_bytes())
        except ProtocolError as error:
            line = {"t": now, "error": str(error)}
        else:
            line = {
                "t": now, "wall": wall, "seq": status.header.seq, "state": status.state,
                "lease_holder": status.lease_holder, "ticks": status.ticks, "events": status.events,
                "faults": status.faults, "rejections": status.rejections,
                "effectors": {e.name: e.position.tolist() for e in status.effectors},
            }
        with self._lock:
            self._status.write(json.dumps(line) + "\n")
            self._status.flush()

    def _on_reference(self, sample: zenoh.Sample) -> None:
        payload = sample.payload.to_bytes()  # decoded by the test, not here: keep up with 500 Hz
        with self._lock:
            self._refs.write(RECORD.pack(time.monotonic(), time.time(), len(payload)) + payload)

    def close(self) -> None:
        for entity in (*self._subscribers, self._token):
            entity.undeclare()
        with self._lock:
            self._status.close()
            if self._refs:
                self._refs.close()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--zenoh-config", required=True)
    parser.add_argument("--connect", required=True)
    parser.add_argument("--out", required=True, help="path prefix of the recordings")
    parser.add_argument("--references", action="store_true", help="also record every reference")
    parser.add_argument("--robot-id", default="robot")
    args = parser.parse_args()
    stop = threading.Event()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stop.set())
    config = zenoh.Config.from_file(args.zenoh_config)
    config.insert_json5("connect/endpoints", json.dumps([args.connect]))
    session = zenoh.open(config)
    recorder = Recorder(session, Keys(args.robot_id), args.out, args.references)
    while not stop.wait(0.1):
        pass
    recorder.close()
    try:
        session.close()
    except Exception:  # noqa: BLE001 - a router cut off by the test's partition: nothing to do
        pass
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
