#!/usr/bin/env bash
# Instruction mix of the control step on the emulated Cortex-M4: runs the release firmware under
# QEMU with `-d in_asm,exec,nochain`, streams the log through a FIFO into awk (nothing large is
# written to disk), and counts executed instructions by class between the two executions of
# `trace_marker` (just before and after the step). ~10 s. Build first:
#   (cd firmware/cortex-m && cargo build --release); firmware/cortex-m/tools/insn-mix.sh
set -euo pipefail
FW="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
ELF="${1:-$FW/target/thumbv7em-none-eabihf/release/drcc-cortex-m}"
MARK=$(arm-none-eabi-nm "$ELF" | awk '$3 == "trace_marker" { print "0x" $1 }')
[[ -n "$MARK" ]] || { echo "no trace_marker in $ELF" >&2; exit 1; }
TOOLS="$(dirname "${BASH_SOURCE[0]}")"
exec "$TOOLS/qemu-trace.sh" "$ELF" awk -v MARK="$MARK" -f "$TOOLS/insn-mix.awk" "{log}"
