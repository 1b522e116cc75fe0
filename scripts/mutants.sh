#!/usr/bin/env bash
# Mutation testing of the core: applies each planted bug of scripts/mutants.txt, one at a time,
# to a scratch copy of the working tree, runs the core's unit tests and the CPU suites of
# drcc-tests, and prints a table of killed / survived mutants. Not part of scripts/test.sh (it
# builds and tests once per mutant: about 6.5 minutes for the 22 on a 2-vCPU VM with a warm
# build cache; docs/testing.md).
#
#   bash scripts/mutants.sh              # every mutant of scripts/mutants.txt
#   bash scripts/mutants.sh NAME...      # only these (e.g. time-misalignment)
#
# MUTANTS_GPU=1 adds tests/gpu_equivalence.rs to the suites (needs a Vulkan adapter).
# MUTANTS_DIR sets the scratch copy (default ${TMPDIR:-/tmp}/drcc-mutants; kept between runs,
# so builds are reused). The builds go to its own target/ (MUTANTS_TARGET_DIR overrides that),
# never to CARGO_TARGET_DIR: cargo names a workspace crate's artifacts by its path relative to
# the workspace root, so a target directory shared with another checkout would hand that
# checkout a mutant's build (its sources being older than the artifact).
# Each mutant's test output is in $MUTANTS_DIR/logs/NAME.log. Exits 1 if a mutant survived or
# could not be applied, or if the unmutated tree fails its tests.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
repo=$(pwd)
list="$repo/scripts/mutants.txt"
scratch="${MUTANTS_DIR:-${TMPDIR:-/tmp}/drcc-mutants}"
export CARGO_TARGET_DIR="${MUTANTS_TARGET_DIR:-$scratch/target}"

suites=(batched cem_behaviour determinism exact_property no_alloc robustness safety_property
    smooth_motion time_alignment work_bound)
if [ "${MUTANTS_GPU:-0}" = 1 ]; then
    suites+=(gpu_equivalence)
    export DRCC_REQUIRE_GPU=1
else
    export DRCC_REQUIRE_GPU=0
fi
test_args=()
for s in "${suites[@]}"; do test_args+=(--test "$s"); done

# The scratch copy: every tracked or untracked, not ignored file of the working tree. Files
# whose content did not change keep their timestamps, so cargo reuses the previous run's builds.
echo "==> scratch copy in $scratch"
mkdir -p "$scratch/tree" "$scratch/logs"
git ls-files -z --cached --others --exclude-standard | python3 -c '
import sys, pathlib, shutil
dst = pathlib.Path(sys.argv[1])
for f in sys.stdin.buffer.read().split(b"\0"):
    src = pathlib.Path(f.decode())
    if not f or not src.is_file():
        continue
    out = dst / src
    if not out.is_file() or out.read_bytes() != src.read_bytes():
        out.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(src, out)
' "$scratch/tree"
tree="$scratch/tree"

# apply NAME: applies mutant NAME to $tree (the files were restored before); prints the files.
apply() {
    python3 - "$list" "$1" "$tree" <<'PY'
import sys, pathlib
path, want, tree = sys.argv[1], sys.argv[2], pathlib.Path(sys.argv[3])
hunks, cur = [], None  # (file, old lines, new lines)
for line in open(path, encoding="utf-8").read().split("\n"):
    if line.startswith("@ "):
        name, _, f = line[2:].partition("|")
        cur = f.strip() if name.strip() == want else None
    elif cur is None or not line or line.startswith("#"):
        continue
    elif line.startswith("-"):
        if not hunks or hunks[-1][0] != cur or hunks[-1][2]:
            hunks.append((cur, [], []))
        hunks[-1][1].append(line[2:])
    elif line.startswith("+"):
        hunks[-1][2].append(line[2:])
if not hunks:
    sys.exit(f"mutant {want!r} not in {path}")
files = []
for f, old, new in hunks:
    p = tree / f
    text = p.read_text(encoding="utf-8")
    o, n = "\n".join(old), "\n".join(l for l in new)
    if text.count(o) != 1:
        sys.exit(f"mutant {want!r}: {f} has {text.count(o)} copies of:\n{o}")
    p.write_text(text.replace(o, n), encoding="utf-8")
    files.append(f)
print(" ".join(sorted(set(files))))
PY
}

# run LOG: the core's unit tests and the suites (both, whatever the first says, so the table
# lists every test a mutant fails), in $tree; status 0 iff all pass.
run() {
    local unit=0 suites=0
    (cd "$tree" && cargo test --locked --no-fail-fast -p drcc-core --lib) >"$1" 2>&1 || unit=1
    (cd "$tree" && cargo test --locked --no-fail-fast -p drcc-tests "${test_args[@]}") \
        >>"$1" 2>&1 || suites=1
    [ "$unit" -eq 0 ] && [ "$suites" -eq 0 ]
}

# failing LOG: the failing tests of a log, "suite::test" (or the build error).
failing() {
    if grep -q "^error\[\|^error: could not compile" "$1"; then
        echo "build error"
        return
    fi
    awk '/Running unittests/ { s = "drcc-core" }
         /Running tests\// { s = $2; sub(/^tests\//, "", s); sub(/\.rs$/, "", s) }
         / \.\.\. FAILED$/ { printf "%s%s::%s", sep, s, $2; sep = ", " }' "$1"
}

names=("$@")
if ((${#names[@]} == 0)); then
    mapfile -t names < <(sed -n 's/^@ \([^|]*\)|.*/\1/p' "$list" | sed 's/ *$//' | awk '!seen[$0]++')
fi

echo "==> baseline (unmutated)"
start=$(date +%s)
if ! run "$scratch/logs/baseline.log"; then
    echo "mutants.sh: the unmutated tree fails its tests: $(failing "$scratch/logs/baseline.log")" >&2
    echo "(log: $scratch/logs/baseline.log)" >&2
    exit 1
fi
echo "    passed ($(($(date +%s) - start)) s)"

results=()
killed=0
survived=0
broken=0
for name in "${names[@]}"; do
    log="$scratch/logs/$name.log"
    t0=$(date +%s)
    if ! files=$(apply "$name" 2>"$log"); then
        results+=("| $name | – | NOT APPLIED | $(tail -1 "$log") | 0 |")
        broken=$((broken + 1))
        continue
    fi
    if run "$log"; then
        verdict="SURVIVED"
        why="–"
        survived=$((survived + 1))
    else
        verdict="killed"
        why=$(failing "$log")
        killed=$((killed + 1))
    fi
    # Restore the mutated files (with a new timestamp, so that cargo rebuilds them).
    for f in $files; do cp "$repo/$f" "$tree/$f"; done
    secs=$(($(date +%s) - t0))
    echo "    $name: $verdict ($secs s) $why"
    results+=("| $name | $files | $verdict | $why | $secs |")
done

echo
echo "| mutant | file | result | failing tests | s |"
echo "|---|---|---|---|---|"
printf '%s\n' "${results[@]}"
echo
echo "killed $killed / survived $survived / not applied $broken, of ${#names[@]} ($(($(date +%s) - start)) s in all)"
[ "$survived" -eq 0 ] && [ "$broken" -eq 0 ]
