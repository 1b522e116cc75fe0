#!/usr/bin/env bash
# Builds the Python bindings (python/, the `drcc` module: PyO3 + maturin, abi3) the way a user
# does — `pip install ./python` — into a virtual environment, and runs their tests (pytest
# python/tests) in it, with the `drcc` binary for the comparison of a Python forecaster against
# --forecaster file:. Called by scripts/test.sh after `cargo test --workspace`.
#
# The wheel is built with cargo's dev profile so that it reuses the dependencies the workspace's
# test build compiled (same settings; python/Cargo.toml pins the features that would otherwise
# differ); `DRCC_PY_PROFILE=release` builds it as `pip install ./python` does by default.
# Idempotent. Needs python3 (≥ 3.9) with venv, and PyPI for maturin, NumPy and pytest.
# Usage: scripts/check-python.sh [pytest args…]
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
TARGET="${CARGO_TARGET_DIR:-$ROOT/target}"
VENV="$TARGET/python-venv"
PROFILE="${DRCC_PY_PROFILE:-dev}"
log() { printf '==> %s\n' "$*"; }

command -v python3 >/dev/null || { echo "check-python: python3 not found" >&2; exit 1; }
if [ ! -x "$VENV/bin/python" ]; then
    log "python venv at $VENV"
    python3 -m venv "$VENV" || {
        echo "check-python: python3 -m venv failed (Debian: apt-get install python3-venv)" >&2
        exit 1
    }
fi
PY="$VENV/bin/python"
log "maturin, numpy, pytest (PyPI)"
"$PY" -m pip install -q --disable-pip-version-check "maturin>=1.9.4,<2" "numpy>=1.21" "pytest>=7"

# Warns (on stderr) if the wheel's build would recompile crates with other features.
(cd "$ROOT" && python3 scripts/feature-drift.py) || true

log "pip install ./python (wheel built with the $PROFILE profile)"
args=()
[ "$PROFILE" = release ] || args=(--profile "$PROFILE")
T=$(date +%s)
(cd "$ROOT" && CARGO_TARGET_DIR="$TARGET" MATURIN_PEP517_ARGS="${args[*]:-}" \
    "$PY" -m pip install -q --disable-pip-version-check --no-build-isolation --force-reinstall \
    --no-deps ./python)
log "wheel built and installed in $(($(date +%s) - T)) s"

# The drcc binary the workspace's tests built (for the comparison with `drcc eval`).
BIN="$TARGET/debug/drcc"
[ -x "$BIN" ] || BIN="$TARGET/release/drcc"
if [ ! -x "$BIN" ]; then
    log "cargo build -p drcc-host --bin drcc (for the comparison with drcc eval)"
    (cd "$ROOT" && cargo build -q -p drcc-host --bin drcc --locked)
    BIN="$TARGET/debug/drcc"
fi
log "pytest python/tests"
cd "$ROOT"
DRCC_BIN="$BIN" "$PY" -m pytest -q -p no:cacheprovider python/tests "$@"
