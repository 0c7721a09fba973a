#!/usr/bin/env bash
# Issue 30 item 3: the steady-derivative checks, one after the other (scripts/derivative_check.py each), every
# result JSON committed as it lands with --commit. Run files in ~/jaxsusp-runs/derivatives (reused on a rerun; a
# check whose JSON is committed is skipped). One core:
#   taskset -c 1 env XLA_FLAGS="--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1" \
#       bash scripts/derivative_study.sh [--commit]
set -uo pipefail
cd "$(dirname "$0")/.."
commit=${1:-}
L3="--lengths 0.01,0.04,0.16"  # three window lengths over a factor 16: bias against variance
checks=(
  "--phi 0.76 --param mu --lengths 0.005,0.01,0.02,0.04,0.08,0.16"
  "--phi 0.76 --param kn $L3"
  "--phi 0.76 --param sigma $L3"
  "--phi 0.70 --param mu $L3"
  "--phi 0.78 --param mu $L3"
  "--phi 0.76 --param mu --seed 1 $L3"
  "--phi 0.76 --param mu --sizes normal-0.2 --radius-scale rms $L3"
  "--phi 0.70 --param kn $L3"
  "--phi 0.70 --param sigma $L3"
  "--phi 0.78 --param kn $L3"
  "--phi 0.78 --param sigma $L3"
  "--phi 0.76 --param mu --seed 2 $L3"
  "--phi 0.70 --param mu --sizes normal-0.2 --radius-scale rms $L3"
  "--phi 0.78 --param mu --sizes normal-0.2 --radius-scale rms $L3"
  # the polydisperse preset for k_n and sigma too, with the windows the bidisperse ones needed (before the
  # re-readings below: the polydisperse grid is what item 3 still lacks)
  "--phi 0.76 --param kn --sizes normal-0.2 --radius-scale rms --lengths 0.04,0.16,0.32"
  "--phi 0.76 --param sigma --sizes normal-0.2 --radius-scale rms --lengths 0.04,0.16,0.32"
  "--phi 0.70 --param kn --sizes normal-0.2 --radius-scale rms --lengths 0.04,0.16,0.32"
  "--phi 0.70 --param sigma --sizes normal-0.2 --radius-scale rms --lengths 0.04,0.16,0.32"
  "--phi 0.78 --param kn --sizes normal-0.2 --radius-scale rms --lengths 0.04,0.16,0.32"
  "--phi 0.78 --param sigma --sizes normal-0.2 --radius-scale rms --lengths 0.04,0.16,0.32"
  # the polydisperse mu checks are biased low at <= 0.16 strain like the bidisperse at 0.70 (0.78: 301, 378, 437
  # against 634 +- 131, the last half of 0.16 at 579): their 0.32 windows
  "--phi 0.78 --param mu --sizes normal-0.2 --radius-scale rms --lengths 0.16,0.32 --extend"
  "--phi 0.70 --param mu --sizes normal-0.2 --radius-scale rms --lengths 0.16,0.32 --extend"
  "--phi 0.76 --param mu --sizes normal-0.2 --radius-scale rms --lengths 0.16,0.32 --extend"
  # packings 1-2 for k_n and sigma at 0.76 (mu has them): the issue's "several seeds" for every parameter, and
  # whether the converged windows (0.32, last half) agree from packing to packing
  "--phi 0.76 --param kn --seed 1 --lengths 0.16,0.32"
  "--phi 0.76 --param sigma --seed 1 --lengths 0.16,0.32"
  "--phi 0.76 --param kn --seed 2 --lengths 0.16,0.32"
  "--phi 0.76 --param sigma --seed 2 --lengths 0.16,0.32"
  # longer windows where the short ones are biased (k_n and sigma at 0.76): the bias against the variance
  # beyond 0.16 strain; each adds its windows to the committed check (--extend) with their late readings
  # (the response after part of the window: Sensitivity.late)
  "--phi 0.76 --param kn --lengths 0.32,0.64 --extend"
  "--phi 0.76 --param sigma --lengths 0.32,0.64 --extend"
  # the fixed rule (0.32 strain, read over the last half) for every bidisperse check and packing: the report's
  # third table (2026-12-23 late; the 0.70 k_n check also re-read its 0.16 windows for their late reading)
  "--phi 0.70 --param kn --lengths 0.16,0.32 --extend"
  "--phi 0.78 --param kn --lengths 0.32 --extend"
  "--phi 0.78 --param sigma --lengths 0.32 --extend"
  "--phi 0.70 --param sigma --lengths 0.32 --extend"
  "--phi 0.70 --param mu --lengths 0.32 --extend"
  "--phi 0.78 --param mu --lengths 0.32 --extend"
  "--phi 0.76 --param mu --lengths 0.32 --extend"
  "--phi 0.76 --param mu --seed 1 --lengths 0.32 --extend"
  "--phi 0.76 --param mu --seed 2 --lengths 0.32 --extend"
)
for c in "${checks[@]}"; do
  out=$(python scripts/derivative_check.py $c --dry-name)
  if [[ "$c" != *--extend* ]] && git ls-files --error-unmatch "$out" >/dev/null 2>&1 \
     && [ -z "$(git status --porcelain "$out")" ] && grep -q '"curvature"' "$out"; then
    echo "# $c: $out committed, skipped"; continue
  fi
  echo "# $c ($(date -u +%H:%M))"
  python scripts/derivative_check.py $c || { echo "# $c failed"; continue; }
  if [ "$commit" = "--commit" ] && [ -n "$(git status --porcelain "$out")" ]; then
    git add "$out" && git commit -q -m "#30: derivative check $(basename "$out" .json)" -- "$out"
  fi
done
