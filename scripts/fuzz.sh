#!/usr/bin/env bash
# Fuzzes drcc-core and drcc-host with cargo-fuzz (libFuzzer, AddressSanitizer, debug assertions):
#   1. installs cargo-fuzz (and the nightly toolchain) if missing;
#   2. builds every target of fuzz/ (`cargo +nightly fuzz build`);
#   3. replays every file under fuzz/regressions/<target>/ once (a crash fails the run);
#   4. runs each target for FUZZ_SECONDS seconds (default 60; FUZZ_JOBS at a time) on fuzz/corpus/<target> (kept
#      between runs, git-ignored) seeded from fuzz/seeds/<target>; a crash fails the run and
#      leaves its input in fuzz/artifacts/<target>/ (minimize it with
#      `cd fuzz && cargo +nightly fuzz tmin <target> <file>` and add it to fuzz/regressions/).
# Every step runs to the end; the script fails at the end if any replay or target failed.
#
# Usage: scripts/fuzz.sh [TARGET]...   (default: all targets, as `cargo fuzz list` gives them, so
# a [[bin]] in fuzz/Cargo.toml is a target here; ffi_api fuzzes the C API of ffi/)
# One target without drcc-host's tree (the core and C API targets need only drcc-core/drcc-ffi):
#   cd fuzz && cargo +nightly fuzz run ffi_api --no-default-features -- -max_total_time=20
# Environment: FUZZ_SECONDS (per target, default 60), FUZZ_JOBS (targets fuzzed at a time,
# default one per CPU), FUZZ_BUILD_ONLY=1 (steps 1 and 2 only), FUZZ_RSS_MB (libFuzzer -rss_limit_mb and
# -malloc_limit_mb, default 2048), FUZZ_TOOLCHAIN (default nightly), FUZZ_SEED (libFuzzer -seed,
# for a repeatable exploration; default random).
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
FUZZ="$ROOT/fuzz"
SECS="${FUZZ_SECONDS:-60}"
JOBS="${FUZZ_JOBS:-$(nproc)}"
RSS="${FUZZ_RSS_MB:-2048}"
TC="${FUZZ_TOOLCHAIN:-nightly}"
TRIPLE="$(rustc -vV | sed -n 's/^host: //p')"
BIN="$FUZZ/target/$TRIPLE/release"

log() { printf '==> %s\n' "$*"; }
# The first panic or sanitizer report of libFuzzer log $1, each line indented by $2.
crash_lines() {
    grep -E -m2 -A1 "panicked at|ERROR: (libFuzzer|AddressSanitizer)" "$1" | cut -c1-300 | sed "s/^/$2/" || true
}
now() { date +%s.%N; }
since() { awk -v a="$1" -v b="$(now)" 'BEGIN { printf "%.1f s", b - a }'; }
T_ALL=$(now)

# --- 1. Tools ---------------------------------------------------------------------------------
log "tools"
if ! rustup toolchain list | grep -q "^$TC"; then
    rustup toolchain install "$TC" --profile minimal
fi
if ! command -v cargo-fuzz >/dev/null; then
    cargo install cargo-fuzz --locked
fi

cd "$FUZZ"
mapfile -t ALL < <(cargo "+$TC" fuzz list)
TARGETS=("$@")
((${#TARGETS[@]} > 0)) || TARGETS=("${ALL[@]}")

# The parser targets write each input to a scratch file: keep those in memory and clean up.
export DRCC_FUZZ_TMP
if [[ -d /dev/shm && -w /dev/shm ]]; then
    DRCC_FUZZ_TMP="$(mktemp -d /dev/shm/drcc-fuzz.XXXXXX)"
else
    DRCC_FUZZ_TMP="$(mktemp -d)"
fi
trap 'rm -rf "$DRCC_FUZZ_TMP"' EXIT

# --- 2. Build ---------------------------------------------------------------------------------
log "cargo +$TC fuzz build"
T=$(now)
cargo "+$TC" fuzz build
T_BUILD=$(since "$T")
if [[ "${FUZZ_BUILD_ONLY:-0}" == 1 ]]; then
    echo "fuzz: built in $T_BUILD (FUZZ_BUILD_ONLY=1)"
    exit 0
fi

FAILED=()
declare -A RESULT

# --- 3. Replay the regressions ----------------------------------------------------------------
log "replay fuzz/regressions"
T=$(now)
if [[ -d regressions ]]; then
    for dir in regressions/*/; do
        t="$(basename "$dir")"
        [[ -x "$BIN/$t" ]] || { echo "regressions/$t: no such target" >&2; FAILED+=("regressions/$t (no target)"); continue; }
        for f in "$dir"*; do
            [[ -f "$f" && "$(basename "$f")" != README* ]] || continue
            if "$BIN/$t" -rss_limit_mb="$RSS" -malloc_limit_mb="$RSS" "$f" >"$DRCC_FUZZ_TMP/replay.log" 2>&1; then
                echo "  ok    $f"
            else
                echo "  CRASH $f"
                crash_lines "$DRCC_FUZZ_TMP/replay.log" "        "
                FAILED+=("$f")
            fi
        done
    done
fi
T_REPLAY=$(since "$T")

# --- 4. Fuzz ---------------------------------------------------------------------------------
# FUZZ_JOBS targets at a time (default: one per CPU), each its own libFuzzer process run straight
# from the build (as `cargo fuzz run` would, with its -artifact_prefix), so no cargo lock is
# shared; the results are reported in the targets' order once all have finished.
fuzz_one() {
    local t="$1" T rc=0
    T=$(now)
    mkdir -p "corpus/$t" "artifacts/$t"
    local corpora=("corpus/$t")
    [[ -d "seeds/$t" ]] && corpora+=("seeds/$t")
    "$BIN/$t" -artifact_prefix="artifacts/$t/" ${FUZZ_SEED:+-seed="$FUZZ_SEED"} -max_total_time="$SECS" \
        -rss_limit_mb="$RSS" -malloc_limit_mb="$RSS" -timeout=10 -print_final_stats=1 "${corpora[@]}" \
        >"$DRCC_FUZZ_TMP/$t.log" 2>&1 || rc=$?
    printf '%s %s\n' "$rc" "$(since "$T")" >"$DRCC_FUZZ_TMP/$t.rc"
}
for t in "${TARGETS[@]}"; do
    [[ -x "$BIN/$t" ]] || { echo "fuzz: no target $t in $BIN" >&2; FAILED+=("fuzz $t (no target)"); continue; }
    while (($(jobs -rp | wc -l) >= JOBS)); do wait -n || true; done
    log "fuzz $t for ${SECS} s"
    fuzz_one "$t" &
done
wait || true
for t in "${TARGETS[@]}"; do
    [[ -f "$DRCC_FUZZ_TMP/$t.rc" ]] || continue
    read -r rc took <"$DRCC_FUZZ_TMP/$t.rc"
    runs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$DRCC_FUZZ_TMP/$t.log" | tail -n1)
    if ((rc == 0)); then
        RESULT[$t]="ok     ${runs:-?} runs in $took"
    else
        RESULT[$t]="CRASH  after $took, input in fuzz/artifacts/$t/"
        echo "fuzz $t:"
        crash_lines "$DRCC_FUZZ_TMP/$t.log" "    "
        grep -E "Test unit written to|artifact_prefix" "$DRCC_FUZZ_TMP/$t.log" | tail -n 2 | sed 's/^/    /' || true
        echo "    reproduce: cd fuzz && cargo +$TC fuzz run $t <the input>"
        FAILED+=("fuzz $t")
    fi
done

# --- Summary ----------------------------------------------------------------------------------
printf '\n==================== fuzz summary ====================\n'
printf 'build %s, replay %s\n' "$T_BUILD" "$T_REPLAY"
for t in "${TARGETS[@]}"; do
    printf '%-24s %s\n' "$t" "${RESULT[$t]:-not run}"
done
printf 'total %s\n' "$(since "$T_ALL")"
if ((${#FAILED[@]} > 0)); then
    printf 'fuzz: FAIL (%d): %s\n' "${#FAILED[@]}" "${FAILED[*]}" >&2
    exit 1
fi
echo "fuzz: OK"
