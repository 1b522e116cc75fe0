#!/usr/bin/env python3
"""Usage: compare-runs.py OLD_DIR NEW_DIR (see scripts/same-behaviour.sh).

Compares two eval/forecast JSON trees, timings aside: every key that holds a wall time
(comp_ms, wall_s, threads, and the mean/std/median/p99/max of comp and frame-time stats; their
n is kept) is dropped; everything else must be equal exactly (floats by their JSON text). NEW_KEYS=a,b (environment)
names keys a change added on purpose: found only in the new files they are not differences (a key
found only in the old files always is). A neural forecaster's `model` path is compared from its
checkout's `host/` on, so that a base built in a worktree compares equal."""
import json, sys, os
TIMED = {"comp", "frame_ms_learned", "frame_ms_cv", "crowded_frame_ms_learned", "frame_ms", "crowded_frame_ms", "frame_ms_20_to_30"}
DROP = {"comp_ms", "wall_s", "threads"}
NEW_KEYS = {k for k in os.environ.get("NEW_KEYS", "").split(",") if k}
def strip(v, key=None):
    if key == "model" and isinstance(v, str) and "/host/" in v:
        return v[v.rindex("/host/") + 1:]
    if key == "seed" and isinstance(v, str):
        return v  # seeds are written as strings since issue 19; old files hold numbers
    if key == "seed" and v is not None:
        return str(v)
    if isinstance(v, dict):
        if key in TIMED:
            return {"n": v.get("n")}
        return {k: strip(x, k) for k, x in v.items() if k not in DROP}
    if isinstance(v, list):
        return [strip(x) for x in v]
    return v
def load(p):
    with open(p) as f:
        # floats compared as their text; integers exactly (a seed above 2^53 too)
        return strip(json.load(f, parse_float=lambda s: s))
def diff(a, b, path="$", out=None):
    if out is None: out = []
    if type(a) != type(b): out.append(f"{path}: type {type(a).__name__} vs {type(b).__name__}")
    elif isinstance(a, dict):
        for k in sorted(set(a) | set(b)):
            if k not in a and k in NEW_KEYS: continue
            if k not in a or k not in b: out.append(f"{path}.{k}: only in {'new' if k not in a else 'old'}")
            else: diff(a[k], b[k], f"{path}.{k}", out)
    elif isinstance(a, list):
        if len(a) != len(b): out.append(f"{path}: length {len(a)} vs {len(b)}")
        for i, (x, y) in enumerate(zip(a, b)): diff(x, y, f"{path}[{i}]", out)
    elif a != b: out.append(f"{path}: {a!r} vs {b!r}")
    return out
old, new = sys.argv[1], sys.argv[2]
bad = 0; n = 0
for root, _, files in os.walk(old):
    for f in sorted(files):
        if not f.endswith(".json"): continue
        p = os.path.join(root, f); q = os.path.join(new, os.path.relpath(p, old)); n += 1
        if not os.path.exists(q): print("missing", q); bad += 1; continue
        d = diff(load(p), load(q))
        runs = ""
        try:
            j = json.load(open(p)); runs = f", {len(j['runs'])} runs" if 'runs' in j else f", {len(j['scenes'])} scenes"
        except Exception: pass
        print(f"{os.path.relpath(p, old)}: {'identical apart from timings' if not d else str(len(d)) + ' differences'}{runs}")
        for x in d[:10]: print("   ", x)
        bad += bool(d)
for root, _, files in os.walk(old):
    for f in sorted(files):
        if f.endswith(".csv") and "demo" in f:
            p = os.path.join(root, f); q = os.path.join(new, os.path.relpath(p, old)); n += 1
            same = os.path.exists(q) and open(p).read() == open(q).read()
            print(f"{os.path.relpath(p, old)}: {'byte-identical' if same else 'DIFFERENT'}"); bad += not same
print(f"{n} files compared, {bad} differ"); sys.exit(1 if bad else 0)
