"""The paper-resolution point against the ladder's lower rungs (table.md), read from the
ladder's store: python3 analyse.py > table.md

The 1e4 rung (folder n10000 of ../ladder/) runs one replica a point, at the unperturbed impact
point, so it has no standard error of its own. Beside it, for each B it has, this prints every
quick-plate rung's point at that B (mean ± SE over the settled replicas, and the replicas'
standard deviation, the scatter one run of that rung would carry), the deepest point (max h/d)
and when it was reached, the projectile front, when the floor's plateau began, the run's end,
its steps and its rate; then the floor's depth at fixed times (mean over each rung's replicas,
the last sample at or before each time)."""
import csv
import glob
import json
import math
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
from replica_stats import mean_se_sd as ms  # noqa: E402

base = os.path.dirname(os.path.abspath(__file__))
store = os.path.join(base, "..", "ladder")
RUNGS = ["n0100", "n0300", "n1000", "n3000", "n10000"]
TIMES = [25, 50, 75, 100, 150, 200, 250, 300]


def fmt(v, k=3):
    return "" if math.isnan(v) else f"{v:.{k}f}"


def runs(rung):
    """{B (rounded): [(summary, depth rows)]}: a set's replicas, or a one-replica point's run."""
    out = {}
    for point in sorted(glob.glob(os.path.join(store, rung, "runs", "*"))):
        reps = sorted(glob.glob(os.path.join(point, "replicas", "*", "summary.json")))
        files = reps if reps else glob.glob(os.path.join(point, "summary.json"))
        for f in files:
            s = json.load(open(f))
            with open(os.path.join(os.path.dirname(f), "depth.csv")) as fh:
                rows = [(float(r["time_us"]), float(r["h_over_d"])) for r in csv.DictReader(fh)]
            out.setdefault(round(s["b"], 1), []).append((s, rows))
    return out


def at(rows, t):
    """The last sample at or before t (nan past the run's end)."""
    if rows[-1][0] < t:
        return float("nan")
    v = float("nan")
    for time, h in rows:
        if time > t:
            break
        v = h
    return v


data = {r: runs(r) for r in RUNGS}
bs = sorted(data["n10000"])
print("# The paper's resolution against the lower rungs (quick plate, 4 d × 2.5 d)\n")
print("Written by `python3 analyse.py > table.md` from the ladder's store. h/d: mean ± SE over the")
print("settled replicas (one run, no SE, at 1e4); SD: the settled replicas' standard deviation, the")
print("scatter of one run at that rung. max h/d and front/d: mean over every replica.\n")
for b in bs:
    print(f"## B = {b}\n")
    print("| rung | ball particles | plate particles | settled/run | h/d | SD | max h/d | max at µs | front/d | plateau from µs | end µs | steps | wall s | particle-steps/s |")
    print("|---|---:|---:|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r in RUNGS:
        reps = data[r].get(b, [])
        if not reps:
            continue
        s0 = reps[0][0]
        settled = [s["h_over_d"] for s, _ in reps if s["settled"]]
        m, se, sd = ms(settled)
        mean = lambda key: sum(s[key] or 0.0 for s, _ in reps) / len(reps)
        plateau = [s["plateau_from_us"] for s, _ in reps if s.get("plateau_from_us")]
        h = fmt(m) if math.isnan(se) else f"{m:.3f} ± {se:.3f}"
        rate = mean("particle_steps_per_s")
        print(
            f"| {r} | {s0['ball_particles']} | {s0['plate_particles']} | {len(settled)}/{len(reps)} | {h} | {fmt(sd)} | "
            f"{mean('max_h_over_d'):.3f} | {mean('max_depth_us'):.0f} | {mean('front_over_d'):.3f} | "
            f"{fmt(sum(plateau) / len(plateau), 0) if plateau else ''} | {mean('simulated_us'):.0f} | {mean('steps'):.0f} | "
            f"{mean('wall_s'):.0f} | {rate:.3g} |"
        )
    print(f"\nThe floor (h/d) at fixed times, mean over each rung's replicas:\n")
    print("| rung | " + " | ".join(f"{t} µs" for t in TIMES) + " |")
    print("|---|" + "---:|" * len(TIMES))
    for r in RUNGS:
        reps = data[r].get(b, [])
        if reps:
            cells = []
            for t in TIMES:
                v = [at(rows, t) for _, rows in reps]
                v = [x for x in v if not math.isnan(x)]
                cells.append(fmt(sum(v) / len(v)) if v else "")
            print(f"| {r} | " + " | ".join(cells) + " |")
    print()
