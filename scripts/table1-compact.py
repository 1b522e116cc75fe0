#!/usr/bin/env python3
"""Usage: table1-compact.py REPORT.md

Prints the README's compact Table I (ours beside the paper's, the paper's rows only) from the
"Table I, ETH / Hotel: ours beside the paper" sections of a `drcc eval --all-methods` or
`drcc merge` report: per scene and paper row, our cell (with its ≈ / ↑ / ↓ mark) above the
paper's, positional cost in the reference's unit of the row. Our comp column adds the p99."""
import re, sys

text = open(sys.argv[1]).read()
out = ["| Scene | Row | | Collision | Min dist (m) | Success % | Pos. cost (ref. unit) | Comp (ms), p99 |",
       "|---|---|---|---:|---:|---:|---:|---:|"]
for sec in re.finditer(r"### Table I, (\w+): ours beside the paper\n(.*?)(?=\n### |\n\*\*|\nPaper: )", text, re.S):
    scene, body = sec.group(1), sec.group(2)
    label = None
    for line in body.splitlines():
        c = [x.strip() for x in line.split("|")]
        if len(c) < 9 or c[1].startswith("Row") or c[1].startswith("---"):
            continue
        if c[1] == "**Rows the paper does not have**":
            break
        if c[2] == "paper":
            label = c[1].strip("*")
            out.append(f"| {scene} | {label} | paper | {c[3]} | {c[4]} | {c[5]} | {c[6]} | {c[7]} |")
        elif c[2].startswith("ours: no ") or c[2].startswith("ours: not "):
            out.append(f"| | | ours | – | – | – | – | – |")
        elif c[2].startswith("ours:"):
            runs = re.search(r"\((\d+) runs\)$", c[2])
            out.append(f"| | | ours ({runs.group(1) if runs else '?'} runs) | {c[3]} | {c[4]} | {c[5]} | {c[6]} | {c[7]}, {c[8]} |")
print("\n".join(out))
