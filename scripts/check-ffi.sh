#!/usr/bin/env bash
# Checks the C API (ffi/, crate drcc-ffi):
#   1. the checked-in header ffi/include/drcc.h is what cbindgen generates (ffi/tests/header.rs;
#      DRCC_BLESS=1 cargo test -p drcc-ffi --test header rewrites it);
#   2. host: builds libdrcc_ffi.a (release), compiles the C example ffi/examples/plan.c with gcc
#      (-std=c11 -Wall -Wextra -Werror -pedantic), runs it and compares its plan bits (paper and
#      small configurations) with the Rust API's (ffi/examples/plan_reference.rs, drcc-core
#      called directly);
#   3. Cortex-M4F: builds libdrcc_ffi.a for thumbv7em-none-eabihf, cross-compiles the same
#      example with arm-none-eabi-gcc and a minimal startup (ffi/examples/m4/: vector table,
#      .data/.bss, FPU, semihosting; no C library), links it for a 128 KiB-RAM budget
#      (m4/mps2-an386.ld), runs it under QEMU mps2-an386 with -icount shift=0 and compares its
#      bits too;
#   4. if scripts/check-nostd.sh has run (firmware/target/check-nostd/<config>/), compares the
#      bits with the Rust firmware's as well, prints arm-none-eabi-size and the step's
#      instruction count of the C example beside the firmware's, and fails if the C API's step
#      takes more than 1.05 times the firmware's instructions.
#
# Idempotent; meant for CI on Debian 12 as root (uses sudo for apt-get otherwise). Installs the
# Rust target and, only if missing, gcc, gcc-arm-none-eabi, binutils-arm-none-eabi and
# qemu-system-arm.
# Usage: scripts/check-ffi.sh   (QEMU_TIMEOUT=seconds, default 60)
# Outputs: ${CARGO_TARGET_DIR:-target}/check-ffi/{reference,host,cortex-m}.txt, plan-host,
# plan-m4.elf
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
TARGET=thumbv7em-none-eabihf
QEMU_TIMEOUT="${QEMU_TIMEOUT:-60}"
TDIR="${CARGO_TARGET_DIR:-$ROOT/target}"
OUT="$TDIR/check-ffi"
EX="$ROOT/ffi/examples"
FW_OUT="$ROOT/firmware/target/check-nostd"
# The lines that must be identical on every target (see ffi/examples/plan.c).
COMPARE='^(config|control_bits|scalar_bits|plan_hash) = '
CFLAGS=(-std=c11 -Wall -Wextra -Werror -pedantic -O2 -ffp-contract=off -I"$ROOT/ffi/include")
M4FLAGS=(-mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16 -ffreestanding -nostdlib
    -ffunction-sections -fdata-sections)

log() { printf '==> %s\n' "$*"; }
die() { printf 'check-ffi: FAIL: %s\n' "$*" >&2; exit 1; }
field() { sed -n "s/^$1 = //p" "$2" | head -n1; }

# --- Tools ------------------------------------------------------------------------------------
log "tools"
command -v cargo >/dev/null || die "cargo not found"
if ! rustup target list --installed | grep -qx "$TARGET"; then
    rustup target add "$TARGET"
fi
missing=()
command -v gcc >/dev/null || missing+=(gcc)
command -v arm-none-eabi-gcc >/dev/null || missing+=(gcc-arm-none-eabi)
command -v arm-none-eabi-size >/dev/null || missing+=(binutils-arm-none-eabi)
command -v qemu-system-arm >/dev/null || missing+=(qemu-system-arm)
if ((${#missing[@]} > 0)); then
    SUDO=""
    [[ "$(id -u)" -eq 0 ]] || SUDO=sudo
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi
mkdir -p "$OUT"
cd "$ROOT"

# --- 1. Header ----------------------------------------------------------------------------------
log "header up to date (cargo test -p drcc-ffi --test header)"
cargo test -p drcc-ffi --locked --test header

# --- 2. Host ------------------------------------------------------------------------------------
log "host: cargo build -p drcc-ffi --release; the Rust reference"
cargo build -p drcc-ffi --release --locked
cargo run -p drcc-ffi --release --locked --example plan_reference >"$OUT/reference.txt"
cat "$OUT/reference.txt"
grep -E "$COMPARE" "$OUT/reference.txt" >"$OUT/reference.bits"
[[ $(wc -l <"$OUT/reference.bits") -eq 8 ]] || die "expected 8 bit lines from plan_reference"

log "host: gcc the C example against libdrcc_ffi.a, run it"
gcc "${CFLAGS[@]}" "$EX/plan.c" "$EX/host.c" "$TDIR/release/libdrcc_ffi.a" -lm -lpthread -ldl \
    -o "$OUT/plan-host"
rc=0
"$OUT/plan-host" >"$OUT/host.txt" || rc=$?
cat "$OUT/host.txt"
((rc == 0)) || die "the C example exited with status $rc on the host"
grep -qx 'result = PASS' "$OUT/host.txt" || die "the C example did not report PASS on the host"
grep -E "$COMPARE" "$OUT/host.txt" >"$OUT/host.bits"
diff -u "$OUT/reference.bits" "$OUT/host.bits" || die "plan bits differ: C API on the host vs Rust API"

# --- 3. Cortex-M4F ------------------------------------------------------------------------------
log "cortex-m4f: cargo build -p drcc-ffi --release --target $TARGET; arm-none-eabi-gcc; QEMU"
cargo build -p drcc-ffi --release --locked --target "$TARGET"
arm-none-eabi-gcc "${M4FLAGS[@]}" "${CFLAGS[@]}" -T "$EX/m4/mps2-an386.ld" -Wl,--gc-sections \
    -Wl,-z,noexecstack "$EX/plan.c" "$EX/m4/startup.c" "$TDIR/$TARGET/release/libdrcc_ffi.a" -lgcc \
    -o "$OUT/plan-m4.elf"
rc=0
timeout "$QEMU_TIMEOUT" qemu-system-arm -cpu cortex-m4 -machine mps2-an386 -nographic \
    -semihosting-config enable=on,target=native -icount shift=0 -kernel "$OUT/plan-m4.elf" \
    </dev/null >"$OUT/cortex-m.txt" 2>&1 || rc=$?
cat "$OUT/cortex-m.txt"
((rc != 124)) || die "QEMU timed out after ${QEMU_TIMEOUT}s"
((rc == 0)) || die "the C example exited with status $rc under QEMU"
grep -qx 'result = PASS' "$OUT/cortex-m.txt" || die "the C example did not report PASS on the Cortex-M4F"
grep -E "$COMPARE" "$OUT/cortex-m.txt" >"$OUT/cortex-m.bits"
diff -u "$OUT/reference.bits" "$OUT/cortex-m.bits" || die "plan bits differ: C API on the Cortex-M4F vs Rust API"

# --- 4. Against the Rust firmware, sizes and instruction counts ---------------------------------
read -r text data bss _ < <(arm-none-eabi-size "$OUT/plan-m4.elf" | awk 'NR == 2')
insn=$(sed -n 's/^instructions (valid under -icount shift=0): //p' "$OUT/cortex-m.txt")
SUMMARY="C example (plan.c + startup.c + libdrcc_ffi.a, paper and small in one ELF, 128 KiB budget):
  arm-none-eabi-size: text $text  data $data  bss $bss
  $(field ram "$OUT/cortex-m.txt")
  peak stack during the step: $(field peak_stack_step "$OUT/cortex-m.txt")
  instructions per control step (QEMU -icount): $insn"
for cfg in paper small; do
    dir="$FW_OUT/$cfg"
    if [[ ! -f "$dir/host.txt" || ! -f "$dir/cortex-m.txt" ]]; then
        SUMMARY+=$'\n'"[$cfg] Rust firmware: not compared (run scripts/check-nostd.sh $cfg first)"
        continue
    fi
    log "[$cfg] compare with the Rust firmware (firmware/target/check-nostd/$cfg)"
    for side in host cortex-m; do
        diff -u <(grep -E '^(control_bits|scalar_bits|plan_hash) = ' "$dir/$side.txt") \
            <(grep -A3 -x "config = $cfg" "$OUT/host.bits" | grep -v '^config') ||
            die "[$cfg] plan bits differ: C API vs the Rust firmware ($side)"
    done
    read -r ftext fdata fbss _ < <(arm-none-eabi-size "$dir/drcc-cortex-m.elf" | awk 'NR == 2')
    finsn=$(sed -n 's/^instructions (valid under -icount shift=0): .* step = \([0-9]*\).*/\1/p' "$dir/cortex-m.txt")
    cinsn=$(sed -n "s/^instructions (valid under -icount shift=0): .*step.* $cfg = \([0-9]*\).*/\1/p" "$OUT/cortex-m.txt")
    [[ -n "$finsn" && -n "$cinsn" ]] || die "[$cfg] no instruction count from the firmware or the C example"
    # The C boundary adds a call and pointer checks, nothing per candidate: the C API's step may
    # take at most 5 % more instructions than the Rust firmware's (the same plan, bit for bit).
    ((cinsn * 100 <= finsn * 105)) ||
        die "[$cfg] the C API's step took $cinsn instructions, more than 1.05 x the Rust firmware's $finsn"
    SUMMARY+=$'\n'"[$cfg] Rust firmware (firmware/cortex-m, $cfg only): text $ftext  data $fdata  bss $fbss;"
    SUMMARY+=" step $finsn instructions (C API: $cinsn, $(awk -v a="$cinsn" -v b="$finsn" 'BEGIN { printf "%+.1f %%", 100 * (a / b - 1) }')); bits identical to the C API's"
done

printf '\n==================== check-ffi summary ====================\n%s\n' "$SUMMARY"
echo "plan bits: C API on x86-64 and Cortex-M4F identical to the Rust API (paper, small)"
echo "check-ffi: OK"
