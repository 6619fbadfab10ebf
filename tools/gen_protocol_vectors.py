#!/usr/bin/env python3
"""Writes docs/protocol-vectors.json: byte-exact frames of protocol version 1 and what each
must produce, from this independent implementation (smarod_wire.py). The Rust tests
(crates/hal-arduino/tests/vectors.rs) and the firmware host tests (firmware/host-tests) both
check themselves against the file. Run: python3 tools/gen_protocol_vectors.py"""
import json
import os
import struct

from smarod_wire import cobs_encode, crc16_ccitt_false, frame, message

HERE = os.path.dirname(os.path.abspath(__file__))
OUT = os.path.join(HERE, "..", "docs", "protocol-vectors.json")

ACK, NACK = 0xA0, 0xA1


def ack(seq, ref):
    return frame(message(ACK, seq, bytes([ref]))).hex()


def nack(seq, ref, code):
    return frame(message(NACK, seq, bytes([ref, code]))).hex()


def f32(v):
    return struct.unpack("<f", struct.pack("<f", v))[0]


# The state every "response" below assumes: a fresh device (blank EEPROM, power-on reset, no
# load-cell reading yet, default safety config, clock at 0).
hello_reply_fresh = struct.pack("<3BBBHHHBB", 0, 1, 0, 1, 3, 50, 250, 9000, 1, 0)

to_device = [
    ("hello", 0x01, 1, b"", {}, frame(message(0x81, 1, hello_reply_fresh)).hex()),
    ("set_duties", 0x02, 2, struct.pack("<3H", 2500, 0, 10000), {"duty": [2500, 0, 10000]}, ack(2, 0x02)),
    ("heartbeat", 0x03, 3, b"", {}, ack(3, 0x03)),
    ("tare", 0x04, 4, bytes([7]), {"mask": 7}, nack(4, 0x04, 10)),
    ("set_calibration", 0x05, 5, struct.pack("<BiF".replace("F", "f"), 1, -123456, 2.5),
     {"channel": 1, "offset_counts": -123456, "scale_un_per_count": 2.5}, ack(5, 0x05)),
    ("get_calibration", 0x06, 6, bytes([2]), {"channel": 2},
     frame(message(0x86, 6, struct.pack("<Bifb".replace("b", "B"), 2, 0, 1.0, 0))).hex()),
    ("set_pump", 0x07, 7, bytes([1]), {"on": 1}, ack(7, 0x07)),
    ("set_config", 0x08, 8, struct.pack("<HHIH", 500, 8000, 30000, 6000),
     {"watchdog_ms": 500, "duty_cap": 8000, "max_heat_ms": 30000, "heat_threshold": 6000}, ack(8, 0x08)),
    ("get_stats", 0x09, 9, b"", {},
     frame(message(0x89, 9, struct.pack("<8I", 1, 0, 0, 0, 0, 0, 0, 0))).hex()),
    ("reboot", 0x0A, 10, b"", {}, ack(10, 0x0A)),
    # A sequence number of 0 and a body full of zero bytes exercise COBS.
    ("set_duties", 0x02, 0, struct.pack("<3H", 0, 0, 0), {"duty": [0, 0, 0]}, ack(0, 0x02)),
]

telemetry = {
    "timestamp_us": 123456789, "raw_counts": [8388607, -8388608, 0],
    "tension_un": [1500000, -2500, 0], "duty": [10000, 0, 4321], "flags": 0x0213,
    "channel_faults": 0x12,
}
tel_body = struct.pack("<I3i3i3HHB", telemetry["timestamp_us"], *telemetry["raw_counts"],
                       *telemetry["tension_un"], *telemetry["duty"], telemetry["flags"],
                       telemetry["channel_faults"])
stats = {"rx_frames": 1000, "rx_crc": 3, "rx_cobs": 2, "rx_too_short": 1, "rx_oversize": 4,
         "rx_rejected": 5, "tx_dropped": 6, "rx_overflow": 0}
to_host = [
    ("hello_reply", 0x81, 1, hello_reply_fresh,
     {"firmware_version": [0, 1, 0], "protocol_version": 1, "channels": 3, "telemetry_hz": 50,
      "watchdog_ms": 250, "duty_cap": 9000, "reset_cause": 1, "calibration_stored": 0}),
    ("calibration", 0x86, 6, struct.pack("<BifB", 0, 250000, f32(3.75), 1),
     {"channel": 0, "offset_counts": 250000, "scale_un_per_count": 3.75, "source": 1}),
    ("stats", 0x89, 9, struct.pack("<8I", *stats.values()), stats),
    ("ack", 0xA0, 2, bytes([0x02]), {"ref_type": 2}),
    ("nack", 0xA1, 4, bytes([0x04, 10]), {"ref_type": 4, "code": 10}),
    ("nack", 0xA1, 0, bytes([0, 1]), {"ref_type": 0, "code": 1}),
    ("telemetry", 0xC0, 77, tel_body, telemetry),
]

frames = []
for direction, items in (("to_device", to_device), ("to_host", to_host)):
    for item in items:
        name, t, seq, body, fields = item[:5]
        payload = message(t, seq, body)
        entry = {"name": name, "direction": direction, "type": t, "seq": seq,
                 "payload": payload.hex(), "wire": frame(payload).hex(), "message": fields}
        if direction == "to_device":
            entry["response"] = item[5]
        frames.append(entry)

good = frame(message(0x02, 5, struct.pack("<3H", 100, 200, 300)))
flipped = bytearray(good)
flipped[3] ^= 0x10
hello_wire = frame(message(0x01, 1))


def raw_frame_with_crc(payload: bytes, crc: int) -> str:
    return (cobs_encode(payload + struct.pack("<H", crc)) + b"\x00").hex()


malformed = [
    {"name": "bit flip in the body", "wire": bytes(flipped).hex(), "frame_error": "crc",
     "response": nack(0, 0, 1)},
    {"name": "wrong CRC value", "wire": raw_frame_with_crc(message(0x01, 1), 0xB87A ^ 0xFFFF),
     "frame_error": "crc", "response": nack(0, 0, 1)},
    {"name": "truncated: delimiter after 4 bytes", "wire": (good[:4] + b"\x00").hex(),
     "frame_error": "cobs", "response": nack(0, 0, 2)},
    {"name": "too short: 2-byte payload with valid CRC",
     "wire": frame(bytes([1, 1])).hex(), "frame_error": "too_short", "response": nack(0, 0, 3)},
    {"name": "too short: a lone code byte", "wire": "0100", "frame_error": "too_short",
     "response": nack(0, 0, 3)},
    {"name": "COBS code runs past the end", "wire": "0501020300", "frame_error": "cobs",
     "response": nack(0, 0, 2)},
    {"name": "oversized: 80 non-zero bytes", "wire": ("11" * 80) + "00",
     "frame_error": "oversize", "response": nack(0, 0, 4)},
    {"name": "empty frames are ignored", "wire": "000000", "frame_error": None,
     "response": None},
    {"name": "wrong protocol version", "wire": frame(message(0x01, 9, version=2)).hex(),
     "frame_error": None, "message_error": "bad_version", "response": nack(9, 0x01, 5)},
    {"name": "unknown message type", "wire": frame(message(0x55, 9)).hex(),
     "frame_error": None, "message_error": "unknown_type", "response": nack(9, 0x55, 6)},
    {"name": "a device message sent to the device", "wire": frame(message(0xC0, 9)).hex(),
     "frame_error": None, "message_error": "unknown_type", "response": nack(9, 0xC0, 6)},
    {"name": "set_duties with a 4-byte body", "wire": frame(message(0x02, 9, b"\x01\x02\x03\x04")).hex(),
     "frame_error": None, "message_error": "bad_length", "response": nack(9, 0x02, 7)},
    {"name": "hello with a body", "wire": frame(message(0x01, 9, b"\x01")).hex(),
     "frame_error": None, "message_error": "bad_length", "response": nack(9, 0x01, 7)},
    {"name": "duty above 10000", "wire": frame(message(0x02, 9, struct.pack("<3H", 10001, 0, 0))).hex(),
     "frame_error": None, "message_error": None, "response": nack(9, 0x02, 8)},
    {"name": "tare mask 0", "wire": frame(message(0x04, 9, b"\x00")).hex(),
     "frame_error": None, "message_error": None, "response": nack(9, 0x04, 8)},
    {"name": "calibration of channel 3", "wire": frame(message(0x05, 9, struct.pack("<Bif", 3, 0, 1.0))).hex(),
     "frame_error": None, "message_error": None, "response": nack(9, 0x05, 8)},
    {"name": "calibration scale NaN", "wire": frame(message(0x05, 9, struct.pack("<BiI", 0, 0, 0x7FC00000))).hex(),
     "frame_error": None, "message_error": None, "response": nack(9, 0x05, 8)},
    {"name": "watchdog of 10 ms", "wire": frame(message(0x08, 9, struct.pack("<HHIH", 10, 9000, 20000, 5000))).hex(),
     "frame_error": None, "message_error": None, "response": nack(9, 0x08, 8)},
    {"name": "pump value 2", "wire": frame(message(0x07, 9, b"\x02")).hex(),
     "frame_error": None, "message_error": None, "response": nack(9, 0x07, 8)},
    {"name": "garbage, then a valid hello resynchronises",
     "wire": ("ff13" + "00" + hello_wire.hex()),
     "frame_error": "cobs", "then_payload": message(0x01, 1).hex(),
     "response": nack(0, 0, 2) + frame(message(0x81, 1, hello_reply_fresh)).hex()},
]
for m in malformed:
    m.setdefault("message_error", None)

cobs_cases = [b"", b"\x00", b"\x00\x00", b"\x11\x22\x00\x33", b"\x11\x22\x33\x44",
              b"\x11\x00\x00\x00", bytes(range(1, 255)), bytes(range(0, 256))]

doc = {
    "about": "smarod protocol v1 test vectors (docs/protocol.md). Generated by "
             "tools/gen_protocol_vectors.py; hex strings; 'wire' includes the 0x00 delimiter. "
             "'response' is what a fresh device (blank EEPROM, power-on reset, no load-cell "
             "reading, default config, clock 0) sends back, or null for silence.",
    "protocol_version": 1,
    "crc": {"name": "CRC-16/CCITT-FALSE", "poly": 0x1021, "init": 0xFFFF, "refin": False,
            "refout": False, "xorout": 0, "check_input": "313233343536373839",
            "check": crc16_ccitt_false(b"123456789")},
    "cobs": [{"decoded": c.hex(), "encoded": cobs_encode(c).hex()} for c in cobs_cases],
    "frames": frames,
    "malformed": malformed,
}
with open(OUT, "w") as f:
    json.dump(doc, f, indent=1)
    f.write("\n")
print("wrote", os.path.relpath(OUT))
