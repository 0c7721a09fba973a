#!/usr/bin/env bash
# Issue 30 item 3: the steady-derivative checks, one after the other (scripts/derivative_check.py each), every
# result JSON committed as it lands with --commit. Run files in ~/jaxsusp-runs/derivatives (reused on a rerun; a
# check whose JSON is committed is skipped). One core:
#   taskset -c 1 env XLA_FLAGS="--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1" \
#       bash scripts/derivative_study.sh [--commit]
set -uo pipefail
cd "$(dirname "$0")/.."
commit=${1:-}
checks=(
  "--phi 0.76 --param mu"
  "--phi 0.76 --param kn"
  "--phi 0.76 --param sigma"
  "--phi 0.70 --param mu"
  "--phi 0.78 --param mu"
  "--phi 0.76 --param mu --seed 1"
  "--phi 0.76 --param mu --sizes normal-0.2 --radius-scale rms"
  "--phi 0.70 --param kn"
  "--phi 0.70 --param sigma"
  "--phi 0.78 --param kn"
  "--phi 0.78 --param sigma"
  "--phi 0.76 --param mu --seed 2"
  "--phi 0.70 --param mu --sizes normal-0.2 --radius-scale rms"
  "--phi 0.78 --param mu --sizes normal-0.2 --radius-scale rms"
)
for c in "${checks[@]}"; do
  out=$(python scripts/derivative_check.py $c --dry-name)
  if git ls-files --error-unmatch "$out" >/dev/null 2>&1 && [ -z "$(git status --porcelain "$out")" ] \
     && grep -q '"curvature"' "$out"; then
    echo "# $c: $out committed, skipped"; continue
  fi
  echo "# $c ($(date -u +%H:%M))"
  python scripts/derivative_check.py $c || { echo "# $c failed"; continue; }
  if [ "$commit" = "--commit" ]; then
    git add "$out" && git commit -q -m "#30: derivative check $(basename "$out" .json)" -- "$out"
  fi
done
