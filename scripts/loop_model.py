#!/usr/bin/env python3
"""The paper's seam-tracking loop as a scalar discrete model (docs/method.md section 5).

No robot, no kinematics: the lateral error only. At the 250 Hz servo rate the
tool follows the commanded correction through a first-order lag; every tenth
tick the sensor captures seam - tool, adds Gaussian noise, quantises, and
delivers it `latency` later; the controller integrates ki_per_sample x 25 Hz
over the sample interval and adds kp x the latest sample, held until the next
sample ("hold") or on the arrival tick only ("pulse"). The seam is the
paper's: 0 -> -8 mm over 500 mm, plus 0.03 mm waviness of 20 mm wavelength.

  loop_model.py                        the paper's grid at 120 ms / 40 ms, hold and pulse
  loop_model.py --latency-ms 100 --lag-ms 20 --proportional hold
  loop_model.py --check                the claims the README makes from this model (exit 1 if not)
  loop_model.py --scan                 every latency 60..160 ms x lag 0..80 ms (10 ms steps):
                                       which pairs degrade ki = 0.4 >= 2x at kp = 0 (both
                                       speeds) and keep a held kp = -0.2 at ki = 0.4 bounded

Cells are the mean of 3 seeds. "diverged" means |correction| passed 1 m.
"""
import argparse
import sys

import numpy as np

SERVO_HZ, SENSOR_HZ = 250, 25
TICKS_PER_SAMPLE = SERVO_HZ // SENSOR_HZ
L_M, D2_M = 0.5, -0.008
KPS = (-0.2, 0.0, 0.2)
KIS = (0.1, 0.2, 0.4)
SPEEDS = (0.005, 0.010)
PAPER_RMS = {  # (v mm/s, ki) -> RMS for kp = -0.2, 0, 0.2 (Tables 1-2)
    (5, 0.1): (0.0568, 0.0565, 0.0564), (5, 0.2): (0.0562, 0.0548, 0.0550), (5, 0.4): (0.1546, 0.1480, 0.1523),
    (10, 0.1): (0.0889, 0.0889, 0.0886), (10, 0.2): (0.0670, 0.0670, 0.0643), (10, 0.4): (0.1389, 0.1326, 0.1340),
}


def run_cells(speed, kps, kis, latency_s, lag_s, pulse, seeds=(1, 2, 3), noise=0.05e-3, quant=0.01e-3,
              waviness=0.03e-3, wavelength=0.02):
    """Measured RMS (mm) for every (kp, ki) at one speed, mean over seeds; NaN where diverged."""
    kp = np.repeat(np.asarray(kps, float)[:, None], len(kis), 1).ravel()
    ki = np.repeat(np.asarray(kis, float)[None, :], len(kps), 0).ravel() * SENSOR_HZ
    rms = np.zeros(kp.size)
    n_ticks = int(round(L_M / speed * SERVO_HZ))
    delay = int(round(latency_s * SERVO_HZ))
    a = np.exp(-1.0 / (SERVO_HZ * lag_s)) if lag_s > 0 else 0.0
    t = np.arange(n_ticks) / SERVO_HZ
    s = speed * t
    seam = D2_M * s / L_M + waviness * np.sin(2 * np.pi * s / wavelength)
    for seed in seeds:
        rng = np.random.default_rng(seed)
        tool = np.zeros(kp.size)
        integral = np.zeros(kp.size)
        x_last = np.zeros(kp.size)
        history = np.zeros((n_ticks, kp.size))
        sum_sq = np.zeros(kp.size)
        count = 0
        diverged = np.zeros(kp.size, bool)
        for k in range(n_ticks):
            history[k] = seam[k] - tool
            arrived = k % TICKS_PER_SAMPLE == 0 and k >= delay
            if arrived:
                x = history[k - delay] + noise * rng.standard_normal()  # the same noise in every cell
                x = np.round(x / quant) * quant
                integral += ki * x / SENSOR_HZ
                x_last = x
                sum_sq += x * x
                count += 1
            p = kp * x_last if (not pulse or arrived) else 0.0
            tool = a * tool + (1 - a) * (p + integral)
            diverged |= np.abs(tool) > 1.0
            tool = np.where(diverged, 0.0, tool)
        rms += np.where(diverged, np.nan, np.sqrt(sum_sq / max(count, 1)))
    return (rms / len(seeds) * 1e3).reshape(len(kps), len(kis))


def grid(latency_s, lag_s, pulse):
    return {v: run_cells(v, KPS, KIS, latency_s, lag_s, pulse) for v in SPEEDS}


def print_grid(latency_s, lag_s, pulse):
    print(f"latency {latency_s * 1e3:.0f} ms, lag {lag_s * 1e3:.0f} ms, kp term "
          f"{'pulse' if pulse else 'hold'}: measured RMS, model (paper), mm")
    g = grid(latency_s, lag_s, pulse)
    print("  v   ki     kp = -0.2          kp = 0            kp = 0.2")
    for v in SPEEDS:
        for j, ki in enumerate(KIS):
            paper = PAPER_RMS[(round(v * 1e3), ki)]
            cells = ["diverged         " if np.isnan(g[v][i, j]) else f"{g[v][i, j]:.4f} ({paper[i]:.4f})"
                     for i in range(len(KPS))]
            print(f"  {v * 1e3:<3.0f} {ki:<4} " + "  ".join(cells))
    print()


def scan():
    print("latency  lag   ki 0.4/0.2 at kp = 0 (5, 10 mm/s)   held kp = -0.2, ki = 0.4 (5, 10 mm/s)")
    both = []
    for latency_ms in range(60, 161, 10):
        for lag_ms in range(0, 81, 10):
            lat, lag = latency_ms * 1e-3, lag_ms * 1e-3
            ratios, neg = [], []
            for v in SPEEDS:
                zero = run_cells(v, (0.0,), (0.2, 0.4), lat, lag, False, seeds=(1,))[0]
                ratios.append(zero[1] / zero[0])
                neg.append(run_cells(v, (-0.2,), (0.4,), lat, lag, False, seeds=(1,))[0, 0])
            zero_04 = [run_cells(v, (0.0,), (0.4,), lat, lag, False, seeds=(1,))[0, 0] for v in SPEEDS]
            degrades = all(r >= 2.0 for r in ratios) and all(np.isfinite(z) and z < 0.5 for z in zero_04)
            bounded = all(np.isfinite(n) and n < 0.5 for n in neg)
            if degrades and bounded:
                both.append((latency_ms, lag_ms))
            print(f"{latency_ms:5d} {lag_ms:5d}   {ratios[0]:6.2f} {ratios[1]:6.2f}{'  >= 2x' if degrades else '       '}"
                  f"              {neg[0]:8.3f} {neg[1]:8.3f}{'  bounded' if bounded else ''}", flush=True)
    print(f"\npairs with both: {both if both else 'none'}")
    return 0


def check():
    """At 120 ms / 40 ms: held kp = -0.2 diverges at ki = 0.4; pulse is bounded there, degrades ki = 0.4
    >= 2x at kp = 0 and leaves kp (ki <= 0.2) under 10 %."""
    failures = []
    hold, pulse = grid(0.12, 0.04, False), grid(0.12, 0.04, True)
    for v in SPEEDS:
        name = f"v = {v * 1e3:.0f} mm/s"
        if not np.isnan(hold[v][0, 2]):
            failures.append(f"{name}: held kp = -0.2 at ki = 0.4 did not diverge ({hold[v][0, 2]:.4f} mm)")
        if not np.all(np.isfinite(pulse[v])) or np.nanmax(pulse[v]) > 0.5:
            failures.append(f"{name}: pulse grid not bounded: {pulse[v]}")
        if not pulse[v][1, 2] >= 2.0 * pulse[v][1, 1]:
            failures.append(f"{name}: ki = 0.4 only {pulse[v][1, 2] / pulse[v][1, 1]:.2f}x ki = 0.2 at kp = 0")
        change = np.abs(pulse[v][:, :2] / pulse[v][1, :2] - 1.0).max()
        if not change < 0.10:
            failures.append(f"{name}: pulse kp changes RMS by {change * 100:.1f} % at ki <= 0.2")
    for f in failures:
        print("FAIL: " + f)
    print("PASS" if not failures else f"{len(failures)} claim(s) fail")
    return 1 if failures else 0


def main(argv):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--latency-ms", type=float, default=120.0, help="capture-to-controller latency (default 120)")
    ap.add_argument("--lag-ms", type=float, default=40.0, help="first-order command lag (default 40)")
    ap.add_argument("--proportional", choices=("hold", "pulse"), help="one kp mode only (default: both)")
    ap.add_argument("--scan", action="store_true", help="scan latency x lag with a held kp term")
    ap.add_argument("--check", action="store_true", help="check the README's claims from this model")
    args = ap.parse_args(argv)
    if args.latency_ms < 0 or args.lag_ms < 0:
        ap.error(f"latency and lag must be >= 0 (got {args.latency_ms}, {args.lag_ms})")
    if args.scan:
        return scan()
    if args.check:
        return check()
    for mode in ([args.proportional] if args.proportional else ["hold", "pulse"]):
        print_grid(args.latency_ms * 1e-3, args.lag_ms * 1e-3, mode == "pulse")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
