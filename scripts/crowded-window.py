#!/usr/bin/env python3
"""The most crowded 10 s window of a scene: the start index for `drcc eval --start-index`.

Reads the scene's test file as host/src does (python 3 stdlib only):
- the file: `eth-ucy/trajectron_split/all_data/<seq>.txt`, the scene's first test sequence
  (host/src/data.rs `SceneName::test_sequences`, host/src/scene.rs `load_scene`): eth biwi_eth,
  hotel biwi_hotel, univ students001, zara1 crowds_zara01, zara2 crowds_zara02;
- rows `frame id x y`, whitespace separated, frame and id possibly written as floats; grid step =
  frame // 10 - min(frame // 10) (data.rs `load_trajectron`);
- tracks per id, split where a step is missing (data.rs `Recording::tracks`);
- a pedestrian is present at time t when its track covers grid g = start + t / 0.4 (within 1e-6;
  replay.rs `Crowd::track_position` / `present`, linear interpolation, the default). ETH's clock
  is the paper's, 0.4 s per row, as every other scene's.

A run (host/src/sim.rs `RUN_DURATION`) lasts 10 s and is checked every 0.1 s, t = 0.0 ... 10.0
(101 times, 25 rows of 0.4 s after the start row: grid start ... start + 25). Every present
pedestrian is visible to the planner, which keeps the nearest CAPACITY = 32
(host/src/planners/drcc.rs).

For each start index whose window lies inside the recording (start + 25 <= last step) this takes
the number present at the 101 control times; it prints the start index with the largest mean
(ties: the earliest), the window's span, mean and max present, and how many of its control
times have more than 32 present.

Usage: scripts/crowded-window.py SCENE [--data DIR] [--top N]
"""

import argparse
import os
import sys

SEQUENCE = {
    "eth": "biwi_eth",
    "hotel": "biwi_hotel",
    "univ": "students001",
    "zara1": "crowds_zara01",
    "zara2": "crowds_zara02",
}
ROW_DT = 0.4  # s per grid step
CONTROL_DT = 0.1  # s per control step
RUN_DURATION = 10.0  # s
CAPACITY = 32
QUARTERS = round(ROW_DT / CONTROL_DT)  # control times per grid step (4)
WINDOW_ROWS = round(RUN_DURATION / ROW_DT)  # 25
WINDOW_TIMES = round(RUN_DURATION / CONTROL_DT) + 1  # 101


def load(path):
    """Tracks `(id, first_step, last_step)` of a Trajectron++ file, as data.rs reads it."""
    rows = []
    with open(path) as f:
        for n, line in enumerate(f, 1):
            toks = line.split()
            if not toks:
                continue
            if len(toks) != 4:
                sys.exit(f"{path}:{n}: {len(toks)} fields, want 4")
            frame, pid = float(toks[0]), float(toks[1])
            if frame != int(frame) or pid != int(pid) or frame < 0 or pid < 0:
                sys.exit(f"{path}:{n}: frame / id not a non-negative integer")
            rows.append((int(frame) // 10, int(pid)))
    if not rows:
        sys.exit(f"{path}: no data row")
    lo = min(r[0] for r in rows)
    keys = sorted({(pid, step - lo) for step, pid in rows})
    if len(keys) != len(rows):
        sys.exit(f"{path}: duplicate (step, id) rows")
    tracks = []
    for pid, step in keys:
        if tracks and tracks[-1][0] == pid and tracks[-1][2] + 1 == step:
            tracks[-1][2] = step
        else:
            tracks.append([pid, step, step])
    return tracks, max(k[1] for k in keys), len({k[0] for k in keys})


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("scene", choices=sorted(SEQUENCE))
    here = os.path.dirname(os.path.abspath(__file__))
    default_data = os.environ.get("DRCC_DATA", os.path.join(here, "..", "..", "shared", "data"))
    ap.add_argument("--data", default=default_data, help="folder holding eth-ucy/ (default: $DRCC_DATA, else ../shared/data)")
    ap.add_argument("--top", type=int, default=5, help="also list the N best start indices")
    a = ap.parse_args()
    path = os.path.join(a.data, "eth-ucy", "trajectron_split", "all_data", SEQUENCE[a.scene] + ".txt")
    tracks, last, ids = load(path)

    # Present count at every control time of the whole recording, on the quarter-step grid
    # q = 4·step + j: a track covering steps first..last covers q = 4·first .. 4·last.
    total = QUARTERS * last + 1
    diff = [0] * (total + 1)
    for _, first, end in tracks:
        diff[QUARTERS * first] += 1
        diff[QUARTERS * end + 1] -= 1
    count, run = [], 0
    for q in range(total):
        run += diff[q]
        count.append(run)

    results = []
    for start in range(0, last - WINDOW_ROWS + 1):
        w = count[QUARTERS * start : QUARTERS * start + WINDOW_TIMES]
        results.append((sum(w) / len(w), max(w), sum(c > CAPACITY for c in w), start, min(w)))
    if not results:
        sys.exit(f"{path}: shorter than one {RUN_DURATION} s window")
    best = max(results, key=lambda r: (r[0], -r[3]))
    mean, peak, over, start, low = best
    rows_here = [sum(1 for _, f, e in tracks if f <= s <= e) for s in range(start, start + WINDOW_ROWS + 1)]
    print(f"scene {a.scene} ({SEQUENCE[a.scene]}.txt): {ids} pedestrians, {len(tracks)} track pieces, grid steps 0..{last} ({last * ROW_DT:.1f} s)")
    print(f"most crowded {RUN_DURATION:g} s window: --start-index {start}")
    print(f"  span: grid {start}..{start + WINDOW_ROWS} = {start * ROW_DT:.1f} s .. {(start + WINDOW_ROWS) * ROW_DT:.1f} s of the recording (raw frames {10 * start}..{10 * (start + WINDOW_ROWS)} after the first)")
    print(f"  present at the {WINDOW_TIMES} control times: mean {mean:.2f}, max {peak}, min {low}; more than {CAPACITY} at {over} of them")
    print(f"  present at the {WINDOW_ROWS + 1} rows: mean {sum(rows_here) / len(rows_here):.2f}, max {max(rows_here)}")
    whole = sum(count) / len(count)
    print(f"  (whole recording: mean {whole:.2f}, max {max(count)} present)")
    if a.top > 1:
        print(f"  top {a.top} start indices (mean, max):", ", ".join(
            f"{r[3]} ({r[0]:.2f}, {r[1]})" for r in sorted(results, key=lambda r: (-r[0], r[3]))[: a.top]))


if __name__ == "__main__":
    main()
