#!/usr/bin/env bash
# Shows that a change kept the tool's behaviour: builds `drcc` at BASE (a git revision, default
# HEAD) and from the working tree, runs both on a fixed set of runs and compares what they wrote,
# timings aside (scripts/compare-runs.py: every key of the eval / forecast JSON except wall
# times must be equal to the last digit; the demo's per-step CSV byte for byte).
#
# The run set: ETH and Hotel runs 1..60 at ε = 0.05 for drcc, entropic, bic and exhaustive; the
# learned forecaster on Hotel; `eval --all-methods` at ε 0.05 and 0.1; the demo; forecast-eval.
# About 4 minutes per binary on 2 vCPUs, plus the two release builds.
#
# Usage: scripts/same-behaviour.sh [BASE] [--data DIR]   (exit 0 when nothing differs)
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
BASE="${1:-HEAD}"
DATA="${DRCC_DATA:-$ROOT/../shared/data}"
[[ "${2:-}" == --data ]] && DATA="$3"
WORK="$(mktemp -d)"
trap 'git -C "$ROOT" worktree remove --force "$WORK/base-src" >/dev/null 2>&1 || true; rm -rf "$WORK"' EXIT
# The base gets a target folder of its own: cargo fingerprints a workspace's crates by paths
# relative to the workspace root, so a base built into the working tree's target folder would
# pass for the working tree's build (and the other way round).
TARGET="${CARGO_TARGET_DIR:-$ROOT/target}"
BASE_TARGET="$TARGET/same-behaviour-base"

echo "==> building drcc at $BASE (into $BASE_TARGET)"
git -C "$ROOT" worktree add --detach "$WORK/base-src" "$BASE" >/dev/null
(cd "$WORK/base-src" && CARGO_TARGET_DIR="$BASE_TARGET" cargo build --release --locked --bin drcc)
cp "$BASE_TARGET/release/drcc" "$WORK/drcc-base"
echo "==> building drcc from the working tree"
(cd "$ROOT" && CARGO_TARGET_DIR="$TARGET" cargo build --release --locked --bin drcc)
cp "$TARGET/release/drcc" "$WORK/drcc-new"

runset() {
    local b=$1 o=$2
    mkdir -p "$o"
    for m in drcc entropic bic exhaustive; do
        "$b" eval --data "$DATA" --runs 1..60 --scenes eth,hotel --eps 0.05 --method "$m" --quiet --out "$o/$m" >/dev/null 2>&1
    done
    "$b" eval --data "$DATA" --runs 1..60 --scenes hotel --eps 0.05 --forecaster learned --quiet --out "$o/learned" >/dev/null 2>&1
    "$b" eval --data "$DATA" --runs 1..60 --scenes eth,hotel --eps 0.05,0.1 --all-methods --quiet --out "$o/all" >/dev/null 2>&1
    "$b" demo --data "$DATA" --out "$o/demo" >/dev/null 2>&1
    "$b" forecast-eval --data "$DATA" --quiet --out "$o/fe" >/dev/null 2>&1
}
echo "==> running the run set with both"
runset "$WORK/drcc-base" "$WORK/base"
runset "$WORK/drcc-new" "$WORK/new"
python3 "$ROOT/scripts/compare-runs.py" "$WORK/base" "$WORK/new"
