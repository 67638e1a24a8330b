#!/usr/bin/env python3
"""Checks of rectify-experiment on a reduced grid (CTest label `experiment`).

  check_experiment.py run    EXE OUT_DIR JOBS [--no-plots]   run the reduced grid into OUT_DIR
  check_experiment.py speed  OUT_DIR    RMS grows with speed at ki = 0.1
  check_experiment.py ki04   OUT_DIR    ki = 0.4 degrades >= 2x vs ki = 0.2 (kp = 0), bounded
  check_experiment.py ki04_stable OUT_DIR  ki = 0.4 bounded for every kp in {-0.2, 0, 0.2}
  check_experiment.py fig5   OUT_DIR    Fig. 5: true error at 1/e of its start within +-25 % of tau
  check_experiment.py hold   EXE OUT_DIR  with --proportional hold, ki = 0.4 and kp = -0.2 diverge
  check_experiment.py predictive OUT_DIR  the predictive runs' true RMS < 0.8 x the best PI cell's, per speed
  check_experiment.py kp     OUT_DIR    kp = +-0.2 changes RMS by < 10 % at ki = 0.2
  check_experiment.py files  OUT_DIR    runs.csv rows, tables.md, tick CSVs, PNGs
  check_experiment.py refuse EXE ARGS...  EXE exits with an error status and a message
  check_experiment.py jobs   EXE REF_DIR OUT_DIR   rerun with --jobs 1 into OUT_DIR:
                             identical numbers to REF_DIR (all but wall time)

The reduced grid: L = 150 mm (D2 scaled to keep the paper's deviation
slope), 1 repeat, v in {5, 10} mm/s, ki in {0.1, 0.2, 0.4}, kp in
{-0.2, 0, 0.2}: 18 cells + 3 extra runs, about 15 s of run time.
Tolerances (one repeat of a 150 mm seam, so looser than the paper's
3 x 500 mm where that matters):
  speed  RMS(10 mm/s) >= 1.10 x RMS(5 mm/s) at ki = 0.1, every kp
         (paper: 1.57x; the steady error r/ki doubles with v)
  ki04   at kp = 0, RMS(ki 0.4) / RMS(ki 0.2) >= 1.8 at both speeds
         (the issue asks 2x; the paper's own kp = 0 cells give 2.70x at
         5 mm/s and 1.98x at 10: 1.8 leaves 10 % for one short run and
         still fails a loop that does not degrade), and bounded: measured
         RMS < 0.25 mm and max |true error| < 0.8 mm (the paper's ki = 0.4
         cells: RMS <= 0.155 mm, max <= 0.56 mm; a slowly growing
         oscillation passes a looser bound on a 150 mm seam)
  ki04_stable  the same bound for the ki = 0.4 runs at every kp
         (the paper's kp = -0.2 and 0.2 cells are as calm as kp = 0; the
         scenario's kp "pulse" makes them so, see README)
  fig5   the Fig. 5 run's true error first reaches 1/e of its value at t = 0
         within +-25 % of Theorem 1's tau = (1 + kp)/ki = 0.4 s (measured
         +2..+12 % over seeds 1-5)
  hold   the counter-test: with kp held between samples (the library
         default), v = 5 mm/s, ki = 0.4, kp = -0.2 on a 150 mm seam ends with
         max |true error| > 1 mm (ki/(1 + kp) = 0.5 per sample is past the
         delayed loop's limit, 0.445); with pulse the same cell stays bounded
  kp     |RMS(kp) / RMS(kp = 0) - 1| < 0.10 for kp = +-0.2 at ki = 0.2
"""
import csv
import math
import os
import shutil
import subprocess
import sys

GRID_ARGS = ["--length-mm", "150", "--repeats", "1", "--seed", "1", "--speeds", "5,10",
             "--kis", "0.1,0.2,0.4", "--kps=-0.2,0,0.2"]
CELLS = 2 * 3 * 3
EXTRA_KINDS = ["grid_uncorrected", "fig5", "fig5_uncorrected", "predictive", "predictive"]
TIMING_COLUMNS = {"wall_s"}
MIN_PNG_BYTES = 20_000


def fail(msg):
    print("FAIL: " + msg)
    sys.exit(1)


def read_runs(out_dir):
    path = os.path.join(out_dir, "runs.csv")
    if not os.path.exists(path):
        fail(f"{path} missing")
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def grid_rms(rows):
    """(speed mm/s, kp, ki) -> measured RMS (mm) of the grid rows (1 repeat)."""
    table = {}
    for r in rows:
        if r["kind"] == "grid":
            key = (round(float(r["speed_m_s"]) * 1e3, 6), round(float(r["kp"]), 6),
                   round(float(r["ki_per_sample"]), 6))
            table[key] = float(r["rms_measured_mm"])
    return table


def need(table, key):
    if key not in table:
        fail(f"cell v = {key[0]} mm/s, kp = {key[1]}, ki = {key[2]} missing in runs.csv")
    return table[key]


def cmd_run(exe, out_dir, jobs, extra):
    shutil.rmtree(out_dir, ignore_errors=True)
    args = [exe, *GRID_ARGS, "--jobs", jobs, "--out", out_dir, *extra]
    print("running:", " ".join(args), flush=True)
    proc = subprocess.run(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    os.makedirs(out_dir, exist_ok=True)
    with open(os.path.join(out_dir, "stdout.txt"), "w") as f:
        f.write(proc.stdout)
    print(proc.stdout)
    print(proc.stderr, file=sys.stderr)
    if proc.returncode != 0:
        fail(f"rectify-experiment exited with {proc.returncode}")
    for needle in ["Table 1.", "Table 2.", "Table 3.", "Table 4.", "Table 1T.", "Table 4T.",
                   "Fig. 5 case", "Acceptance checks", "Beyond the paper", "runs (18 grid + 5 extra) in"]:
        if needle not in proc.stdout:
            fail(f"stdout lacks {needle!r}")
    if "runs  elapsed" not in proc.stderr or "ETA" not in proc.stderr:
        fail("no progress bar (runs done / total, elapsed, ETA) on stderr")


def cmd_speed(out_dir):
    t = grid_rms(read_runs(out_dir))
    for kp in (-0.2, 0.0, 0.2):
        slow, fast = need(t, (5.0, kp, 0.1)), need(t, (10.0, kp, 0.1))
        print(f"ki = 0.1, kp = {kp}: RMS {slow:.4f} mm at 5 mm/s, {fast:.4f} mm at 10 mm/s ({fast / slow:.2f}x)")
        if not fast >= 1.10 * slow:
            fail(f"RMS does not grow with speed at ki = 0.1, kp = {kp}: {slow:.4f} -> {fast:.4f} mm (need >= 1.10x)")
    print("PASS")


def ki04_rows(rows, kps):
    return [r for r in rows if r["kind"] == "grid" and float(r["ki_per_sample"]) == 0.4
            and round(float(r["kp"]), 6) in kps]


def check_bounded(rows):
    for r in rows:
        rms, max_true = float(r["rms_measured_mm"]), float(r["max_true_mm"])
        print(f"ki = 0.4, v = {float(r['speed_m_s']) * 1e3:g} mm/s, kp = {float(r['kp']):g}: RMS {rms:.4f} mm, "
              f"max |true| {max_true:.4f} mm")
        if not (math.isfinite(rms) and rms < 0.25 and max_true < 0.8):
            fail(f"ki = 0.4 run diverges (v = {float(r['speed_m_s']) * 1e3:g} mm/s, kp = {float(r['kp']):g}): "
                 f"RMS {rms:.4f} mm, max |true| {max_true:.4f} mm (bounds 0.25, 0.8 mm)")


def cmd_ki04(out_dir):
    rows = read_runs(out_dir)
    t = grid_rms(rows)
    for v in (5.0, 10.0):
        ratio = need(t, (v, 0.0, 0.4)) / need(t, (v, 0.0, 0.2))
        print(f"v = {v:g} mm/s, kp = 0: RMS(ki 0.4) / RMS(ki 0.2) = {ratio:.2f}")
        if not ratio >= 1.8:
            fail(f"ki = 0.4 does not degrade enough at v = {v:g} mm/s, kp = 0: {ratio:.2f}x < 1.8x")
    check_bounded(ki04_rows(rows, {0.0}))
    print("PASS")


def cmd_ki04_stable(out_dir):
    rows = ki04_rows(read_runs(out_dir), {-0.2, 0.0, 0.2})
    if len(rows) != 6:
        fail(f"{len(rows)} ki = 0.4 grid rows, expected 6")
    check_bounded(rows)
    print("PASS")


def read_key_values(path):
    if not os.path.exists(path):
        fail(f"{path} missing")
    with open(path, newline="") as f:
        return {r["key"]: float(r["value"]) for r in csv.DictReader(f)}


def cmd_fig5(out_dir):
    fit = read_key_values(os.path.join(out_dir, "fig5_fit.csv"))
    tau, efold = fit["tau_theorem_s"], fit["efold_s"]
    print(f"Fig. 5: true error at 1/e of its start after {efold:.3f} s; Theorem 1 tau {tau:.3f} s; "
          f"1/e^2 after {fit['efold2_s']:.3f} s; tail fit tau {fit['tau_fit_s']:.3f} s")
    if abs(tau - 0.4) > 1e-9:
        fail(f"Theorem 1 tau is {tau} s, expected (1 + 0)/(0.1 x 25 Hz) = 0.4 s")
    if not (math.isfinite(efold) and abs(efold / tau - 1.0) <= 0.25):
        fail(f"1/e time {efold:.3f} s is not within +-25 % of tau {tau:.3f} s")
    print("PASS")


def cmd_hold(exe, out_dir):
    results = {}
    for mode in ("hold", "pulse"):
        d = os.path.join(out_dir, mode)
        shutil.rmtree(d, ignore_errors=True)
        args = [exe, "--length-mm", "150", "--repeats", "1", "--seed", "1", "--speeds", "5", "--kis", "0.4",
                "--kps=-0.2", "--proportional", mode, "--no-plots", "-q", "--jobs", "2", "--out", d]
        print("running:", " ".join(args), flush=True)
        proc = subprocess.run(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        if proc.returncode != 0:
            print(proc.stdout, proc.stderr)
            fail(f"rectify-experiment exited with {proc.returncode}")
        if f"kp term: {mode}" not in proc.stdout:
            fail(f"the header does not say 'kp term: {mode}'")
        row = [r for r in read_runs(d) if r["kind"] == "grid"][0]
        results[mode] = float(row["max_true_mm"])
        print(f"{mode}: max |true error| {results[mode]:.3f} mm")
    if not results["hold"] > 1.0:
        fail(f"held kp = -0.2 at ki = 0.4 stayed bounded ({results['hold']:.3f} mm): the README's explanation "
             "of why the scenario uses pulse no longer holds")
    if not results["pulse"] < 0.8:
        fail(f"pulse kp = -0.2 at ki = 0.4 is not bounded ({results['pulse']:.3f} mm)")
    print("PASS")


def cmd_predictive(out_dir):
    rows = read_runs(out_dir)
    for v in (0.005, 0.010):
        pi = [float(r["rms_true_mm"]) for r in rows if r["kind"] == "grid" and float(r["speed_m_s"]) == v]
        pred = [float(r["rms_true_mm"]) for r in rows if r["kind"] == "predictive" and float(r["speed_m_s"]) == v]
        if not pi or not pred:
            fail(f"no grid or predictive rows at v = {v * 1e3:g} mm/s")
        ratio = (sum(pred) / len(pred)) / min(pi)
        print(f"v = {v * 1e3:g} mm/s: predictive true RMS {sum(pred) / len(pred):.4f} mm, best PI cell "
              f"{min(pi):.4f} mm ({ratio:.2f}x)")
        if not ratio < 0.8:
            fail(f"the predictive mode is not clearly better at v = {v * 1e3:g} mm/s: {ratio:.2f}x (need < 0.8)")
    print("PASS")


def cmd_kp(out_dir):
    t = grid_rms(read_runs(out_dir))
    for v in (5.0, 10.0):
        zero = need(t, (v, 0.0, 0.2))
        for kp in (-0.2, 0.2):
            change = need(t, (v, kp, 0.2)) / zero - 1.0
            print(f"v = {v} mm/s, ki = 0.2, kp = {kp}: RMS change {change * 100:+.1f} % vs kp = 0")
            if not abs(change) < 0.10:
                fail(f"kp = {kp} changes the RMS by {change * 100:+.1f} % at v = {v} mm/s, ki = 0.2 (limit 10 %)")
    print("PASS")


def check_png(path):
    if not os.path.exists(path):
        fail(f"{path} missing")
    size = os.path.getsize(path)
    with open(path, "rb") as f:
        signature = f.read(8)
    if signature != b"\x89PNG\r\n\x1a\n":
        fail(f"{path} is not a PNG (signature {signature!r})")
    if size < MIN_PNG_BYTES:
        fail(f"{path} is only {size} bytes (< {MIN_PNG_BYTES}): an empty plot?")
    print(f"{os.path.basename(path)}: PNG, {size} bytes")


def cmd_files(out_dir):
    rows = read_runs(out_dir)
    kinds = [r["kind"] for r in rows]
    if kinds.count("grid") != CELLS:
        fail(f"runs.csv has {kinds.count('grid')} grid rows, expected {CELLS}")
    if sorted(k for k in kinds if k != "grid") != sorted(EXTRA_KINDS):
        fail(f"runs.csv extra rows are {[k for k in kinds if k != 'grid']}, expected {EXTRA_KINDS}")
    cells = {(r["speed_m_s"], r["kp"], r["ki_per_sample"]) for r in rows if r["kind"] == "grid"}
    if len(cells) != CELLS:
        fail(f"runs.csv has {len(cells)} distinct grid cells, expected {CELLS}")
    for r in rows:
        if r["seed"] != "1":
            fail(f"run {r['kind']} has seed {r['seed']}, expected the base seed 1 (1 repeat)")
        for key in ("rms_measured_mm", "max_measured_mm", "rms_true_mm", "max_true_mm", "simulated_s"):
            if not math.isfinite(float(r[key])) or float(r[key]) <= 0:
                fail(f"run {r['kind']}: {key} = {r[key]}")
        if int(r["samples_measured"]) < 100:
            fail(f"run {r['kind']}: only {r['samples_measured']} samples")
        if r["kind"] == "grid" and (r["paper_rms_mm"] == "" or r["paper_max_mm"] == ""):
            fail("grid row without the paper's values")
    print(f"runs.csv: {len(rows)} rows")

    with open(os.path.join(out_dir, "tables.md")) as f:
        md = f.read()
    for needle in ["Table 1.", "Table 2.", "Table 3.", "Table 4.", "Table 1T.", "Table 4T.", "| ki \\ kp |",
                   "Acceptance checks", "Fig. 5"]:
        if needle not in md:
            fail(f"tables.md lacks {needle!r}")

    for name in ("fig5_ticks.csv", "fig5_uncorrected_ticks.csv"):
        with open(os.path.join(out_dir, name)) as f:
            lines = sum(1 for _ in f)
        # 150 mm at 5 mm/s + 1 s of lead-in/out at 250 Hz
        if lines < 0.9 * 31 * 250:
            fail(f"{name} has {lines} lines")
        print(f"{name}: {lines} lines")

    check_png(os.path.join(out_dir, "fig5.png"))
    check_png(os.path.join(out_dir, "rms_vs_ki.png"))

    with open(os.path.join(out_dir, "stdout.txt")) as f:
        out = f.read()
    verdicts = sum(out.count(v) for v in ("[PASS]", "[FAIL]", "[ n/a]"))
    if verdicts != 9:
        fail(f"the check list has {verdicts} verdicts, expected 9")
    print("PASS")


def cmd_same(dir_a, dir_b):
    a, b = read_runs(dir_a), read_runs(dir_b)
    if len(a) != len(b):
        fail(f"{len(a)} vs {len(b)} rows")
    for i, (ra, rb) in enumerate(zip(a, b)):
        for key in ra:
            if key not in TIMING_COLUMNS and ra[key] != rb[key]:
                fail(f"row {i} ({ra['kind']}, cell {ra['cell']}): {key} = {ra[key]} vs {rb[key]}")
    for name in ("fig5_ticks.csv", "fig5_uncorrected_ticks.csv"):
        with open(os.path.join(dir_a, name), "rb") as fa, open(os.path.join(dir_b, name), "rb") as fb:
            if fa.read() != fb.read():
                fail(f"{name} differs")
    print(f"{len(a)} runs and the Fig. 5 ticks identical")
    print("PASS")


def cmd_refuse(exe, args):
    proc = subprocess.run([exe, *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, timeout=60)
    print(proc.stdout, proc.stderr)
    if proc.returncode <= 0:
        fail(f"{args} gave exit status {proc.returncode}: expected an error status (> 0, not a signal)")
    if not proc.stderr.strip() and "rror" not in proc.stdout:
        fail(f"{args}: no error message")
    if "Acceptance checks" in proc.stdout:
        fail(f"{args}: the grid ran")
    print("PASS")


def main(argv):
    if len(argv) >= 5 and argv[1] == "run":
        cmd_run(argv[2], argv[3], argv[4], argv[5:])
    elif len(argv) == 3 and argv[1] in ("speed", "ki04", "ki04_stable", "kp", "files", "fig5", "predictive"):
        {"speed": cmd_speed, "ki04": cmd_ki04, "ki04_stable": cmd_ki04_stable, "kp": cmd_kp,
         "files": cmd_files, "fig5": cmd_fig5, "predictive": cmd_predictive}[argv[1]](argv[2])
    elif len(argv) == 4 and argv[1] == "hold":
        cmd_hold(argv[2], argv[3])
    elif len(argv) >= 3 and argv[1] == "refuse":
        cmd_refuse(argv[2], argv[3:])
    elif len(argv) == 5 and argv[1] == "jobs":
        cmd_run(argv[2], argv[4], "1", ["--no-plots"])
        cmd_same(argv[3], argv[4])
    else:
        print(__doc__, file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
