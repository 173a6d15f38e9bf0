"""The oblique-incidence table (table.md) from the replica sets beside this file:
python3 analyse.py > table.md

Each set is copper into copper at 1046 m/s on the quick scene's plate with the floor-map depth
probe, 8 replicas with the same impact points (seed 1), so that the sets pair replica by
replica. Means are over the settled replicas, with their standard errors."""
import glob
import json
import math
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
from replica_stats import mean_se as ms  # noqa: E402

base = os.path.dirname(os.path.abspath(__file__))


def last_row(path):
    lines = open(path).read().strip().split('\n')
    head = lines[0].split(',')
    return dict(zip(head, map(float, lines[-1].split(','))))


def load(d):
    S = []
    for r in sorted(glob.glob(f'{d}/replicas/*/summary.json')):
        s = json.load(open(r))
        s['_last'] = last_row(os.path.join(os.path.dirname(r), 'depth.csv'))
        S.append(s)
    return S


# aNN: the angle on the quick plate; aNN-wK: the same on a plate K diameters wide.
sets, wide = {}, {}
for d in glob.glob(f'{base}/a*/'):
    name = os.path.basename(d.rstrip('/'))
    S = load(d)
    if not S:
        continue
    if '-w' in name:
        a, w = name[1:].split('-w')
        wide[(int(a), float(w))] = S
    else:
        sets[int(name[1:])] = S
sets = dict(sorted(sets.items()))


def fmt(m):
    return f'{m[0]:.3f} ± {m[1]:.3f}'


print('| angle | replicas settled | h/d (map, deepest) | axial column h/d (raw, last sample) | map − axis (raw, paired) | deepest at x/d | length/d | width/d | length/width | ricochet mass | ricochet momentum | escaped | steps/replica | wall s/replica |')
print('|---:|---|---|---|---|---|---|---|---|---|---|---:|---:|---:|')
rows = [(f'{a}°', S) for a, S in sets.items()] + [(f'{a}°, {w:g} d plate', S) for (a, w), S in sorted(wide.items())]
for label, S in rows:
    st = [s for s in S if s['settled']]
    d_mm = st[0]['ball_diameter_mm']
    hd = ms([s['h_over_d'] for s in st])
    ax = ms([s['_last']['axis_depth_mm'] / d_mm for s in st])
    diff = ms([(s['_last']['depth_raw_mm'] - s['_last']['axis_depth_mm']) / d_mm for s in st])
    x = ms([s['deepest_at_d'][0] for s in st])
    ln = ms([s['crater_length_d'] for s in st])
    wd = ms([s['crater_width_d'] for s in st])
    ratio = ms([s['crater_length_d'] / s['crater_width_d'] for s in st])
    rm = ms([s['ricochet_mass_fraction'] for s in st])
    rp = ms([s['ricochet_momentum_fraction'] for s in st])
    esc = sum(s['escaped'] for s in S) / len(S)
    steps = sum(s['steps'] for s in S) / len(S)
    wall = sum(s['wall_s'] for s in S) / len(S)
    print(f'| {label} | {len(st)}/{len(S)} | {fmt(hd)} | {fmt(ax)} | {diff[0]:+.3f} ± {diff[1]:.3f} | {x[0]:+.3f} ± {x[1]:.3f} | {fmt(ln)} | {fmt(wd)} | {fmt(ratio)} | {fmt(rm)} | {fmt(rp)} | {esc:.0f} | {steps:.0f} | {wall:.0f} |')

print()
if 0 in sets:
    base_set = {s['impact_offset_a'][0]: s for s in sets[0] if s['settled']}
    print('Paired against 0° (same impact points), and the normal-component scalings h ∝ (v cos θ)^(2/3) and h ∝ v cos θ:')
    print()
    print('| angle | h(θ)/h(0°), paired | cos^(2/3) θ | cos θ | length(θ)/length(0°), paired | width(θ)/width(0°), paired |')
    print('|---:|---|---:|---:|---|---|')
    for angle, S in sets.items():
        if angle == 0:
            continue
        pairs = [(s, base_set[s['impact_offset_a'][0]]) for s in S if s['settled'] and s['impact_offset_a'][0] in base_set]
        if len(pairs) < 2:
            continue
        r = ms([a['h_over_d'] / b['h_over_d'] for a, b in pairs])
        rl = ms([a['crater_length_d'] / b['crater_length_d'] for a, b in pairs])
        rw = ms([a['crater_width_d'] / b['crater_width_d'] for a, b in pairs])
        c = math.cos(math.radians(angle))
        print(f'| {angle}° ({len(pairs)} pairs) | {fmt(r)} | {c ** (2 / 3):.3f} | {c:.3f} | {fmt(rl)} | {fmt(rw)} |')

for (angle, w), S in sorted(wide.items()):
    if angle not in sets:
        continue
    narrow = {s['impact_offset_a'][0]: s for s in sets[angle] if s['settled']}
    pairs = [(s, narrow[s['impact_offset_a'][0]]) for s in S if s['settled'] and s['impact_offset_a'][0] in narrow]
    if len(pairs) < 2:
        continue
    print()
    a = ms([p[0]['h_over_d'] for p in pairs])
    b = ms([p[1]['h_over_d'] for p in pairs])
    dd = ms([p[0]['h_over_d'] - p[1]['h_over_d'] for p in pairs])
    comb = math.hypot(a[1], b[1])
    print(f'Plate-size check at {angle}°: the {w:g} d plate gives h/d {fmt(a)} against the quick plate\'s {fmt(b)} over the same {len(pairs)} impact points: '
          f'{dd[0]:+.3f} ± {dd[1]:.3f} paired ({100 * dd[0] / b[0]:+.1f}%, {abs(a[0] - b[0]) / comb:.1f} combined SE); '
          + ', '.join(f"{k} {ms([p[0][k] - p[1][k] for p in pairs])[0]:+.3f} ± {ms([p[0][k] - p[1][k] for p in pairs])[1]:.3f}" for k in ['crater_length_d', 'crater_width_d', 'ricochet_mass_fraction']) + ' (paired differences).')
