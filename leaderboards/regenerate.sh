#!/usr/bin/env bash
# Regenerate every committed leaderboard from the committed code, cards and references.
set -euo pipefail
cd "$(dirname "$0")/.."
export MUJOCO_GL="${MUJOCO_GL:-egl}"
results="$(mktemp -d)"
rm -f leaderboards/quick/leaderboard.* leaderboards/quick/*.png
olive-bench run --protocol quick --results "$results" --out leaderboards
olive-bench leaderboard validate leaderboards/quick/leaderboard.json
echo "result files kept in $results"
