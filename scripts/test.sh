#!/usr/bin/env bash
# Runs every test of the project: formatting, lints, the workspace's unit, integration and
# property tests, and the no_std / Cortex-M checks. This is the README's test command; CI
# (.ci/run) calls it after installing what it needs.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

# Mesa's software Vulkan driver (GPU tests) wants a runtime directory.
if [ -z "${XDG_RUNTIME_DIR:-}" ]; then
    export XDG_RUNTIME_DIR="${TMPDIR:-/tmp}/xdg-runtime-$(id -u)"
    mkdir -p "$XDG_RUNTIME_DIR" && chmod 700 "$XDG_RUNTIME_DIR"
fi

echo "==> cargo fmt --check"
cargo fmt --all -- --check
(cd firmware && cargo fmt --all -- --check)

echo "==> cargo clippy (workspace, all targets, -D warnings)"
cargo clippy --workspace --all-targets --locked -- -D warnings

echo "==> cargo test (workspace)"
cargo test --workspace --locked

echo "==> no_std and Cortex-M checks"
bash scripts/check-nostd.sh
