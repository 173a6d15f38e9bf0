"""The ladder's points on more than one plate (table.md), read from the ladder's store:
python3 analyse.py > table.md

The store (../ladder/) holds, for some resolutions and impact parameters B, the same point on
the quick scene's plate (4 d x 2.5 d, folder n<N>) and on plates 1.5, 2.25 and 3 times wider
and thicker (n<N>-plate6x3.75, n<N>-plate9x5.625, n<N>-plate12x7.5). Replica k of every plate
has the same impact point (the default seed), so that two plates pair replica by replica. For
each point: the mean h/d over the settled replicas with its standard error, and E/E_coh, the
impact's kinetic energy over the plate's cohesive energy. For each pair of plates: the paired
difference (mean and standard error of replica k against replica k, both settled). For each plate: the local
slope d ln(h/d) / d ln B between the B it has, its error from the two standard errors (taken as
independent, as `crater ladder` does)."""
import csv
import glob
import json
import math
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
from replica_stats import mean_se as ms  # noqa: E402

base = os.path.dirname(os.path.abspath(__file__))
store = os.path.join(base, "..", "ladder")

PLATES = [("", "4×2.5", 1.0), ("-plate6x3.75", "6×3.75", 1.5), ("-plate9x5.625", "9×5.625", 2.25),
          ("-plate12x7.5", "12×7.5", 3.0)]


def fmt(m, se, k=3):
    if math.isnan(se):
        return f"{m:.{k}f}"
    return f"{m:.{k}f} ± {se:.{k}f}"


# The perfect lattice's cohesive energy per particle in units of E, from the ladder's own
# table (energy_over_cohesive = N_ball ½ m v² / (N_plate e_coh)).
with open(os.path.join(store, "ladder.csv")) as f:
    rows = list(csv.DictReader(f))
r0 = rows[0]
x0 = float(r0["x_B_over_kappa"])
e_coh = int(r0["ball_particles"]) * x0 / 2.0 / (int(r0["plate_particles"]) * float(r0["energy_over_cohesive"]))


NOMINAL_B = (3, 5, 10, 15, 25, 40, 60)


def load_all():
    """(requested, plate label, nominal B) -> the replicas' summaries, for every point folder."""
    out = {}
    for suffix, label, _ in PLATES:
        for d in sorted(glob.glob(os.path.join(store, "n[0-9][0-9][0-9][0-9]" + suffix, "runs", "*"))):
            n = int(os.path.basename(os.path.dirname(os.path.dirname(d)))[1:5])
            if not os.path.basename(os.path.dirname(os.path.dirname(d))) == f"n{n:04d}{suffix}":
                continue
            reps = []
            for q in sorted(glob.glob(os.path.join(d, "replicas", "*", "summary.json"))):
                r = json.load(open(q))
                r["_dir"] = os.path.relpath(os.path.dirname(q), store)
                reps.append(r)
            if reps:
                # The nominal B the ladder ran (the summary's, from the speed, differs in its
                # last digits).
                b = min(NOMINAL_B, key=lambda v: abs(math.log(reps[0]["b"] / v)))
                out[(n, label, b)] = reps
    return out


def point(reps):
    ok = [r for r in reps if r["settled"]]
    m, se = ms([r["h_over_d"] for r in ok])
    fm, fse = ms([r["front_over_d"] for r in ok])
    # The deepest point is reached while the crater forms, before any stop: every replica has it.
    xm, xse = ms([r["max_h_over_d"] for r in reps])
    r = reps[0]
    x = r["b"] / r["kappa"]
    f = r["ball_particles"] * x / 2.0 / (r["plate_particles"] * e_coh)
    wall = sum(q["wall_s"] for q in reps) / len(reps)
    return {"h": m, "se": se, "front": fm, "front_se": fse, "max": xm, "max_se": xse, "settled": len(ok), "n": len(reps), "f": f, "plate_particles": r["plate_particles"],
            "ball": r["ball_particles"], "wall": wall, "reps": reps}


def paired(a, b):
    ra = {tuple(r["impact_offset_a"]): r for r in a["reps"] if r["settled"]}
    d = [r["h_over_d"] - ra[tuple(r["impact_offset_a"])]["h_over_d"] for r in b["reps"]
         if r["settled"] and tuple(r["impact_offset_a"]) in ra]
    return ms(d) + (len(d),)


def slope(p, q, b1, b2, key="h"):
    """The local slope of h/d (key "h"), of front/d ("front") or of max h/d ("max")."""
    err = "se" if key == "h" else key + "_se"
    s = math.log(q[key] / p[key]) / math.log(b2 / b1)
    e = math.hypot(p[err] / p[key], q[err] / q[key]) / math.log(b2 / b1)
    return s, e


points = {k: point(v) for k, v in load_all().items()}


def on_several_plates():
    """The points whose (resolution, B) stands on more than one plate, by resolution, B, plate."""
    for (n, label, b), p in sorted(points.items(), key=lambda kv: (kv[0][0], kv[0][2], kv[1]["plate_particles"])):
        if sum(1 for (n2, _, b2) in points if n2 == n and b2 == b) >= 2:
            yield (n, label, b), p

B_SPEED = {b: None for (_, _, b) in points}

print(f"E/E_coh with e_coh = {e_coh:.3f} E per plate particle (the perfect lattice at the scene's cutoff).\n")
print("## The points\n")
print("| requested (ball) | B | plate (W×T d) | plate particles | h/d | max h/d | settled | E/E_coh | wall s/replica |")
print("|---|---:|---|---:|---|---|---:|---:|---:|")
for (n, label, b), p in on_several_plates():
    print(f"| {n} ({p['ball']}) | {b:g} | {label} | {p['plate_particles']} | {fmt(p['h'], p['se'])} | "
          f"{fmt(p['max'], p['max_se'])} | {p['settled']}/{p['n']} | {p['f']:.3f} | {p['wall']:.0f} |")

print("\n## Bigger plate against smaller, replica by replica\n")
print("h/d when the runs stopped, over the settled replicas, and beside it max h/d (the floor's deepest")
print("point over the run) over every replica.\n")
print("| requested (ball) | B | plates | bigger − smaller, paired | pairs | relative | combined SE apart "
      "| max h/d: relative | max h/d: combined SE apart |")
print("|---|---:|---|---|---:|---:|---:|---:|---:|")
for n in (100, 300, 1000):
    for b in sorted(B_SPEED):
        have = [(label, points[(n, label, b)]) for _, label, _ in PLATES if (n, label, b) in points]
        for i in range(len(have) - 1):
            (la, a), (lb, q) = have[i], have[i + 1]
            m, se, k = paired(a, q)
            comb = math.hypot(a["se"], q["se"])
            # One settled replica on a plate has no standard error, so no distance in SE.
            apart = "–" if math.isnan(comb) else f"{abs(q['h'] - a['h']) / comb:.1f}"
            print(f"| {n} ({a['ball']}) | {b:g} | {lb} against {la} | {fmt(m, se)} | {k} | "
                  f"{100 * (q['h'] / a['h'] - 1):+.1f}% | {apart} | "
                  f"{100 * (q['max'] / a['max'] - 1):+.1f}% | "
                  f"{abs(q['max'] - a['max']) / math.hypot(a['max_se'], q['max_se']):.1f} |")

print("\n## Local slopes on each plate\n")
print("The slope of h/d (the crater floor when the run stopped), and beside it that of front/d (the")
print("deepest projectile particle's depth below the surface, over d), over the same settled")
print("replicas, and of max h/d (the floor's deepest point over the run, reached at 40–170 µs where")
print("B ≥ 10, before the floor's late rise on the bigger plates, below) over every replica, as")
print("`crater ladder` gives it.\n")
print("| requested (ball) | plate (W×T d) | B | slope of h/d | slope of front/d | slope of max h/d | E/E_coh at the ends |")
print("|---|---|---|---|---|---|---|")
for n in (100, 300, 1000):
    for _, label, _ in PLATES:
        bs = sorted(b for (n2, l2, b) in points if n2 == n and l2 == label)
        for b1, b2 in zip(bs, bs[1:]):
            p, q = points[(n, label, b1)], points[(n, label, b2)]
            # The settled depth's and the front's slopes need two settled replicas at both
            # ends; max h/d's, two replicas of any kind.
            settled = p["settled"] >= 2 and q["settled"] >= 2
            if settled or (p["n"] >= 2 and q["n"] >= 2 and p["max"] > 0 and q["max"] > 0):
                cell = lambda key: fmt(*slope(p, q, b1, b2, key), 2) if settled else "(fewer than 2 settled)"
                xs, xe = slope(p, q, b1, b2, "max")
                print(f"| {n} ({p['ball']}) | {label} | {b1:g}–{b2:g} | {cell('h')} | {cell('front')} | "
                      f"{fmt(xs, xe, 2)} | "
                      f"{p['f']:.2f}–{q['f']:.2f} |")

# The floor over time. A replica's depth.csv holds h/d at every sample until its run stopped;
# here, for the points on more than one plate, the mean over the replicas still running at a
# given time (how many in brackets), and when the runs stopped. A plate that rings lifts and
# drops the floor long after the crater has formed, and the stop rule then stops each
# replica at some phase of that ringing.
TIMES = (40, 80, 120, 160, 240, 320, 480, 640)


def curve(p, key="h_over_d"):
    rows = []
    for r in p["reps"]:
        d = os.path.join(store, r["_dir"], "depth.csv")
        with open(d) as f:
            rows.append([(float(x["time_us"]), float(x[key])) for x in csv.DictReader(f)])
    return rows


def at(samples, t):
    """The sample nearest t, or None once the run had stopped before t."""
    if samples[-1][0] < t - 1.0:
        return None
    return min(samples, key=lambda s: abs(s[0] - t))[1]


print("\n## The floor over time\n")
print("Mean h/d over the replicas still running at each time (their count in brackets), and the")
print("range of the replicas' stop times. The settled replicas' final h/d is in the first table.\n")
print("| requested (ball) | B | plate (W×T d) | " + " | ".join(f"{t} µs" for t in TIMES) + " | stopped at µs |")
print("|---|---:|---|" + "---|" * len(TIMES) + "---|")
for (n, label, b), p in on_several_plates():
    rows = curve(p)
    cells = []
    for t in TIMES:
        v = [x for x in (at(s, t) for s in rows) if x is not None]
        cells.append(f"{sum(v) / len(v):.2f} ({len(v)})" if v else "")
    stops = [s[-1][0] for s in rows]
    print(f"| {n} ({p['ball']}) | {b:g} | {label} | " + " | ".join(cells) + f" | {min(stops):.0f}–{max(stops):.0f} |")
