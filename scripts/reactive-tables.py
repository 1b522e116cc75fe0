#!/usr/bin/env python3
"""The tables of docs/reactive-crowds.md from `drcc eval` JSON files.

Usage: scripts/reactive-tables.py DIR   (reads DIR/*/eval.json, one folder per `drcc eval --out`)

Prints three Markdown tables: CrowdNav episodes (success, collision, timeout, time to goal,
minimum distance, discomfort share, motion), recorded scenes replayed and data-seeded
(collision-free %, collision pairs, colliding runs split by whether every collision was with a
pedestrian visible for less than 0.4 s, minimum distance, positional cost, goal reached,
infeasible steps), and the forecasts of DRCC-MPC (paper model, ε = 0.05) against what the
pedestrians then did (RMSE, spread, 1-σ coverage at 2 s and 4 s).
"""
import json, glob, statistics as st, sys
root = sys.argv[1] if len(sys.argv) > 1 else 'out'
recs = []
for f in sorted(glob.glob(f'{root}/*/eval.json')):
    recs += json.load(open(f))['runs']
def short(m):
    m = m.replace('DRCC-MPC cv/', 'DRCC ').replace('/per-step', '')
    m = m.replace('Entropic-risk search (RSSAC-style, σ = 1)', 'Entropic (RSSAC-style) cv').replace(' cv', '') if 'Entropic' in m else m
    return m
def groups(pred):
    keys = []
    for r in recs:
        if pred(r):
            k = (r['method'], r['scene'], r['epsilon'])
            if k not in keys: keys.append(k)
    return keys
def sel(k):
    return [r for r in recs if (r['method'], r['scene'], r['epsilon']) == k and r['metrics'] is not None]
def ms(v, d=2):
    if not v: return 'n/a'
    return f"{st.mean(v):.{d}f}"
def eps(e): return '–' if e == 0 else str(e)
# CrowdNav table
print('| Scenario | Method | ε | episodes | success % | collision % | timeout % | time to goal (s) | min dist (m) | discomfort % | accel mean (m/s²) | heading change (rad/m) | path (m) |')
print('|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|')
cc = [k for k in groups(lambda r: r['scene'].startswith(('circle', 'square')))]
def mrank(m):
    order = ['cv/paper/per-step', 'cv/paper/per-step/spread', 'cv/tight', 'cv/exact', 'cv/gaussian', 'cv/mean-only', 'Entropic', 'BIC']
    for i, o in enumerate(order):
        if o in m and (o != 'cv/paper/per-step' or m.endswith('cv/paper/per-step')):
            return i
    return 99
cc.sort(key=lambda k: (k[1], mrank(k[0]), k[2]))
for k in cc:
    g = sel(k); n = len(g)
    if n == 0: continue
    e = [r['episode'] for r in g]
    succ = sum(x['reached_goal'] for x in e); col = sum(x['collided_at'] is not None for x in e); to = sum(x['timed_out'] for x in e)
    ttg = [x['time_to_goal'] for x in e if x['time_to_goal'] is not None]
    md = [r['metrics']['min_distance'] for r in g if r['metrics']['min_distance'] is not None]
    disc = sum(x['discomfort_s'] for x in e) / max(1e-9, sum(x['duration_s'] for x in e))
    mo = [r['motion'] for r in g]
    hc = [m['heading_change_per_m'] for m in mo if m['heading_change_per_m'] is not None]
    print(f"| {k[1]} | {short(k[0])} | {eps(k[2])} | {n} | {100*succ/n:.1f} | {100*col/n:.1f} | {100*to/n:.1f} | {ms(ttg)} | {ms(md,3)} | {100*disc:.2f} | {ms([m['accel_mean'] for m in mo])} | {ms(hc)} | {ms([m['path_length'] for m in mo])} |")
print()
# replay vs data-seeded
print('| Scene | Method | ε | crowd | runs | collision-free % | collision pairs | colliding runs (just appeared / rest) | min dist (m) | pos. cost | goal reached % (0.3 m) | infeasible steps % |')
print('|---|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|')
rk = groups(lambda r: not r['scene'].startswith(('circle', 'square')))
rk.sort(key=lambda k: (k[1].split('/')[0], mrank(k[0]), k[2], k[1]))
for k in rk:
    g = sel(k); n = len(g)
    if n == 0: continue
    free = sum(r['metrics']['success'] for r in g)
    pairs = sum(r['metrics']['collisions'] for r in g)
    coll = [r for r in g if r['collision_events']]
    just = sum(all(e['visible_for'] < 0.4 - 1e-9 for e in r['collision_events']) for r in coll)
    md = [r['metrics']['min_distance'] for r in g if r['metrics']['min_distance'] is not None]
    pc = [r['metrics']['positional_cost'] for r in g]
    gr = sum(r['motion']['goal_reached'] for r in g)
    inf = sum(r['infeasible_steps'] for r in g) / max(1, sum(len(r['comp_ms']) for r in g))
    crowd = (k[1].split('/', 1)[1].replace('/', ', ') if '/' in k[1] else 'replay')
    print(f"| {k[1].split('/')[0]} | {short(k[0])} | {eps(k[2])} | {crowd} | {n} | {100*free/n:.1f} | {pairs} | {len(coll)} ({just} / {len(coll)-just}) | {ms(md,3)} | {ms(pc,1)} | {100*gr/n:.1f} | {100*inf:.1f} |")
print()
print('| Scenario | crowd | forecasts | RMSE 2 s (m) | spread 2 s (m) | 1-σ coverage 2 s | RMSE 4 s (m) | spread 4 s (m) | 1-σ coverage 4 s |')
print('|---|---|---:|---:|---:|---:|---:|---:|---:|')
import math
fam = {}
for r in recs:
    if r['metrics'] is None or not r['method'].startswith('DRCC-MPC cv/paper/per-step') or r['method'] != 'DRCC-MPC cv/paper/per-step' or r['epsilon'] != 0.05: continue
    key = r['scene']
    t = r['forecast_check']['tracked']
    a = fam.setdefault(key, {'f': 0, 'n': [0]*10, 'e': [0.0]*10, 's': [0.0]*10, 'i': [0]*10})
    a['f'] += t['forecasts']
    for h in range(min(10, len(t['n']))):
        a['n'][h] += t['n'][h]; a['e'][h] += t['err2'][h]; a['s'][h] += t['spread2'][h]; a['i'][h] += t['inside1'][h]
for k in sorted(fam):
    a = fam[k]
    c = lambda h: (math.sqrt(a['e'][h]/a['n'][h]), math.sqrt(a['s'][h]/a['n'][h]), 100*a['i'][h]/a['n'][h]) if a['n'][h] else (float('nan'),)*3
    x, y = c(4), c(9)
    crowd = k.split('/', 1)[1].replace('/', ', ') if '/' in k else 'replay'
    print(f"| {k.split('/')[0]} | {crowd} | {a['f']} | {x[0]:.3f} | {x[1]:.3f} | {x[2]:.1f} % | {y[0]:.3f} | {y[1]:.3f} | {y[2]:.1f} % |")
