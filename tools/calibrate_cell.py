#!/usr/bin/env python3
"""Calibrates one load cell of the smarod firmware with a known mass and stores it in EEPROM.

    python3 tools/calibrate_cell.py --port /dev/ttyACM0 --channel 0 --mass-g 200

1. With the cell unloaded (spring unhooked, cell hanging free), press Enter: the mean raw
   count over 100 telemetry frames (2 s) becomes the offset.
2. Hang the known mass on the cell, press Enter: the mean raw count over 100 frames gives the scale,
   (mass · 9.81 m/s² · 1e6) / (loaded − unloaded) µN per count.
3. SET_CALIBRATION stores both (ACK once in EEPROM); GET_CALIBRATION reads them back.

Only the standard library (termios), speaking docs/protocol.md through tools/smarod_wire.py.
Channels are 0, 1, 2 (spring 1, 2, 3)."""
import argparse
import os
import select
import struct
import sys
import termios
import time
import tty

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import smarod_wire as w  # noqa: E402

G = 9.81
TELEMETRY, ACK, NACK, CALIBRATION = 0xC0, 0xA0, 0xA1, 0x86


def cobs_decode(data: bytes) -> bytes:
    out, i = bytearray(), 0
    while i < len(data):
        code = data[i]
        if code == 0 or i + code > len(data) + 1:
            raise ValueError("bad COBS")
        out += data[i + 1:i + code]
        i += code
        if code < 0xFF and i < len(data):
            out.append(0)
    return bytes(out)


class Link:
    def __init__(self, path):
        self.fd = os.open(path, os.O_RDWR | os.O_NOCTTY)
        tty.setraw(self.fd)
        attrs = termios.tcgetattr(self.fd)
        attrs[4] = attrs[5] = termios.B115200
        termios.tcsetattr(self.fd, termios.TCSANOW, attrs)
        self.buf = bytearray()
        self.seq = 0

    def send(self, msg_type, body=b""):
        self.seq = self.seq % 255 + 1
        os.write(self.fd, b"\x00" + w.frame(w.message(msg_type, self.seq, body)))
        return self.seq

    def frames(self, timeout_s):
        """Yields decoded payloads (those with a good CRC) until the timeout."""
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            r, _, _ = select.select([self.fd], [], [], max(0.0, end - time.monotonic()))
            if not r:
                continue
            self.buf += os.read(self.fd, 256)
            while b"\x00" in self.buf:
                raw, _, rest = bytes(self.buf).partition(b"\x00")
                self.buf = bytearray(rest)
                try:
                    d = cobs_decode(raw)
                except ValueError:
                    continue
                if len(d) >= 5 and w.crc16_ccitt_false(d[:-2]) == struct.unpack("<H", d[-2:])[0]:
                    yield d[:-2]

    def answer(self, seq, timeout_s=1.0):
        for p in self.frames(timeout_s):
            if p[1] != TELEMETRY and p[2] == seq:
                return p
        raise SystemExit("no answer from the firmware (is it running, and the port right?)")

    def mean_raw(self, channel, frames):
        """Mean raw count of `channel` over `frames` telemetry frames (50 = 1 s)."""
        # Frames that waited in the line while the operator worked are old: drop them, and
        # the next 5 (HX711 conversions in flight when the load changed).
        termios.tcflush(self.fd, termios.TCIFLUSH)
        self.buf = bytearray()
        values, skip = [], 5
        for p in self.frames(60.0):
            if len(values) >= frames:
                break
            if p[1] == TELEMETRY and skip > 0:
                skip -= 1
            elif p[1] == TELEMETRY:
                raw = struct.unpack_from("<3i", p, 3 + 4)
                faults = p[3 + 36]
                if faults & (1 << channel):
                    raise SystemExit(f"load cell {channel} reports a fault (wiring? DOUT/SCK pins)")
                values.append(raw[channel])
        if len(values) < frames:
            raise SystemExit(f"only {len(values)} of {frames} telemetry frames in 60 s")
        return sum(values) / len(values), len(values)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--port", required=True)
    ap.add_argument("--channel", type=int, required=True, choices=[0, 1, 2])
    ap.add_argument("--mass-g", type=float, required=True)
    ap.add_argument("--frames", type=int, default=100, help="telemetry frames averaged per reading (50 Hz)")
    a = ap.parse_args()
    if not (a.mass_g > 0):
        raise SystemExit(f"--mass-g {a.mass_g} must be > 0")
    link = Link(a.port)
    time.sleep(2.0)  # opening the port resets an Uno; its bootloader takes about 1.5 s
    link.answer(link.send(0x01), 3.0)  # HELLO
    input(f"cell {a.channel} unloaded? press Enter ")
    zero, n0 = link.mean_raw(a.channel, a.frames)
    input(f"hang {a.mass_g:g} g on cell {a.channel}, press Enter ")
    loaded, n1 = link.mean_raw(a.channel, a.frames)
    if abs(loaded - zero) < 100:
        raise SystemExit(f"the mass moved the reading by only {loaded - zero:.0f} counts")
    scale = a.mass_g * 1e-3 * G * 1e6 / (loaded - zero)
    offset = round(zero)
    print(f"unloaded {zero:.1f} counts ({n0} frames), loaded {loaded:.1f} ({n1}): "
          f"offset {offset}, scale {scale:.6g} uN/count")
    seq = link.send(0x05, struct.pack("<Bif", a.channel, offset, scale))
    p = link.answer(seq, 1.0)
    if p[1] == NACK:
        raise SystemExit(f"SET_CALIBRATION refused, NACK code {p[4]}")
    p = link.answer(link.send(0x06, bytes([a.channel])))
    ch, off, sc, src = struct.unpack_from("<BifB", p, 3)
    print(f"stored: channel {ch}, offset {off}, scale {sc:.6g} uN/count, source {src}")


if __name__ == "__main__":
    main()
