#!/usr/bin/env python3
"""Where a control step's Cortex-M4 instructions go, from a QEMU execution log.

Reads the log of `qemu-system-arm ... -d in_asm,exec,nochain` (a file or a FIFO), counts every
instruction executed between the N-th execution of the BEGIN address and the next execution of
the END address (the firmware's `trace_marker` for both, or the C example's
`example_step_begin` / `example_step_end`), and prints

  * the instructions per symbol (from `arm-none-eabi-nm -S -C`), most first;
  * the hottest groups of instructions that ran equally often (loops), with their address
    range and symbol: a loop whose count per iteration differs between two builds of the same
    code is where their instruction counts part (how the C API's spilled screen loop was found,
    docs/embedded.md, "The C API and the screen's loop").

Usage: profile.py LOG ELF BEGIN END [N=1]   (addresses in hex). See profile.sh.
"""
import bisect
import collections
import re
import subprocess
import sys


def symbols(elf):
    out = subprocess.run(["arm-none-eabi-nm", "-S", "-C", elf], capture_output=True, text=True, check=True).stdout
    syms = []
    for line in out.splitlines():
        p = line.split(None, 3)
        if len(p) == 4 and p[2] in "tTwW":
            syms.append((int(p[0], 16), int(p[1], 16), p[3]))
    syms.sort()
    return syms


def count(log, begin, end, nth):
    """Executions per instruction address between the nth `begin` and the next `end`."""
    insn = re.compile(r"^0x([0-9a-f]+):")
    trace = re.compile(r"^Trace \d+: \S+ \[[0-9a-f]+/([0-9a-f]+)/")
    blocks, cur, counts, seen, on = {}, None, collections.Counter(), 0, False
    with open(log) as f:
        for line in f:
            if line.startswith("IN:"):
                cur = []
                continue
            m = insn.match(line)
            if m and cur is not None:
                cur.append(int(m.group(1), 16))
                continue
            m = trace.match(line)
            if not m:
                continue
            pc = int(m.group(1), 16)
            if cur and cur[0] == pc:
                blocks[pc] = cur
            cur = None
            if not on:
                if pc == begin:
                    seen += 1
                    on = seen == nth
                continue
            if pc == end:
                break
            for a in blocks.get(pc, ()):
                counts[a] += 1
    return counts


def main():
    if len(sys.argv) not in (5, 6):
        sys.exit(__doc__)
    log, elf = sys.argv[1], sys.argv[2]
    begin, end = int(sys.argv[3], 16) & ~1, int(sys.argv[4], 16) & ~1
    nth = int(sys.argv[5]) if len(sys.argv) == 6 else 1
    counts = count(log, begin, end, nth)
    total = sum(counts.values())
    if total == 0:
        sys.exit("profile.py: no instructions between the markers (wrong addresses or N?)")
    syms = symbols(elf)
    starts = [s[0] for s in syms]

    def name(a):
        i = bisect.bisect_right(starts, a) - 1
        return syms[i][2] if i >= 0 and a < syms[i][0] + syms[i][1] else "?"

    # The markers' own bodies are not the step's (the C example paints the stack in
    # example_step_begin): left out of the figures, and said so.
    markers = {name(begin), name(end)}
    per = collections.Counter()
    groups = collections.defaultdict(list)
    left_out = 0
    for a, n in counts.items():
        if name(a) in markers:
            left_out += n
            continue
        per[name(a)] += n
        groups[(name(a), n)].append(a)
    total -= left_out
    print(f"instructions executed: {total} (left out: {left_out} in {', '.join(sorted(markers))})")
    print("\nper symbol:")
    for s, n in per.most_common(20):
        print(f"  {n:10d} {100 * n / total:5.1f} %  {s[:100]}")
    print("\nhottest groups of instructions that ran equally often (executions x instructions):")
    hot = sorted(groups.items(), key=lambda kv: -kv[0][1] * len(kv[1]))[:15]
    for (s, n), addrs in hot:
        print(f"  {n * len(addrs):10d} = {n:8d} x {len(addrs):3d}  0x{min(addrs):x}-0x{max(addrs):x}  {s[:70]}")


if __name__ == "__main__":
    main()
