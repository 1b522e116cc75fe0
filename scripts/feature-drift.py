#!/usr/bin/env python3
"""Lists the crates of drcc-py's dependency tree whose features differ between a build of
drcc-py alone (what `pip install ./python` compiles) and the workspace's build (what `cargo test
--workspace` compiled). Any difference makes the wheel's build recompile that crate and all that
depend on it; python/Cargo.toml names the features to close it. Exit 0 always; prints nothing
when the sets agree."""

import re
import subprocess
import sys


def features(args):
    out = subprocess.run(["cargo", "tree", "--locked", "-e", "features", "--prefix", "none", *args],
                         check=True, capture_output=True, text=True).stdout
    d = {}
    for line in out.splitlines():
        m = re.match(r'(\S+) feature "([^"]+)"', line.strip())
        if m:
            d.setdefault(m.group(1), set()).add(m.group(2))
        else:
            m = re.match(r"(\S+) v\S+", line.strip())
            if m:
                d.setdefault(m.group(1), set())
    return d


py, ws = features(["-p", "drcc-py"]), features(["--workspace"])
drift = [(k, sorted(ws[k] - py[k]), sorted(py[k] - ws[k])) for k in sorted(py) if k in ws and py[k] != ws[k]]
for name, ws_only, py_only in drift:
    print(f"feature drift: {name}: the workspace build adds {ws_only}, drcc-py alone adds {py_only}",
          file=sys.stderr)
if drift:
    print("(python/Cargo.toml's pinned features no longer match: the wheel's build will recompile "
          "these crates and their dependents)", file=sys.stderr)
