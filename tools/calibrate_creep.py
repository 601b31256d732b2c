#!/usr/bin/env python3
"""Measures the friction-creep emulation (`PhysicsConfig::friction_creep`)
against MuJoCo: `tools/heldout_check.py` on calibration seeds, once per
creep value, through `shes trace --physics`, so no rebuild is needed.

The calibration seeds (201-212 by default) are not the held-out ones
(101-112, docs/measured/heldout_*.json): pick the value here, then report
the held-out check at it.

    python3 tools/calibrate_creep.py [--shes target/release/shes]
        [--creep 0.03 0.035 ...] [--seeds 201 ...] [--integrator euler|rk4] [--json]
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))


def measure(shes, creep, seeds, integrator, workdir):
    physics = os.path.join(workdir, f"creep-{creep}.toml")
    with open(physics, "w") as f:
        f.write(f"friction_creep = {creep}\n")
    cmd = [sys.executable, os.path.join(HERE, "heldout_check.py"), "--shes", shes,
           "--integrator", integrator, "--physics", physics, "--json",
           "--seeds", *map(str, seeds)]
    # heldout_check exits 1 when a tolerance is exceeded; the figures are
    # what is wanted here either way.
    out = subprocess.run(cmd, capture_output=True, text=True)
    if not out.stdout:
        sys.exit(f"heldout_check.py failed at creep {creep}:\n{out.stderr}")
    cases = json.loads(out.stdout)["cases"]

    def median(key):
        return statistics.median(abs(c[key]) for c in cases)

    def worst(key):
        return max(abs(c[key]) for c in cases)

    return {"friction_creep": creep,
            "settle_gap_m": {"worst": worst("settle_gap_m"), "median": median("settle_gap_m")},
            "trot_rel": {"worst": worst("trot_rel"), "median": median("trot_rel")},
            "fixed_rms_rad": {"worst": worst("fixed_rms_rad")}}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--shes", default=os.path.join(HERE, "..", "target", "release", "shes"))
    ap.add_argument("--creep", type=float, nargs="+",
                    default=[0.024, 0.026, 0.028, 0.03, 0.032, 0.033, 0.034, 0.035, 0.036,
                             0.038, 0.04])
    ap.add_argument("--seeds", type=int, nargs="+", default=list(range(201, 213)))
    ap.add_argument("--integrator", default="euler")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as workdir:
        rows = [measure(a.shes, c, a.seeds, a.integrator, workdir) for c in a.creep]
    if a.json:
        print(json.dumps({"integrator": a.integrator, "seeds": a.seeds, "rows": rows}))
        return
    print(f"vs MuJoCo {a.integrator}, seeds {a.seeds[0]}..{a.seeds[-1]} ({len(a.seeds)}):")
    print("creep    settle worst / median (m)   trot worst / median")
    for r in rows:
        s, t = r["settle_gap_m"], r["trot_rel"]
        print(f"{r['friction_creep']:<8} {s['worst']:.4f} / {s['median']:.4f}"
              f"             {100 * t['worst']:.1f}% / {100 * t['median']:.1f}%")
    best = min(rows, key=lambda r: r["settle_gap_m"]["worst"])
    print(f"smallest worst settling gap: creep {best['friction_creep']}")


if __name__ == "__main__":
    main()
