"""The two-metal table (table.md) from the replica sets beside this file:
python3 analyse.py > table.md

Each set is `scenes/steel-into-aluminium.toml` (the quick resolution, a plate 4 d wide and
4.5 d thick) at 1500 m/s, 8 replicas with the same impact points (the default seed), so that
the sets pair replica by replica: steel into aluminium, aluminium into aluminium and aluminium
into steel. Means are over the settled replicas, with their standard errors; a ratio of two
sets is the mean of the paired ratios, with its standard error."""
import glob
import json
import math
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
from replica_stats import mean_se as ms  # noqa: E402

base = os.path.dirname(os.path.abspath(__file__))

# Real properties for the empirical law: density kg/m^3, Brinell hardness (the model's
# Vickers hardness of docs/model.md; HB ~ HV in this range), longitudinal sound speed km/s
# (handbook values for aluminium 1100 and mild steel).
REAL = {"aluminium": (2700.0, 26.0, 6.42), "steel": (7850.0, 167.0, 5.90)}


def load(d):
    return [json.load(open(r)) for r in sorted(glob.glob(f'{d}/replicas/*/summary.json'))]


def fmt(m, se, k=3):
    return f"{m:.{k}f} ± {se:.{k}f}"


sets = {}
for name, label in [("steel-al", "steel → aluminium"), ("al-al", "aluminium → aluminium"),
                    ("al-steel", "aluminium → steel")]:
    d = os.path.join(base, name)
    if os.path.isdir(d):
        sets[name] = (label, json.load(open(os.path.join(d, 'summary.json'))), load(d))

print("| set | B = ρ_p v²/H_t | B_t = ρ_t v²/H_t | h/d | max h/d | front/d | settled | wall, s |")
print("|---|---:|---:|---|---|---|---:|---:|")
for name, (label, top, reps) in sets.items():
    ok = [r for r in reps if r['settled']]
    bt = top.get('two_metals', {}).get('b_target', top['b'])
    h = ms([r['h_over_d'] for r in ok])
    mx = ms([r['max_h_over_d'] for r in ok])
    fr = ms([r['front_over_d'] for r in ok])
    print(f"| {label} | {top['b']:.2f} | {bt:.2f} | {fmt(*h)} | {fmt(*mx)} | {fmt(*fr)} | "
          f"{len(ok)}/{len(reps)} | {sum(r['wall_s'] for r in reps):.0f} |")


def paired(a, b):
    ra = {tuple(r['impact_offset_a']): r for r in sets[a][2] if r['settled']}
    rb = {tuple(r['impact_offset_a']): r for r in sets[b][2] if r['settled']}
    keys = sorted(set(ra) & set(rb))
    return ms([ra[k]['h_over_d'] / rb[k]['h_over_d'] for k in keys]), len(keys)


def cour_palais(p, t, alpha):
    """Cour-Palais's P/d ~ (rho_p/rho_t)^alpha HB_t^(-1/4) (v/c_t)^(2/3), at one v and d."""
    rp, _, _ = REAL[p]
    rt, hb, c = REAL[t]
    return (rp / rt) ** alpha * hb ** -0.25 * c ** (-2.0 / 3.0)


print()
print("| ratio of depths | model (paired) | Cour-Palais, (ρ_p/ρ_t)^(1/2) | (ρ_p/ρ_t)^(2/3) |")
print("|---|---|---:|---:|")
base_cp = {a: cour_palais("aluminium", "aluminium", a) for a in (0.5, 2 / 3)}
for a, p, t in [("steel-al", "steel", "aluminium"), ("al-steel", "aluminium", "steel")]:
    if a in sets and "al-al" in sets:
        (m, se), n = paired(a, "al-al")
        cp = [cour_palais(p, t, x) / base_cp[x] for x in (0.5, 2 / 3)]
        print(f"| {sets[a][0]} over aluminium → aluminium | {fmt(m, se)} ({n} pairs) | {cp[0]:.3f} | {cp[1]:.3f} |")

if "steel-al" in sets and "al-al" in sets:
    (m, se), n = paired("steel-al", "al-al")
    k = math.log(7850.0 / 2700.0)
    print()
    print(f"At one target (aluminium), the depth ratio gives the model's exponent of ρ_p/ρ_t: "
          f"α = ln(ratio) / ln(7850/2700) = {math.log(m) / k:.2f} ± {se / (m * k):.2f} "
          f"(Cour-Palais: 1/2; the range the literature gives: 1/2 to 2/3).")
