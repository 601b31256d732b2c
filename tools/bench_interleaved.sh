#!/usr/bin/env bash
# Times two shes builds in interleaved rounds on this (shared, drifting)
# machine, so that both see the same load: per round, each build's
# `bench physics --json` (with MuJoCo's rate and the ratio when `import
# mujoco` works on PATH's python3) and `bench rollout --runs 3 --json`;
# then, if TRAIN_RUNS > 0, that many `train --generations 3` of each, in
# turn. One JSON line per measurement on stdout.
#   tools/bench_interleaved.sh BASE_SHES NEW_SHES [ROUNDS] [TRAIN_RUNS]
# e.g. PATH=target/venv/bin:$PATH tools/bench_interleaved.sh /tmp/shes-base target/release/shes 5 2
set -euo pipefail
usage="usage: $0 BASE_SHES NEW_SHES [ROUNDS] [TRAIN_RUNS]"
base=${1:?$usage} new=${2:?$usage} rounds=${3:-5} train_runs=${4:-0}
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
# A bench that fails stops the script, with its error on stderr.
bench() {
  local result
  result=$("$@" 2> "$out/stderr") || { cat "$out/stderr" >&2; exit 1; }
  echo "$result"
}
for r in $(seq 1 "$rounds"); do
  for b in base new; do
    bin=${!b}
    physics=$(bench "$bin" bench physics --json)
    printf '{"what":"physics","build":"%s","round":%d,"result":%s}\n' "$b" "$r" "$physics"
    rollout=$(bench "$bin" bench rollout --runs 3 --json)
    printf '{"what":"rollout","build":"%s","round":%d,"result":%s}\n' "$b" "$r" "$rollout"
  done
done
for r in $(seq 1 "$train_runs"); do
  for b in base new; do
    bin=${!b}
    rm -rf "$out/$b"
    bench "$bin" train --generations 3 --out "$out/$b" --quiet > /dev/null
    walls=$(python3 -c "import json,sys; print(json.dumps([json.loads(l)['wall_s'] for l in open(sys.argv[1]) if 'wall_s' in l]))" "$out/$b/metrics.jsonl")
    printf '{"what":"train","build":"%s","round":%d,"generation_wall_s":%s}\n' "$b" "$r" "$walls"
  done
done
