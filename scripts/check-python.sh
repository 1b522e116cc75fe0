#!/usr/bin/env bash
# Tests the Python bindings (python/, the `drcc` module: PyO3 + maturin, abi3) with pytest
# (python/tests) in a virtual environment under the target folder, with the `drcc` binary for the
# comparison of a Python forecaster against --forecaster file:. Called by scripts/test.sh after
# `cargo test --workspace`.
#
# Which build of the extension is tested (DRCC_PY_BUILD):
#   test   (default) the extension module that `cargo test --workspace` already built
#          (target/debug/deps/lib_drcc.so: drcc-py is a cdylib + rlib with doc tests, so the test
#          build links it with the test build's dependencies; scripts/test.sh exports
#          PYO3_BUILD_EXTENSION_MODULE=1, as maturin does, so that it is linked as an extension
#          module rather than against libpython), placed beside python/drcc's
#          Python files as drcc/_drcc.abi3.so. Nothing is compiled again: a wheel build would
#          recompile the host's dependency tree with other features (8.4 min in CI). The
#          packaging is checked with `maturin sdist` (pyproject.toml, the included files).
#   wheel  `pip install ./python` exactly as a user runs it: maturin builds the release wheel
#          (about 10 minutes here) and pip installs it into the venv.
# Idempotent. Needs python3 (≥ 3.9) with venv, and PyPI for maturin, NumPy and pytest.
# Usage: scripts/check-python.sh [pytest args…]
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
TARGET="${CARGO_TARGET_DIR:-$ROOT/target}"
VENV="$TARGET/python-venv"
BUILD="${DRCC_PY_BUILD:-test}"
log() { printf '==> %s\n' "$*"; }
die() { printf 'check-python: FAIL: %s\n' "$*" >&2; exit 1; }

command -v python3 >/dev/null || die "python3 not found"
if [ ! -x "$VENV/bin/python" ]; then
    log "python venv at $VENV"
    python3 -m venv "$VENV" || die "python3 -m venv failed (Debian: apt-get install python3-venv)"
fi
PY="$VENV/bin/python"
log "maturin, numpy, pytest (PyPI)"
"$PY" -m pip install -q --disable-pip-version-check "maturin>=1.9.4,<2" "numpy>=1.21" "pytest>=7"
cd "$ROOT"

case "$BUILD" in
test)
    SO="$TARGET/debug/deps/lib_drcc.so"
    if [ ! -f "$SO" ]; then
        log "cargo test -p drcc-py --doc (builds the extension module with the test profile)"
        PYO3_BUILD_EXTENSION_MODULE=1 cargo test -q -p drcc-py --doc --locked
    fi
    [ -f "$SO" ] || die "$SO was not built"
    STAGE="$TARGET/python-stage"
    log "the test build's extension as drcc/_drcc.abi3.so in $STAGE"
    rm -rf "$STAGE"
    mkdir -p "$STAGE/drcc"
    cp python/drcc/*.py python/drcc/*.pyi python/drcc/py.typed "$STAGE/drcc/"
    cp "$SO" "$STAGE/drcc/_drcc.abi3.so"
    log "packaging: maturin sdist (pyproject.toml and the package's files)"
    "$VENV/bin/maturin" sdist -m python/Cargo.toml -o "$TARGET/python-sdist" >/dev/null 2>&1 || die "maturin sdist failed (run it without redirection to see why)"
    sdist=$(ls -t "$TARGET"/python-sdist/drcc-*.tar.gz | head -n1)
    listing=$(tar -tzf "$sdist")
    for f in drcc/__init__.py drcc/_drcc.pyi drcc/py.typed pyproject.toml python/Cargo.toml python/src/lib.rs; do
        grep -qx "drcc-[^/]*/$f" <<<"$listing" || die "the sdist $sdist lacks $f"
    done
    export PYTHONPATH="$STAGE${PYTHONPATH:+:$PYTHONPATH}"
    ;;
wheel)
    log "pip install ./python (maturin builds the release wheel)"
    T=$(date +%s)
    # Without build isolation maturin's Python hook runs the `maturin` binary from PATH: the
    # venv's, which need not be on PATH (the script calls the venv's python by its path).
    PATH="$VENV/bin:$PATH" CARGO_TARGET_DIR="$TARGET" "$PY" -m pip install -q --disable-pip-version-check \
        --no-build-isolation --force-reinstall --no-deps ./python
    log "wheel built and installed in $(($(date +%s) - T)) s"
    ;;
*) die "DRCC_PY_BUILD=$BUILD: expected test or wheel" ;;
esac

# The drcc binary the workspace's tests built (for the comparison with `drcc eval`).
BIN="$TARGET/debug/drcc"
[ -x "$BIN" ] || BIN="$TARGET/release/drcc"
if [ ! -x "$BIN" ]; then
    log "cargo build -p drcc-host --bin drcc (for the comparison with drcc eval)"
    cargo build -q -p drcc-host --bin drcc --locked
    BIN="$TARGET/debug/drcc"
fi
log "pytest python/tests (drcc from $("$PY" -c 'import drcc, os; print(os.path.dirname(drcc.__file__))'))"
DRCC_BIN="$BIN" "$PY" -m pytest -q -p no:cacheprovider python/tests "$@"
