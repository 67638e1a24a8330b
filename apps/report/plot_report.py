"""Plot of one run's ticks CSV (rectify-run --csv, rectify-report): lateral
x_E measured and true, and the correction, against path distance, in mm."""
import argparse
import csv

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("csv")
    ap.add_argument("png")
    ap.add_argument("--no-truth", action="store_true", help="the log has no ground truth")
    ap.add_argument("--title", default="")
    a = ap.parse_args()
    s, t_true, meas_s, meas, corr = [], [], [], [], []
    with open(a.csv, newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        raise SystemExit(f"{a.csv}: no ticks")
    # A log cut short (or a robot that never moved) still gets a plot: of every tick, against time.
    moving = [r for r in rows if r["moving"] == "1"]
    by_time = a.no_truth or not moving
    for row in moving or rows:
        d = float(row["t_s"]) if by_time else float(row["path_distance_m"]) * 1e3
        s.append(d)
        t_true.append(float(row["true_y_m"]) * 1e3)
        corr.append(float(row["correction_y_m"]) * 1e3)
        if row["measured"] == "1" and row["measured_valid"] == "1":
            meas_s.append(d)
            meas.append(float(row["measured_y_m"]) * 1e3)
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    ax1.plot(meas_s, meas, ".", ms=2, color="tab:blue", label="measured x_E (sensor)")
    if not a.no_truth:
        ax1.plot(s, t_true, "-", lw=1, color="tab:red", label="true error (simulation)")
    ax1.axhline(0, color="k", lw=0.5)
    ax1.set_ylabel("lateral x_E (mm)")
    ax1.legend(loc="upper right")
    ax1.set_title((a.title or "rectify run: lateral error") + ("" if moving else " (the program never moves)"))
    ax2.plot(s, corr, "-", color="tab:green", label="task correction c_y")
    ax2.set_ylabel("correction (mm)")
    ax2.set_xlabel("time (s)" if by_time else "path distance (mm)")
    ax2.legend(loc="upper right")
    fig.tight_layout()
    fig.savefig(a.png, dpi=110)


if __name__ == "__main__":
    main()
