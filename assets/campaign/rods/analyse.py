"""The rods' table (table.md) from the replica sets beside this file: python3 analyse.py > table.md"""
import json, glob, os, sys
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
from replica_stats import mean_se as ms  # noqa: E402
E_COH = 7.88  # E per particle of the perfect lattice at the default cutoff (docs/campaign.md)
base = os.path.dirname(os.path.abspath(__file__))
sets = {}
for name in ['sphere', 'rod-l1', 'rod-l3']:
    reps = sorted(glob.glob(f'{base}/{name}/replicas/*/summary.json'))
    if not reps: continue
    S = [json.load(open(r)) for r in reps]
    sets[name] = S
print('| projectile | particles (proj / plate) | E/E_coh | replicas settled | h/d | h/L | front/d | deepest h/d | steps/replica | wall s/replica |')
print('|---|---|---:|---|---|---|---|---|---:|---:|')
for name, S in sets.items():
    s0 = S[0]
    ld = s0.get('length_diameters', 1.0)
    kappa = s0['kappa']; B = s0['b']
    e = s0['ball_particles'] * B / (2*kappa) / (s0['plate_particles'] * E_COH)
    st = [s for s in S if s['settled']]
    hd = ms([s['h_over_d'] for s in st]); fr = ms([s['front_over_d'] for s in st]); mx = ms([s['max_h_over_d'] for s in st])
    hl = ms([s['h_over_d']/ld for s in st])
    steps = sum(s['steps'] for s in S)/len(S); wall = sum(s['wall_s'] for s in S)/len(S)
    label = 'sphere' if name == 'sphere' else f'cylinder L = {ld:g} d'
    print(f"| {label} | {s0['ball_particles']} / {s0['plate_particles']} | {e:.2f} | {len(st)}/{len(S)} | {hd[0]:.3f} ± {hd[1]:.3f} | {hl[0]:.3f} ± {hl[1]:.3f} | {fr[0]:.3f} ± {fr[1]:.3f} | {mx[0]:.3f} ± {mx[1]:.3f} | {steps:.0f} | {wall:.0f} |")
if 'sphere' in sets:
    sph = sets['sphere']
    for name in ['rod-l1', 'rod-l3']:
        if name not in sets: continue
        R = sets[name]; ld = R[0]['length_diameters']
        pairs = [(r['h_over_d'], s['h_over_d']) for r, s in zip(R, sph) if r['settled'] and s['settled'] and r['impact_offset_a'] == s['impact_offset_a']]
        if len(pairs) < 2: continue
        ratio = ms([a/b for a, b in pairs])
        m_r = ms([a for a,_ in pairs]); m_s = ms([b for _,b in pairs])
        print(f"{name}: paired ratio rod/sphere h/d {ratio[0]:.3f} ± {ratio[1]:.3f} over {len(pairs)} pairs; energy scaling (1.5 L/d)^(1/3) = {(1.5*ld)**(1/3):.3f}; mass/area scaling (L/d)x1.5 = {1.5*ld:.3f}")
