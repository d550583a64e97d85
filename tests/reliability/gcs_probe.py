"""A ground station in its own process (pymavlink), for test_mavlink_gcs.py.

``python gcs_probe.py PORT PARAM1 [PARAM1 …]``: listens on udpin:127.0.0.1:PORT, waits for
the gateway's HEARTBEAT, sends one COMMAND_LONG tare (31010) per PARAM1 and prints one
JSON line per command: the COMMAND_ACK result and the STATUSTEXT that followed, put
together from its MAVLink 2 chunks (``id``, ``chunk_seq``) as a ground station does.
"""

from __future__ import annotations

import json
import os
import sys
import time

os.environ.setdefault("MAVLINK20", "1")

from pymavlink import mavutil


def main() -> None:
    port = int(sys.argv[1])
    conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255,
                                      source_component=190, dialect="common")
    if conn.recv_match(type="HEARTBEAT", blocking=True, timeout=30) is None:
        print(json.dumps({"error": "no heartbeat"}), flush=True)
        return
    for arg in sys.argv[2:]:
        conn.mav.command_long_send(1, 158, 31010, 0, float(arg), 0, 0, 0, 0, 0, 0)
        ack = None
        chunks: dict[int, bytes] = {}
        text_id = None
        deadline = time.monotonic() + 10
        done = False
        while time.monotonic() < deadline and not done:
            m = conn.recv_match(type=["COMMAND_ACK", "STATUSTEXT"], blocking=True, timeout=0.5)
            if m is None:
                done = ack == 0
                continue
            if m.get_type() == "COMMAND_ACK" and m.command == 31010:
                ack = int(m.result)
                done = ack == 0
            elif m.get_type() == "STATUSTEXT" and ack is not None:
                raw = m.text.encode() if isinstance(m.text, str) else bytes(m.text)
                text_id = m.id
                chunks[m.chunk_seq] = raw
                done = len(raw.rstrip(b"\0")) < 50
        text = b"".join(chunks[k] for k in sorted(chunks)).rstrip(b"\0").decode("utf-8",
                                                                                "replace")
        print(json.dumps({"param1": arg, "ack": ack, "text": text, "id": text_id,
                          "chunks": len(chunks)}), flush=True)
    conn.close()


if __name__ == "__main__":
    main()
