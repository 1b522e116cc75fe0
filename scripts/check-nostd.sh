#!/usr/bin/env bash
# Checks that drcc-core works without std, in two capacity configurations (firmware/scenario):
#   paper  Controller<40, 400, 40, 16> (the default; firmware linked for a 128 KiB-RAM MCU)
#   small  Controller<20, 100, 10, 8>  (feature `small`; firmware linked for a 64 KiB-RAM MCU)
#   diff-drive  the paper's capacity with the differential-drive plant (feature `diff-drive`)
#   paper-cem   the paper's capacity with the paper's controller, ControllerConfig::PAPER
#               (feature `paper-cem`)
# For each:
#   1. builds and runs firmware/nostd-host: one control step in a #![no_std] #![no_main] x86_64
#      Linux binary (no std, no libc, raw syscalls);
#   2. builds and runs firmware/cortex-m: the same step as Cortex-M4F firmware under QEMU
#      (mps2-an386, semihosting, -icount shift=0 for a reproducible instruction count), with the
#      controller and predictions in statics; the firmware fails if its stack comes within 1 KiB
#      of .bss (the RAM budget of its MCU class, board/mcu-*.x);
#   3. checks both pass (status Feasible, |control| <= 2, max_risk <= 0) and that the plan's bits
#      (control, cost/max_risk/risk_score, a hash of every planned input and position) agree;
#   4. checks the step's Cortex-M4 instruction count (exact under -icount shift=0) against the
#      configuration's budget (BUDGET below), so that a change that slows the MCU step fails here.
# Before that it builds drcc-core alone for thumbv7em-none-eabihf; at the end it prints sizes,
# RAM, the instruction count of the step, a 168 MHz estimate and run times per configuration.
#
# Idempotent; meant for CI on Debian 12 as root (uses sudo for apt-get otherwise). Installs the
# Rust target and, only if missing, qemu-system-arm and binutils-arm-none-eabi.
# Usage: scripts/check-nostd.sh [paper|small|diff-drive|paper-cem]...   (default: all four; QEMU_TIMEOUT=seconds, default 60)
# Outputs: firmware/target/check-nostd/<config>/{host,cortex-m}.txt and drcc-cortex-m.elf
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
# Instructions per control step on the Cortex-M4F that each configuration may take. paper-cem:
# issue 26's target for the paper's configuration (12.9 M, 100 ms at 168 MHz with CPI 1.3).
# small: issue 26 asked for 1.5 M, which the step does not meet (1.72 M); 1.75 M is the target
# its closing note proposed (15 ms at CPI 1.45). paper and diff-drive have no target: their
# budgets are the 24 Dec 2026 counts (14.88 M, 208.1 M) plus about 5 %, a guard against
# regressions. Raise a budget only with the reason in the commit.
declare -A BUDGET=([paper]=15600000 [small]=1750000 [diff-drive]=218000000 [paper-cem]=12900000)
CONFIGS=("$@")
((${#CONFIGS[@]} > 0)) || CONFIGS=(paper small diff-drive paper-cem)

log() { printf '==> %s\n' "$*"; }
die() { printf 'check-nostd: FAIL: %s\n' "$*" >&2; exit 1; }
now() { date +%s.%N; }
since() { awk -v a="$1" -v b="$(now)" 'BEGIN { printf "%.2f s", b - a }'; }
field() { sed -n "s/^$1 = //p" "$2" | head -n1; }

T_ALL=$(now)

# --- Tools ------------------------------------------------------------------------------------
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

# --- drcc-core for the MCU target -------------------------------------------------------------
log "cargo build -p drcc-core --target $TARGET --release"
T=$(now)
(cd "$ROOT" && cargo build -p drcc-core --target "$TARGET" --release)
T_CORE=$(since "$T")
RLIB="${CARGO_TARGET_DIR:-$ROOT/target}/$TARGET/release/libdrcc_core.rlib"

# --- One configuration ------------------------------------------------------------------------
declare -A SUMMARY
run_config() {
    local cfg="$1" features=() dir="$OUT/$1" rc t
    case "$cfg" in
        paper) ;;
        small) features=(--features small) ;;
        diff-drive) features=(--features diff-drive) ;;
        paper-cem) features=(--features paper-cem) ;;
        *) die "unknown configuration $cfg (paper, small, diff-drive, paper-cem)" ;;
    esac
    mkdir -p "$dir"

    log "[$cfg] firmware/nostd-host: build and run"
    t=$(now)
    (cd "$FW/nostd-host" && cargo build --release --locked --target-dir "$FW_TARGET" "${features[@]}")
    local host_build run_host fw_build fw_run
    host_build=$(since "$t")
    t=$(now)
    rc=0
    "$HOST_BIN" >"$dir/host.txt" || rc=$?
    run_host=$(since "$t")
    cat "$dir/host.txt"
    ((rc == 0)) || die "[$cfg] nostd-host exited with status $rc"
    grep -qx 'result = PASS' "$dir/host.txt" || die "[$cfg] nostd-host did not report PASS"
    grep -qx "config = $cfg .*" "$dir/host.txt" || die "[$cfg] nostd-host ran another configuration"

    log "[$cfg] firmware/cortex-m: build and run under QEMU (mps2-an386, -icount shift=0, timeout ${QEMU_TIMEOUT}s)"
    t=$(now)
    (cd "$FW/cortex-m" && cargo build --release --locked --target-dir "$FW_TARGET" "${features[@]}")
    fw_build=$(since "$t")
    cp "$ELF" "$dir/drcc-cortex-m.elf"
    t=$(now)
    rc=0
    timeout "$QEMU_TIMEOUT" qemu-system-arm -cpu cortex-m4 -machine mps2-an386 -nographic \
        -semihosting-config enable=on,target=native -icount shift=0 -kernel "$dir/drcc-cortex-m.elf" \
        </dev/null >"$dir/cortex-m.txt" 2>&1 || rc=$?
    fw_run=$(since "$t")
    cat "$dir/cortex-m.txt"
    ((rc != 124)) || die "[$cfg] QEMU timed out after ${QEMU_TIMEOUT}s"
    ((rc == 0)) || die "[$cfg] firmware exited with status $rc"
    grep -qx 'result = PASS' "$dir/cortex-m.txt" || die "[$cfg] firmware did not report PASS"
    grep -qx "config = $cfg .*" "$dir/cortex-m.txt" || die "[$cfg] firmware ran another configuration"

    log "[$cfg] firmware/cortex-m with feature phases: the step's parts run apart"
    (cd "$FW/cortex-m" && cargo build --release --locked --target-dir "$FW_TARGET" "${features[@]}" --features phases)
    rc=0
    timeout "$QEMU_TIMEOUT" qemu-system-arm -cpu cortex-m4 -machine mps2-an386 -nographic \
        -semihosting-config enable=on,target=native -icount shift=0 -kernel "$ELF" \
        </dev/null >"$dir/cortex-m-phases.txt" 2>&1 || rc=$?
    ((rc == 0)) || die "[$cfg] firmware (phases) exited with status $rc"
    grep '^phases ' "$dir/cortex-m-phases.txt" || die "[$cfg] firmware (phases) printed no phases"

    log "[$cfg] compare plan bits (x86-64 vs Cortex-M4F)"
    grep -E "$COMPARE" "$dir/host.txt" >"$dir/host.bits" || die "[$cfg] no bits in host output"
    grep -E "$COMPARE" "$dir/cortex-m.txt" >"$dir/cortex-m.bits" || die "[$cfg] no bits in firmware output"
    [[ $(wc -l <"$dir/host.bits") -eq 3 ]] || die "[$cfg] expected 3 bit lines from nostd-host"
    if ! diff -u "$dir/host.bits" "$dir/cortex-m.bits"; then
        die "[$cfg] plan bits differ between x86-64 and Cortex-M4F"
    fi

    local text data bss ctrl_text=0 size kind name step_insn
    read -r text data bss _ < <(arm-none-eabi-size "$dir/drcc-cortex-m.elf" | awk 'NR == 2')
    # Text of the controller itself: drcc_core, libm and the firmware's main (into which the
    # step is inlined); the rest is core::fmt, semihosting and runtime support.
    while read -r _ size kind name; do
        if [[ "$kind" == [tT] && "$name" =~ drcc_core|drcc_scenario|libm|__cortex_m_rt_main ]]; then
            ctrl_text=$((ctrl_text + 16#$size))
        fi
    done < <(arm-none-eabi-nm -S "$dir/drcc-cortex-m.elf")
    step_insn=$(sed -n 's/^instructions (valid under -icount shift=0): .* step = \([0-9]*\).*/\1/p' "$dir/cortex-m.txt")
    [[ -n "$step_insn" ]] || die "[$cfg] the firmware printed no instruction count"
    ((step_insn <= BUDGET[$cfg])) ||
        die "[$cfg] the step took $step_insn Cortex-M4 instructions, over its budget of ${BUDGET[$cfg]} (BUDGET in scripts/check-nostd.sh)"
    SUMMARY[$cfg]=$(
        cat <<EOF
[$cfg] $(field config "$dir/host.txt")
  size_of::<Controller>()  x86-64: $(field 'size_of::<Controller>()' "$dir/host.txt") B   thumbv7em: $(field 'size_of::<Controller>()' "$dir/cortex-m.txt") B
  size_of::<Predictions>() x86-64: $(field 'size_of::<Predictions>()' "$dir/host.txt") B   thumbv7em: $(field 'size_of::<Predictions>()' "$dir/cortex-m.txt") B
  firmware (arm-none-eabi-size): text $text  data $data  bss $bss   (controller code from nm: $ctrl_text B)
  peak stack: $(field peak_stack "$dir/cortex-m.txt")
  RAM: $(field ram "$dir/cortex-m.txt")
  control_bits: $(field control_bits "$dir/host.txt")  plan_hash: $(field plan_hash "$dir/host.txt")  -> identical on x86-64 and Cortex-M4F
  status: $(field status "$dir/host.txt")   cost = $(field cost "$dir/host.txt")
  instructions per control step (Cortex-M4, QEMU -icount): $step_insn (budget ${BUDGET[$cfg]})
  $(sed -n 's/^phases (instructions, -icount): /phases, run apart (instructions): /p' "$dir/cortex-m-phases.txt")
  $(sed -n 's/^core sqrtf instructions per call/square root: instructions per call/p' "$dir/cortex-m.txt")
EOF
    )
    # CPI range from the step's instruction mix and Cortex-M4 timings
    # (firmware/cortex-m/tools/insn-mix.sh), zero-wait-state fetch assumed.
    SUMMARY[$cfg]+=$'\n'$(awk -v n="$step_insn" 'BEGIN { printf "  at 168 MHz, CPI 1.1 / 1.3 / 1.45: %.1f / %.1f / %.1f ms per step (estimate)", 1.1 * n / 168e3, 1.3 * n / 168e3, 1.45 * n / 168e3 }')
    SUMMARY[$cfg]+=$'\n'"  times: nostd-host build $host_build, run $run_host; firmware build $fw_build, QEMU run $fw_run"
}

for cfg in "${CONFIGS[@]}"; do
    run_config "$cfg"
done

# --- Summary ----------------------------------------------------------------------------------
CORE_RLIB="n/a"
[[ -f "$RLIB" ]] && CORE_RLIB="$(stat -c %s "$RLIB") bytes ($RLIB)"
printf '\n==================== check-nostd summary ====================\n'
printf 'drcc-core rlib (thumbv7em, release): %s (build %s)\n' "$CORE_RLIB" "$T_CORE"
for cfg in "${CONFIGS[@]}"; do
    printf '%s\n' "${SUMMARY[$cfg]}"
done
printf 'total %s\ncheck-nostd: OK\n' "$(since "$T_ALL")"
