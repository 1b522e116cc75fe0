#!/usr/bin/env bash
# Per-symbol instruction profile of one control step on the emulated Cortex-M4 (profile.py):
# runs ELF under QEMU with `-d in_asm,exec,nochain` (qemu-trace.sh: the log streamed through a
# FIFO, nothing large written to disk) and counts what ran between the step's markers: the
# firmware's two `trace_marker` calls, or, in an ELF without them (the C API's example,
# target/check-ffi/plan-m4.elf), `example_step_begin` / `example_step_end`. N picks the N-th step (the C example
# runs paper, then small: N=2 profiles small). ~10 s. Build first, e.g.
#   (cd firmware/cortex-m && cargo build --release --features small)
#   firmware/cortex-m/tools/profile.sh
#   bash scripts/check-ffi.sh; firmware/cortex-m/tools/profile.sh target/check-ffi/plan-m4.elf 2
set -euo pipefail
FW="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
ELF="${1:-$FW/target/thumbv7em-none-eabihf/release/drcc-cortex-m}"
N="${2:-1}"
addr() { arm-none-eabi-nm "$ELF" | awk -v s="$1" '$3 == s { print $1 }'; }
BEGIN=$(addr trace_marker)
END=$BEGIN
if [[ -z "$BEGIN" ]]; then
    BEGIN=$(addr example_step_begin)
    END=$(addr example_step_end)
fi
[[ -n "$BEGIN" && -n "$END" ]] ||
    { echo "profile.sh: no trace_marker or example_step_begin/end in $ELF" >&2; exit 1; }
TOOLS="$(dirname "${BASH_SOURCE[0]}")"
exec "$TOOLS/qemu-trace.sh" "$ELF" python3 "$TOOLS/profile.py" "{log}" "$ELF" "$BEGIN" "$END" "$N"
