#!/usr/bin/env bash
# `make all` / `make paper`'s chain, one stage after the other, each timed (wall seconds on this
# machine; run it on an idle one). Usage: benchmarks/time_stages.sh [PROFILE] [ARTIFACTS] [EVALUATE_FLAGS]
#   benchmarks/time_stages.sh paper artifacts-paper --robustness
set -euo pipefail
cd "$(dirname "$0")/.."
profile=${1:-default}
artifacts=${2:-artifacts}
evaluate_flags=${3:-}
drowsy=(.venv/bin/drowsy --config "$profile" --artifacts "$artifacts")
t0=$(date +%s)
for stage in "extract" "sweep-configs" "features" "train-agent --algo all" "evaluate $evaluate_flags" "report"; do
  s=$(date +%s)
  # shellcheck disable=SC2086
  "${drowsy[@]}" $stage
  echo "time-stages: $stage $(($(date +%s) - s)) s" >&2
done
echo "time-stages: total $(($(date +%s) - t0)) s ($profile)" >&2
# where train-agent's time went, part by part (the agents' manifests)
.venv/bin/python benchmarks/profile_agent.py "$artifacts" >&2 || true
