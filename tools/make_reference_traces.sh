#!/usr/bin/env bash
# Regenerate the validation data in tests/data/: control files and MuJoCo
# reference traces (RK4 and Euler) of each. Needs: pip install mujoco==4.0.1
set -euo pipefail
cd "$(dirname "$0")/.."
data=tests/data
# Start pose of every test: torso at 0.55, upright, hips 0, ankles at 50 degrees
# (inside their limits: ankle_1 and ankle_4 in 30..70, ankle_2 and ankle_3 in -70..-30).
Q=$(cat "$data/start_qpos.txt")
# The fixed-base test holds the torso 1.5 m up, so that no foot reaches the floor.
QF=$(cat "$data/fixed_base_qpos.txt")
python3 tools/make_test_controls.py "$data"
for integ in rk4 euler; do
  python3 tools/mujoco_trace.py --controls $data/fixed_sine.controls.csv --fixed-base --init-qpos "$QF" \
    --integrator $integ --out $data/fixed_sine.mujoco_$integ.csv
  python3 tools/mujoco_trace.py --controls $data/settle.controls.csv --init-qpos "$Q" \
    --integrator $integ --out $data/settle.mujoco_$integ.csv
  python3 tools/mujoco_trace.py --controls $data/trot.controls.csv --init-qpos "$Q" \
    --integrator $integ --out $data/trot.mujoco_$integ.csv
done
