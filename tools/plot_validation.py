#!/usr/bin/env python3
"""Draw docs/validation.svg: shes against the MuJoCo reference traces.

Three panels: a fixed-base joint angle (hip_1), the settling torso height,
the trot's forward displacement; ours (from `shes trace`) against MuJoCo RK4
and Euler (tests/data/). Plain SVG, no plotting library.

    cargo build --release && python3 tools/plot_validation.py
"""
import csv
import os
import subprocess
import tempfile

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
DATA = os.path.join(ROOT, "tests", "data")
SHES = os.path.join(ROOT, "target", "release", "shes")


def read(path):
    with open(path) as f:
        rows = list(csv.reader(f))
    return [[float(x) for x in r] for r in rows[1:]]


def ours(case, qpos_file, fixed):
    q = open(os.path.join(DATA, qpos_file)).read().strip()
    out = os.path.join(tempfile.mkdtemp(), "t.csv")
    cmd = [SHES, "trace", "--controls", os.path.join(DATA, f"{case}.controls.csv"), "--out", out, "--init-qpos", q]
    if fixed:
        cmd.append("--fixed-base")
    subprocess.run(cmd, check=True, stderr=subprocess.DEVNULL)
    return read(out)


def panel(x0, title, ylabel, series, w=300, h=200):
    ts = [r[0] for s in series for r in s[1]]
    ys = [s[2](r) for s in series for r in s[1]]
    tmin, tmax, ymin, ymax = min(ts), max(ts), min(ys), max(ys)
    pad = 0.05 * (ymax - ymin or 1)
    ymin, ymax = ymin - pad, ymax + pad
    sx = lambda t: x0 + 50 + (t - tmin) / (tmax - tmin) * (w - 60)
    sy = lambda y: 40 + (ymax - y) / (ymax - ymin) * (h - 60)
    out = [f'<text x="{x0 + w / 2}" y="20" text-anchor="middle" font-size="13">{title}</text>',
           f'<rect x="{x0 + 50}" y="40" width="{w - 60}" height="{h - 60}" fill="none" stroke="#888"/>',
           f'<text x="{x0 + 50}" y="{h - 5}" font-size="10">t = {tmin:g} s</text>',
           f'<text x="{x0 + w - 10}" y="{h - 5}" font-size="10" text-anchor="end">{tmax:g} s</text>',
           f'<text x="{x0 + 45}" y="45" font-size="10" text-anchor="end">{ymax:.2f}</text>',
           f'<text x="{x0 + 45}" y="{h - 20}" font-size="10" text-anchor="end">{ymin:.2f}</text>',
           f'<text x="{x0 + 12}" y="{h / 2 + 10}" font-size="10" transform="rotate(-90 {x0 + 12} {h / 2 + 10})">{ylabel}</text>']
    for name, rows, f, colour, dash in series:
        pts = " ".join(f"{sx(r[0]):.1f},{sy(f(r)):.1f}" for r in rows)
        out.append(f'<polyline points="{pts}" fill="none" stroke="{colour}" stroke-width="1.5" stroke-dasharray="{dash}"/>')
    return out


def main():
    cases = [
        ("fixed_sine", "fixed_base_qpos.txt", True, "fixed base: hip_1 angle", "rad", lambda r: r[8]),
        ("settle", "start_qpos.txt", False, "settling: torso height", "z (m)", lambda r: r[3]),
        ("trot", "start_qpos.txt", False, "trot: forward displacement", "x (m)", lambda r: r[1]),
    ]
    body = []
    for i, (case, q, fixed, title, ylabel, f) in enumerate(cases):
        series = [
            ("MuJoCo RK4", read(os.path.join(DATA, f"{case}.mujoco_rk4.csv")), f, "#1f77b4", ""),
            ("MuJoCo Euler", read(os.path.join(DATA, f"{case}.mujoco_euler.csv")), f, "#2ca02c", "4 3"),
            ("shes (Rapier)", ours(case, q, fixed), f, "#d62728", ""),
        ]
        body += panel(i * 320, title, ylabel, series)
    legend = [("MuJoCo 4.0.1 RK4", "#1f77b4", ""), ("MuJoCo 4.0.1 Euler", "#2ca02c", "4 3"), ("shes on Rapier", "#d62728", "")]
    for k, (name, colour, dash) in enumerate(legend):
        x = 60 + k * 200
        body.append(f'<line x1="{x}" y1="222" x2="{x + 25}" y2="222" stroke="{colour}" stroke-width="2" stroke-dasharray="{dash}"/>')
        body.append(f'<text x="{x + 30}" y="226" font-size="11">{name}</text>')
    svg = ['<svg xmlns="http://www.w3.org/2000/svg" width="960" height="235" font-family="sans-serif">',
           '<rect width="960" height="235" fill="white"/>'] + body + ["</svg>"]
    path = os.path.join(ROOT, "docs", "validation.svg")
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "w") as fh:
        fh.write("\n".join(svg) + "\n")
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
