"""The crater floor's late rise on the bigger plates, timed (swing.md), from the ladder's store:
python3 swing.py > swing.md

For every point the store holds on more than one plate (../ladder/n<N>, n<N>-plate6x3.75,
n<N>-plate9x5.625, n<N>-plate12x7.5), each replica's depth.csv gives the floor's depth h/d
against time. Per replica: the deepest point (max h/d and its time t_max), the shallowest point after it (h_min at
t_min, the top of the floor's rise, which is the run's end where the floor only springs back
and settles) and the depth where the run ended (h_end at t_end), and how far the floor came
back down from its rise (h_end − h_min). Per
point: the mean ± standard error over the replicas (all of them, settled or not: this is the
floor's motion, not a depth). The round trip of a longitudinal wave through the plate's
thickness, 2T/c_l, is set beside t_min, with c_l = 431 m/s, the model's longitudinal sound
speed that `crater` states for the quick scene."""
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
C_L = 431.0  # m/s
PLATES = [("", 2.5, "4×2.5"), ("-plate6x3.75", 3.75, "6×3.75"), ("-plate9x5.625", 5.625, "9×5.625"),
          ("-plate12x7.5", 7.5, "12×7.5")]


def fmt(v, k=2):
    m, se = v
    return f"{m:.{k}f}" if math.isnan(se) else f"{m:.{k}f} ± {se:.{k}f}"


def replica(folder):
    with open(os.path.join(folder, "depth.csv")) as f:
        rows = [(float(r["time_us"]), float(r["h_over_d"])) for r in csv.DictReader(f)]
    with open(os.path.join(folder, "summary.json")) as f:
        s = json.load(f)
    i_max = max(range(len(rows)), key=lambda i: rows[i][1])
    after = rows[i_max:]
    t_min, h_min = min(after, key=lambda r: r[1])
    return {
        "t_max": rows[i_max][0], "h_max": rows[i_max][1], "t_min": t_min, "h_min": h_min,
        "t_end": rows[-1][0], "h_end": rows[-1][1], "d_mm": s["ball_diameter_mm"],
        "ball": s["ball_particles"], "b": s["b"],
    }


points = {}
for suffix, t_d, label in PLATES:
    for d in sorted(glob.glob(os.path.join(store, "n[0-9][0-9][0-9][0-9]" + suffix, "runs", "*", "replicas"))):
        job = os.path.basename(os.path.dirname(os.path.dirname(os.path.dirname(d))))
        if job != job[:5] + suffix:
            continue
        reps = [replica(r) for r in sorted(glob.glob(os.path.join(d, "[0-9][0-9]"))) if os.path.isfile(os.path.join(r, "summary.json"))]
        if reps:
            points[(int(job[1:5]), round(reps[0]["b"]), label)] = (t_d, reps)

# Only the points on two plates or more.
keys = sorted(points, key=lambda k: (k[0], k[1], [p[2] for p in PLATES].index(k[2])))
multi = {(n, b) for (n, b, _) in keys if sum(1 for k in keys if k[:2] == (n, b)) > 1}
print("# The crater floor's late rise, plate by plate\n")
print(__doc__.split("\n\n", 1)[1].replace("\n", " ").strip() + "\n")
print("| requested (ball) | B | plate (W×T d) | replicas | 2T/c_l µs | t_max µs | max h/d | t_min µs (top of the rise) | h_min | rise max − min | t_min / (2T/c_l) | t_end µs | h_end | back down h_end − h_min |")
print("|---|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
for k in keys:
    if k[:2] not in multi:
        continue
    t_d, reps = points[k]
    rt = 2 * t_d * reps[0]["d_mm"] * 1e-3 / C_L * 1e6
    col = lambda key: ms([r[key] for r in reps])
    rise = ms([r["h_max"] - r["h_min"] for r in reps])
    ratio = ms([r["t_min"] / rt for r in reps])
    back = ms([r["h_end"] - r["h_min"] for r in reps])
    print(f"| {k[0]} ({reps[0]['ball']}) | {k[1]} | {k[2]} | {len(reps)} | {rt:.0f} | {fmt(col('t_max'), 0)} | {fmt(col('h_max'))} | "
          f"{fmt(col('t_min'), 0)} | {fmt(col('h_min'))} | {fmt(rise)} | {fmt(ratio)} | {fmt(col('t_end'), 0)} | {fmt(col('h_end'))} | {fmt(back)} |")
