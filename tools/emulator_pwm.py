#!/usr/bin/env python3
"""Measures PWM duty on the emulated Uno's spring pins for a few commanded duties (the
numbers in docs/hal-arduino.md). Needs `make -C firmware all harness` first.
Run: python3 tools/emulator_pwm.py"""
import os
import struct
import subprocess
import sys
import time
import tty

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import smarod_wire as w  # noqa: E402

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "firmware", "build")
p = subprocess.Popen([os.path.join(ROOT, "smarod-harness"), os.path.join(ROOT, "smarod.elf")],
                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                     text=True, bufsize=1)
pty = p.stdout.readline().split()[1]
fd = os.open(pty, os.O_RDWR | os.O_NOCTTY)
tty.setraw(fd)


def cmd(c):
    p.stdin.write(c + "\n")
    p.stdin.flush()
    return p.stdout.readline().split()


time.sleep(0.2)
# watchdog 5 s, duty cap 100 %, heat limit 600 s at 100 %: measure the bare PWM.
os.write(fd, w.frame(w.message(0x08, 1, struct.pack("<HHIH", 5000, 10000, 600000, 10000))))
print("| commanded | spring 1 | spring 2 | spring 3 |")
print("|---|---|---|---|")
for seq, d in enumerate([0.0, 0.01, 0.25, 0.5, 0.75, 0.9, 1.0], start=2):
    units = round(d * 10000)
    os.write(fd, w.frame(w.message(0x02, seq, struct.pack("<3H", units, units, units))))
    time.sleep(0.1)
    cmd("pwm")
    time.sleep(0.5)
    r = cmd("pwm")
    print(f"| {d:.2f} | {float(r[1]):.4f} | {float(r[2]):.4f} | {float(r[3]):.4f} |")
cmd("quit")
