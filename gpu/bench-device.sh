#!/usr/bin/env bash
# GPU equivalence tests and the GPU throughput bench (release), quick, on a machine with a
# real GPU (e.g. an H100 with NVIDIA's Vulkan driver). From anywhere:
#
#   bash gpu/bench-device.sh
#
# Prints the adapter, the equivalence summary (bit-identical or within tolerance) and
# criterion's medians for core_1thread / core_rayon / gpu / gpu_reduced at N = 400, 4096,
# 16384, 65536 (K = 40, P = 16). Full logs: target/gpu-bench-device/; criterion's data:
# target/criterion/gpu_throughput/. Set DRCC_BENCH_QUICK= (empty) for the full windows.
set -uo pipefail
cd "$(dirname "$0")/.."
logs=target/gpu-bench-device
mkdir -p "$logs"

export DRCC_REQUIRE_GPU=1
export DRCC_BENCH_QUICK=${DRCC_BENCH_QUICK-1}
[ -z "$DRCC_BENCH_QUICK" ] && unset DRCC_BENCH_QUICK

if command -v vulkaninfo >/dev/null; then
    vulkaninfo --summary 2>/dev/null | grep -E "deviceName|driverName|driverInfo" || true
fi

echo "==> GPU equivalence tests (release)"
cargo test --release -p drcc-tests --test gpu_equivalence -- --test-threads=1 \
    >"$logs/test.log" 2>&1
test_rc=$?
grep -E "adapter|identical|deviation|visited|SKIPPED|test result|panicked" "$logs/test.log"

echo "==> gpu_throughput bench (release)"
cargo bench -p drcc-tests --bench gpu_throughput -- --noplot >"$logs/bench.log" 2>&1
bench_rc=$?
grep -E "adapter|SKIPPED|threads|^gpu_throughput/|time:|thrpt:" "$logs/bench.log" | grep -v "%"

echo "==> test exit $test_rc, bench exit $bench_rc (logs in $logs/)"
exit $(( test_rc != 0 || bench_rc != 0 ))
