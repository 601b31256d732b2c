#!/usr/bin/env python3
"""Write the open-loop control files of the validation tests (tests/data/).

Controls are in actuator order: hip_4, ankle_4, hip_1, ankle_1, hip_2,
ankle_2, hip_3, ankle_3; one row per env step of 0.1 s.

- fixed_sine.controls.csv: 2 s of sinusoidal torques, a different frequency
  and sign per actuator (fixed-base test of the legs).
- settle.controls.csv: 2 s of zero torque (settling from a standing pose).
- trot.controls.csv: 10 s of a diagonal trot (legs 1 and 3 against 2 and 4).
  Its parameters were picked among a few candidates as one on which MuJoCo's
  RK4 and Euler agree on the displacement (a sign the gait is not chaotic):
  see tools/README.md.

Usage: python3 tools/make_test_controls.py [--trot-amplitude A ...] [outdir]
"""
import argparse
import math
import os

ORDER = ["hip_4", "ankle_4", "hip_1", "ankle_1", "hip_2", "ankle_2", "hip_3", "ankle_3"]
DT = 0.1


def write(path, rows):
    with open(path, "w") as f:
        f.write(",".join(ORDER) + "\n")
        for r in rows:
            f.write(",".join(f"{x:.6f}" for x in r) + "\n")


def fixed_sine(steps=20, amplitude=4.0):
    # tau_i = ±A cos(w_i t): no mean velocity, so the joints swing about their
    # start angles (up to 0.3 rad) and stay inside their limits, where MuJoCo's
    # RK4 and Euler agree to 0.003 rad RMS.
    rows = []
    for k in range(steps):
        t = k * DT
        rows.append([amplitude * (-1) ** i * math.cos(2 * math.pi * (1.0 + 0.25 * i) * t) for i in range(8)])
    return rows


def trot(steps, hip_amp, ankle_amp, freq, ankle_bias):
    # Diagonal pairs: legs 1 and 3 in phase, 2 and 4 half a period behind.
    # Ankle torques are signed so that positive lifts every foot (ankle_1 and
    # ankle_4 lift with negative angle, ankle_2 and ankle_3 with positive).
    phase = {1: 0.0, 3: 0.0, 2: math.pi, 4: math.pi}
    lift_sign = {1: -1.0, 2: 1.0, 3: 1.0, 4: -1.0}
    # Hip sign: a positive hip torque moves feet 1 and 2 towards -x, 3 and 4
    # towards +x; these signs swing all four feet the same way, so that the
    # trot walks towards +x.
    hip_sign = {1: -1.0, 2: -1.0, 3: 1.0, 4: 1.0}
    rows = []
    for k in range(steps):
        t = k * DT
        row = []
        for name in ORDER:
            kind, leg = name.split("_")
            leg = int(leg)
            w = 2 * math.pi * freq * t + phase[leg]
            if kind == "hip":
                row.append(hip_sign[leg] * hip_amp * math.sin(w))
            else:
                row.append(lift_sign[leg] * (ankle_amp * max(0.0, math.cos(w)) - ankle_bias))
        rows.append(row)
    return rows


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("outdir", nargs="?", default=os.path.join(os.path.dirname(__file__), "..", "tests", "data"))
    ap.add_argument("--trot-hip", type=float, default=10.0)
    ap.add_argument("--trot-ankle", type=float, default=10.0)
    ap.add_argument("--trot-freq", type=float, default=1.0)
    ap.add_argument("--trot-bias", type=float, default=5.0)
    a = ap.parse_args()
    os.makedirs(a.outdir, exist_ok=True)
    write(os.path.join(a.outdir, "fixed_sine.controls.csv"), fixed_sine())
    write(os.path.join(a.outdir, "settle.controls.csv"), [[0.0] * 8 for _ in range(20)])
    write(os.path.join(a.outdir, "trot.controls.csv"),
          trot(100, a.trot_hip, a.trot_ankle, a.trot_freq, a.trot_bias))


if __name__ == "__main__":
    main()
