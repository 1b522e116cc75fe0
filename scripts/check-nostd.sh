#!/usr/bin/env bash
# Checks that drcc-core works without std:
#   1. builds drcc-core for thumbv7em-none-eabihf (Cortex-M4F);
#   2. builds and runs firmware/nostd-host: one paper-configuration control step in a
#      #![no_std] #![no_main] x86_64 Linux binary (no std, no libc, raw syscalls);
#   3. builds and runs firmware/cortex-m: the same step as Cortex-M4F firmware under QEMU
#      (mps2-an386, semihosting, -icount shift=0 for a reproducible instruction count);
#   4. checks both pass (status Feasible, |control| <= 2, max_risk <= 0) and that the plan's bits
#      (control, cost/max_risk/risk_score, a hash of every planned input and position) agree;
#   5. prints sizes, the instruction count of the step and run times.
#
# Idempotent; meant for CI on Debian 12 as root (uses sudo for apt-get otherwise). Installs the
# Rust target and, only if missing, qemu-system-arm and binutils-arm-none-eabi.
# Usage: scripts/check-nostd.sh            (QEMU_TIMEOUT=seconds, default 60)
# Outputs: firmware/target/check-nostd/{host,cortex-m}.txt
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
FW="$ROOT/firmware"
FW_TARGET="$FW/target"
TARGET=thumbv7em-none-eabihf
QEMU_TIMEOUT="${QEMU_TIMEOUT:-60}"
OUT="$FW_TARGET/check-nostd"
HOST_BIN="$FW_TARGET/release/drcc-nostd-host"
ELF="$FW_TARGET/$TARGET/release/drcc-cortex-m"
# The bits that must be identical on every target (see firmware/scenario).
COMPARE='^(control_bits|scalar_bits|plan_hash) = '

log() { printf '==> %s\n' "$*"; }
die() { printf 'check-nostd: FAIL: %s\n' "$*" >&2; exit 1; }
now() { date +%s.%N; }
since() { awk -v a="$1" -v b="$(now)" 'BEGIN { printf "%.2f s", b - a }'; }
field() { sed -n "s/^$1 = //p" "$2" | head -n1; }

T_ALL=$(now)

# --- 1. Tools ---------------------------------------------------------------------------------
log "tools"
command -v cargo >/dev/null || die "cargo not found"
if ! rustup target list --installed | grep -qx "$TARGET"; then
    rustup target add "$TARGET"
fi
missing=()
command -v qemu-system-arm >/dev/null || missing+=(qemu-system-arm)
command -v arm-none-eabi-size >/dev/null || missing+=(binutils-arm-none-eabi)
if ((${#missing[@]} > 0)); then
    SUDO=""
    [[ "$(id -u)" -eq 0 ]] || SUDO=sudo
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi
mkdir -p "$OUT"

# --- 2. drcc-core for the MCU target ----------------------------------------------------------
log "cargo build -p drcc-core --target $TARGET --release"
T=$(now)
(cd "$ROOT" && cargo build -p drcc-core --target "$TARGET" --release)
T_CORE=$(since "$T")
RLIB="${CARGO_TARGET_DIR:-$ROOT/target}/$TARGET/release/libdrcc_core.rlib"

# --- 3. no_std host binary --------------------------------------------------------------------
log "firmware/nostd-host: build and run"
T=$(now)
(cd "$FW/nostd-host" && cargo build --release --locked --target-dir "$FW_TARGET")
T_HOST_BUILD=$(since "$T")
T=$(now)
rc=0
"$HOST_BIN" >"$OUT/host.txt" || rc=$?
T_HOST_RUN=$(since "$T")
cat "$OUT/host.txt"
((rc == 0)) || die "nostd-host exited with status $rc"
grep -qx 'result = PASS' "$OUT/host.txt" || die "nostd-host did not report PASS"

# --- 4. Cortex-M4F firmware under QEMU --------------------------------------------------------
log "firmware/cortex-m: build and run under QEMU (mps2-an386, -icount shift=0, timeout ${QEMU_TIMEOUT}s)"
T=$(now)
(cd "$FW/cortex-m" && cargo build --release --locked --target-dir "$FW_TARGET")
T_FW_BUILD=$(since "$T")
T=$(now)
rc=0
timeout "$QEMU_TIMEOUT" qemu-system-arm -cpu cortex-m4 -machine mps2-an386 -nographic \
    -semihosting-config enable=on,target=native -icount shift=0 -kernel "$ELF" \
    </dev/null >"$OUT/cortex-m.txt" 2>&1 || rc=$?
T_FW_RUN=$(since "$T")
cat "$OUT/cortex-m.txt"
((rc != 124)) || die "QEMU timed out after ${QEMU_TIMEOUT}s"
((rc == 0)) || die "firmware exited with status $rc"
grep -qx 'result = PASS' "$OUT/cortex-m.txt" || die "firmware did not report PASS"

# --- 5. Bit-identical results -----------------------------------------------------------------
log "compare plan bits (x86-64 vs Cortex-M4F)"
grep -E "$COMPARE" "$OUT/host.txt" >"$OUT/host.bits" || die "no bits in host output"
grep -E "$COMPARE" "$OUT/cortex-m.txt" >"$OUT/cortex-m.bits" || die "no bits in firmware output"
[[ $(wc -l <"$OUT/host.bits") -eq 3 ]] || die "expected 3 bit lines from nostd-host"
if ! diff -u "$OUT/host.bits" "$OUT/cortex-m.bits"; then
    die "plan bits differ between x86-64 and Cortex-M4F"
fi
BITS=identical

# --- 6. Summary -------------------------------------------------------------------------------
read -r FW_TEXT FW_DATA FW_BSS _ < <(arm-none-eabi-size "$ELF" | awk 'NR == 2')
CORE_RLIB="n/a"
[[ -f "$RLIB" ]] && CORE_RLIB="$(stat -c %s "$RLIB") bytes ($RLIB)"
# Text of the controller itself in the firmware: drcc_core, libm and the firmware's main (into
# which the step is inlined); the rest is core::fmt, semihosting and runtime support.
CTRL_TEXT=0
while read -r _ size kind name; do
    if [[ "$kind" == [tT] && "$name" =~ drcc_core|libm|__cortex_m_rt_main ]]; then
        CTRL_TEXT=$((CTRL_TEXT + 16#$size))
    fi
done < <(arm-none-eabi-nm -S "$ELF")
STEP_INSN=$(sed -n 's/^instructions (valid under -icount shift=0): .* step = \([0-9]*\).*/\1/p' "$OUT/cortex-m.txt")

cat <<EOF

==================== check-nostd summary ====================
size_of::<PaperController>()  x86-64: $(field 'size_of::<PaperController>()' "$OUT/host.txt") B   thumbv7em: $(field 'size_of::<PaperController>()' "$OUT/cortex-m.txt") B
size_of::<PaperPredictions>() x86-64: $(field 'size_of::<PaperPredictions>()' "$OUT/host.txt") B   thumbv7em: $(field 'size_of::<PaperPredictions>()' "$OUT/cortex-m.txt") B
firmware (arm-none-eabi-size): text $FW_TEXT  data $FW_DATA  bss $FW_BSS
  of which controller code (drcc_core + libm + main, from nm): $CTRL_TEXT B
drcc-core rlib (thumbv7em, release): $CORE_RLIB
firmware peak stack: $(field 'peak_stack' "$OUT/cortex-m.txt")
control x86-64:    $(field control "$OUT/host.txt")
control Cortex-M4: $(field control "$OUT/cortex-m.txt")
control_bits: $(field control_bits "$OUT/host.txt")  plan_hash: $(field plan_hash "$OUT/host.txt")  -> $BITS
status: $(field status "$OUT/host.txt")   $(sed -n 's/^cost = //p' "$OUT/host.txt" | sed 's/^/cost = /')
instructions per control step (Cortex-M4, QEMU -icount): ${STEP_INSN:-n/a}
EOF
if [[ -n "${STEP_INSN:-}" ]]; then
    # CPI range from the step's instruction mix and Cortex-M4 timings
    # (firmware/cortex-m/tools/insn-mix.sh), zero-wait-state fetch assumed.
    awk -v n="$STEP_INSN" 'BEGIN { printf "  at 168 MHz, CPI 1.1 / 1.3 / 1.45: %.0f / %.0f / %.0f ms per step (estimate)\n", 1.1 * n / 168e3, 1.3 * n / 168e3, 1.45 * n / 168e3 }'
fi
cat <<EOF
times: core build $T_CORE; nostd-host build $T_HOST_BUILD, run $T_HOST_RUN; firmware build $T_FW_BUILD, QEMU run $T_FW_RUN; total $(since "$T_ALL")
check-nostd: OK
EOF
