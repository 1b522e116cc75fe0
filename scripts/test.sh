#!/usr/bin/env bash
# Runs every test of the project: formatting, lints, the workspace's unit, integration and
# property tests, the no_std / Cortex-M checks, the C API's checks and the Python bindings'
# tests. This is the README's test command; CI (.ci/run) calls it after installing what it needs.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

# The GPU equivalence tests run on whatever Vulkan adapter there is; on a machine without one,
# Mesa's software driver (lavapipe) is one. Install it if missing (Debian/Ubuntu; as root, or
# with sudo), the way check-nostd.sh installs QEMU, so that a green run means the GPU checks ran.
# DRCC_REQUIRE_GPU=0 lets them skip instead (e.g. a machine where nothing may be installed).
export DRCC_REQUIRE_GPU="${DRCC_REQUIRE_GPU:-1}"
if [ "$DRCC_REQUIRE_GPU" = 1 ]; then
    missing=()
    for pkg in mesa-vulkan-drivers libvulkan1; do
        dpkg -s "$pkg" >/dev/null 2>&1 || missing+=("$pkg")
    done
    if ((${#missing[@]} > 0)); then
        echo "==> installing ${missing[*]} (Vulkan for the GPU tests)"
        SUDO=""
        [ "$(id -u)" -eq 0 ] || SUDO=sudo
        if ! command -v apt-get >/dev/null ||
            ! { $SUDO apt-get update -qq &&
                DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq \
                    --no-install-recommends "${missing[@]}"; }; then
            echo "test.sh: the GPU tests need a Vulkan driver: install ${missing[*]}" \
                "(Debian: sudo apt-get install ${missing[*]}), or run with DRCC_REQUIRE_GPU=0" \
                "to skip them" >&2
            exit 1
        fi
    fi
fi

# Mesa's software Vulkan driver (GPU tests) wants a runtime directory.
if [ -z "${XDG_RUNTIME_DIR:-}" ]; then
    export XDG_RUNTIME_DIR="${TMPDIR:-/tmp}/xdg-runtime-$(id -u)"
    mkdir -p "$XDG_RUNTIME_DIR" && chmod 700 "$XDG_RUNTIME_DIR"
fi

# The Python extension (python/, drcc-py) is linked by the workspace's test build; linked the way
# maturin links it (Python's symbols resolved by the interpreter that imports it, not against
# libpython), so that scripts/check-python.sh can test that very file.
export PYO3_BUILD_EXTENSION_MODULE=1

echo "==> rustfmt, clippy"
rustup component add rustfmt clippy >/dev/null 2>&1 || true

echo "==> cargo fmt --check"
cargo fmt --all -- --check
(cd firmware && cargo fmt --all -- --check)

echo "==> cargo clippy (workspace, all targets, -D warnings)"
cargo clippy --workspace --all-targets --locked -- -D warnings

echo "==> cargo doc (core, ffi, gpu, host, py; broken intra-doc links are errors)"
# With --examples, which may use dev-dependencies, cargo resolves features as clippy's
# --all-targets did, so most dependencies' metadata is clippy's instead of being checked again.
RUSTDOCFLAGS="-D warnings" cargo doc --no-deps --locked -p drcc-core -p drcc-ffi -p drcc-gpu -p drcc-host -p drcc-py \
    --lib --bins --examples

echo "==> cargo test (workspace)"
cargo test --workspace --locked

echo "==> no_std and Cortex-M checks"
bash scripts/check-nostd.sh

echo "==> C API: header, C example on the host and on the Cortex-M4F (QEMU), bits against the Rust API"
bash scripts/check-ffi.sh

echo "==> Python bindings: pip install ./python into a venv, pytest python/tests"
bash scripts/check-python.sh
