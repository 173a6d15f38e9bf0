"""The absorbing layer's part in the floor's late rise (no-layer.md): python3 no-layer.py > no-layer.md

The 300 rung (321 ball particles) at B = 40 on the 9 d x 5.625 d plate, replicas 0 and 1 of the
ladder's store (../ladder/n0300-plate9x5.625, with the absorbing layer, stopped by the settled
rule), against the same replicas (same impact points) run without the layer to 600 us
(no-layer-n0300-b40/, `crater run` with effects = ["temperature"], run.stop = "end_time";
the command is in ../README.md). If the floor's rise at 160-320 us came from waves the plate's
bottom sends back, a plate without the layer, which reflects them whole, should rise more."""
import csv
import glob
import json
import os

base = os.path.dirname(os.path.abspath(__file__))
WITH = os.path.join(base, "..", "ladder", "n0300-plate9x5.625", "runs", "copper-1692p590926639931", "replicas")
WITHOUT = os.path.join(base, "no-layer-n0300-b40", "replicas")
TIMES = [50, 100, 150, 200, 250, 300, 350, 400, 450, 500, 550, 600]


def read(folder):
    s = json.load(open(os.path.join(folder, "summary.json")))
    with open(os.path.join(folder, "depth.csv")) as fh:
        rows = [(float(r["time_us"]), float(r["h_over_d"])) for r in csv.DictReader(fh)]
    return s, rows


def at(rows, t):
    """The last sample at or before t (empty past the run's end)."""
    if rows[-1][0] < t:
        return ""
    v = ""
    for time, h in rows:
        if time > t:
            break
        v = f"{h:.3f}"
    return v


print("# The floor without the absorbing layer (321 ball particles, B = 40, 9 d × 5.625 d plate)\n")
print("Written by `python3 no-layer.py > no-layer.md`. h/d of the crater floor (the running median")
print("the stop rule reads) at fixed times; the final value and how the run stopped.\n")
print("| replica | layer | offset, a | final h/d | stopped | max h/d (at µs) | " + " | ".join(f"{t} µs" for t in TIMES) + " |")
print("|---|---|---|---:|---|---:|" + "---:|" * len(TIMES))
for k in sorted(os.listdir(WITHOUT)):
    for label, root in [("absorbing", WITH), ("none", WITHOUT)]:
        s, rows = read(os.path.join(root, k))
        off = ", ".join(f"{v:.3f}" for v in s["impact_offset_a"])
        stop = f"{s['stop_reason']} at {s['simulated_us']:.0f} µs"
        print(
            f"| {k} | {label} | ({off}) | {s['h_over_d']:.3f} | {stop} | {s['max_h_over_d']:.3f} ({s['max_depth_us']:.0f}) | "
            + " | ".join(at(rows, t) for t in TIMES)
            + " |"
        )
