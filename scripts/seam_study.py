#!/usr/bin/env python3
"""The control laws side by side on the paper's cell physics, the seam-model
study: a sensor 35 mm ahead of the torch and one at the torch, the paper's
straight seam (its 8 mm drift), arcs of radius 2, 5 and 10 m taught as their
chords, an S-curve and a step seam, speeds 5 to 20 mm/s, latency 40 to 250 ms,
a plate that tilts along the seam (0 to 4 degrees, corrected in rx too) and a
seam that bends out of the plate plane (the travel angle ry from the model).

Every run is one rectify-run with the same seed for every law; the figures
are the true lateral error at the torch (every servo tick while moving: the
whole seam, its end included) and what the sensor measured; for the tilted
plate, the true roll error at the torch in degrees and the lateral RMS. PI runs at the
paper's best gains (kp 0, ki 0.2 per sample, pulse).

  scripts/seam_study.py [--build DIR] [--quick] [--jobs N] [--markdown FILE] [--json FILE]

--quick: 200 mm seams (the straight one keeps the paper's slope), for a look
in a minute. Prints one markdown table per study; --markdown also writes
them to a file, --json every run's summary.
"""
import argparse
import concurrent.futures
import csv
import math
import json
import os
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
LAWS = {"pi": ["--mode", "pi", "--kp", "0", "--ki", "0.2"], "predictive": ["--mode", "predictive"],
        "seam": ["--mode", "seam"], "seam 30 mm fit": ["--mode", "seam", "--seam-fit-length-mm", "30"]}


def studies(quick):
    length = 200 if quick else 500
    line = ["--length-mm", str(length), "--d1-mm", "0", "--d2-mm", str(-8.0 * length / 500.0)]
    arc_length = 300 if quick else 500
    out = []
    rows = []
    for look_ahead in (35, 0):
        for speed in (5, 10, 20):
            rows.append((f"straight, {look_ahead} mm ahead, {speed} mm/s",
                         line + ["--look-ahead-mm", str(look_ahead), "--speed-mm-s", str(speed)]))
    out.append(("The paper's straight seam (8 mm drift over 500 mm); with the sensor at the torch the seam model is "
                "extrapolated over the loop delay, where a 30 mm fit (--seam-fit-length-mm 30) averages more noise",
                rows, ("pi", "predictive", "seam", "seam 30 mm fit"), "lateral"))
    rows = []
    for radius in (2, 5, 10):
        for speed in (5, 10, 20):
            rows.append((f"arc R {radius} m, 35 mm ahead, {speed} mm/s",
                         ["--length-mm", str(arc_length), "--arc-radius-mm", str(radius * 1000), "--d1-mm", "0",
                          "--d2-mm", "0", "--look-ahead-mm", "35", "--speed-mm-s", str(speed)]))
    out.append(("Arcs taught as their chords", rows, ("pi", "predictive", "seam"), "lateral"))
    rows = []
    for name, what in (("s_curve", "S-curve (3 mm either side, 500 mm)"), ("step_seam", "1 mm step at 250 mm")):
        for speed in (10, 20):
            rows.append((f"{what}, 35 mm ahead, {speed} mm/s",
                         ["-s", os.path.join(ROOT, "scenarios", name + ".toml"), "--speed-mm-s", str(speed)]))
    out.append(("Other seams, taught as their chords (scenarios/s_curve.toml, scenarios/step_seam.toml)", rows,
                ("pi", "seam"), "lateral"))
    rows = []
    for latency in (40, 120, 250):
        rows.append((f"straight, 35 mm ahead, 10 mm/s, latency {latency} ms",
                     line + ["--look-ahead-mm", "35", "--speed-mm-s", "10", "--latency-ms", str(latency)]))
    out.append(("Latency (the sensor 35 mm ahead)", rows, ("pi", "seam"), "lateral"))
    rows = []
    tilted = ["-s", os.path.join(ROOT, "scenarios", "tilted_plate.toml"), "--length-mm", str(length),
              "--d2-mm", str(-8.0 * length / 500.0)]
    for look_ahead, speed in ((35, 5), (35, 10), (35, 20), (0, 10)):
        rows.append((f"tilt 0-4 deg, {look_ahead} mm ahead, {speed} mm/s",
                     tilted + ["--look-ahead-mm", str(look_ahead), "--speed-mm-s", str(speed)]))
    out.append(("A plate tilting along the seam, corrected in y, z and rx (scenarios/tilted_plate.toml): "
                "roll error at the torch, deg", rows, ("pi", "predictive", "seam"), "rx"))
    rows = []
    vertical = ["-s", os.path.join(ROOT, "scenarios", "vertical_arc.toml")]
    for speed in (10, 20):
        rows.append((f"vertical arc R 2 m, 35 mm ahead, {speed} mm/s", vertical + ["--speed-mm-s", str(speed)]))
    rows.append(("the same at 10 mm/s, seam model without the turn (--seam-direction-axes none)",
                 vertical + ["--speed-mm-s", "10", "--seam-direction-axes", "none"]))
    out.append(("A seam bending out of the plate plane, taught as its chord (scenarios/vertical_arc.toml): "
                "pitch error (ry) at the torch over the whole seam, deg", rows, ("pi", "seam"), "ry"))
    return out


# The pitch past the stretch a 35 mm look-ahead never saw (plus 10 mm), from the ticks.
PITCH_FROM_M = 0.045


def run_one(run_bin, args, law, workdir, ticks):
    stem = os.path.join(workdir, f"{abs(hash((tuple(args), law)))}")
    cmd = [run_bin, "-q", "--seed", "1", "--summary-json", stem + ".json"] + args + LAWS[law]
    if ticks:
        cmd += ["--csv", stem + ".csv"]
    p = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    if p.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} exited {p.returncode}:\n{p.stdout[-2000:]}")
    with open(stem + ".json") as f:
        summary = json.load(f)
    if ticks:
        with open(stem + ".csv") as f:
            pitch = [math.degrees(float(r["true_ry_rad"])) for r in csv.DictReader(f)
                     if r["moving"] == "1" and float(r["path_distance_m"]) >= PITCH_FROM_M]
        summary["rms_true_ry_past_deg"] = math.sqrt(sum(v * v for v in pitch) / len(pitch))
        summary["max_true_ry_past_deg"] = max(abs(v) for v in pitch)
    return summary


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--build", default=os.environ.get("RECTIFY_BUILD_DIR", os.path.join(ROOT, "build")),
                    help="the build tree (default build/ or $RECTIFY_BUILD_DIR)")
    ap.add_argument("--quick", action="store_true", help="200 mm seams (300 mm arcs)")
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="runs in parallel (default: cores)")
    ap.add_argument("--markdown", help="also write the tables to this file")
    ap.add_argument("--json", help="write every run's summary to this file")
    a = ap.parse_args()
    run_bin = os.path.join(a.build, "apps", "run", "rectify-run")
    if not os.access(run_bin, os.X_OK):
        sys.exit(f"seam_study: no {run_bin} (build first: scripts/setup.sh)")
    if a.jobs < 1:
        sys.exit(f"seam_study: --jobs must be >= 1 (got {a.jobs})")
    plan = studies(a.quick)
    jobs = [(title, label, args, law) for title, rows, laws, _ in plan for label, args in rows for law in laws]
    results = {}
    t0 = time.monotonic()
    with tempfile.TemporaryDirectory() as workdir, concurrent.futures.ThreadPoolExecutor(a.jobs) as pool:
        ry_rows = {label for _, rows, _, metric in plan if metric == "ry" for label, _ in rows}
        futures = {pool.submit(run_one, run_bin, args, law, workdir, label in ry_rows): (label, law)
                   for _, label, args, law in jobs}
        for n, fut in enumerate(concurrent.futures.as_completed(futures), 1):
            results[futures[fut]] = fut.result()
            print(f"\r  {n}/{len(jobs)} runs, {time.monotonic() - t0:.0f} s", end="", file=sys.stderr, flush=True)
    print(file=sys.stderr)
    text = [f"Seam-model study ({'quick: shorter seams' if a.quick else 'full length'}; seed 1; "
            f"true error at the torch, mm; {time.monotonic() - t0:.0f} s on {a.jobs} jobs)", ""]
    for title, rows, laws, metric in plan:
        text.append(f"**{title}**")
        text.append("")
        last = "seam measured RMS" if metric == "lateral" else "seam lateral true RMS, mm"
        past = [f"seam past {PITCH_FROM_M * 1e3:.0f} mm RMS / max"] if metric == "ry" else []
        head = "| case | " + " | ".join([f"{law} true RMS / max" for law in laws] + past) + f" | {last} |"
        text.append(head)
        text.append("|" + " --- |" * (len(laws) + len(past) + 2))
        for label, _ in rows:
            cells = []
            for law in laws:
                s = results[(label, law)]
                if metric == "lateral":
                    cells.append(f"{s['rms_true_mm']:.4f} / {s['max_true_mm']:.3f}")
                else:
                    cells.append(f"{s[f'rms_true_{metric}_deg']:.4f} / {s[f'max_true_{metric}_deg']:.3f}")
            seam = results[(label, "seam")]
            if metric == "ry":
                cells.append(f"{seam['rms_true_ry_past_deg']:.4f} / {seam['max_true_ry_past_deg']:.3f}")
            extra = seam["rms_measured_mm"] if metric == "lateral" else seam["rms_true_mm"]
            text.append(f"| {label} | " + " | ".join(cells) + f" | {extra:.4f} |")
        text.append("")
    print("\n".join(text))
    if a.markdown:
        with open(a.markdown, "w") as f:
            f.write("\n".join(text) + "\n")
    if a.json:
        with open(a.json, "w") as f:
            json.dump([{"case": k[0], "law": k[1], "summary": v} for k, v in sorted(results.items())], f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
