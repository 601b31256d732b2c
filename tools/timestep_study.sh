#!/usr/bin/env bash
# One Gather checkpoint on the same evaluation episodes, in shes on both
# solvers and in MuJoCo 4.0.1 at several physics steps (the env step stays
# 0.1 s): which physics a policy's score depends on.
#
#   tools/timestep_study.sh CHECKPOINT OUT_DIR [EPISODES] [SEED]
#
# Writes OUT_DIR/shes-{rapier,mujoco}.json (shes eval --json) and
# OUT_DIR/mujoco-{euler,rk4}-STEP.json (tools/mujoco_rollout.py). Needs the
# shes Python package and mujoco (PATH's python3, or PYTHON).
set -euo pipefail
ckpt=$1 out=$2 episodes=${3:-50} seed=${4:-1000}
shes=${SHES:-target/release/shes} python=${PYTHON:-python3}
here=$(dirname "$0")
mkdir -p "$out"
"$shes" export --checkpoint "$ckpt" --out "$out/policy.json" > /dev/null
for solver in rapier mujoco; do
  echo "solver = \"$solver\"" > "$out/$solver.toml"
  "$shes" eval --checkpoint "$ckpt" --episodes "$episodes" --seed "$seed" \
    --physics "$out/$solver.toml" --json > "$out/shes-$solver.json"
  rm "$out/$solver.toml"
done
for spec in "euler 0.02" "euler 0.01" "euler 0.004" "euler 0.002" "rk4 0.02" "rk4 0.01"; do
  set -- $spec
  "$python" "$here/mujoco_rollout.py" "$out/policy.json" --seed "$seed" --episodes "$episodes" \
    --integrator "$1" --timestep "$2" > "$out/mujoco-$1-$2.json"
done
rm "$out/policy.json"
