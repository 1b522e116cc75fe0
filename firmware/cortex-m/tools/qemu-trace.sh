#!/usr/bin/env bash
# Runs ELF under QEMU (mps2-an386, semihosting, -icount shift=0) with its execution log
# (`-d in_asm,exec,nochain`) streamed through a FIFO into CMD, so that nothing large is written
# to disk; prints the firmware's config, instruction count and plan bits, then CMD's output.
# CMD's argument `{log}` is replaced by the FIFO's path. Used by insn-mix.sh and profile.sh.
# Usage: qemu-trace.sh ELF CMD [ARG...]
set -euo pipefail
ELF="$1"
shift
DIR=$(mktemp -d)
trap 'rm -rf "$DIR"' EXIT
mkfifo "$DIR/log"
cmd=()
for a in "$@"; do
    [[ "$a" == "{log}" ]] && a="$DIR/log"
    cmd+=("$a")
done
"${cmd[@]}" >"$DIR/out" &
CMD=$!
timeout 300 qemu-system-arm -cpu cortex-m4 -machine mps2-an386 -nographic \
    -semihosting-config enable=on,target=native -icount shift=0 -d in_asm,exec,nochain -D "$DIR/log" \
    -kernel "$ELF" </dev/null 2>&1 | grep -E '^(config|instructions|control_bits|plan_hash)' || true
wait "$CMD"
cat "$DIR/out"
