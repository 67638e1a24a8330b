#!/usr/bin/env python3
"""Plots of a rectify-experiment output directory.

usage: plot_experiment.py OUT_DIR

Reads runs.csv, fig5_ticks.csv, fig5_uncorrected_ticks.csv and fig5_fit.csv
(SI units) and writes, in millimetres:
  fig5.png       Fig. 5 analogue: uncorrected deviation and corrected x_E
                 (measured and true) against path distance, and the start of
                 the corrected run against time with the fitted decay and
                 Theorem 1's exponential.
  rms_vs_ki.png  RMS of x_E against ki for each speed, one line per kp:
                 sim measured (solid), sim true (dashed), paper (open marks).
"""
import csv
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def read_ticks(path):
    data = np.genfromtxt(path, delimiter=",", names=True)
    if data.size == 0:
        raise SystemExit(f"{path}: no ticks")
    return data


def read_fit(path):
    with open(path, newline="") as f:
        return {row["key"]: float(row["value"]) for row in csv.DictReader(f)}


def read_runs(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def plot_fig5(out_dir):
    corrected = read_ticks(os.path.join(out_dir, "fig5_ticks.csv"))
    uncorrected = read_ticks(os.path.join(out_dir, "fig5_uncorrected_ticks.csv"))
    fit = read_fit(os.path.join(out_dir, "fig5_fit.csv"))

    def samples(d):
        m = (d["measured"] == 1) & (d["measured_valid"] == 1)
        return d[m]

    fig, (ax_all, ax_zoom, ax_start) = plt.subplots(3, 1, figsize=(10, 11))
    u = samples(uncorrected)
    c = samples(corrected)
    ax_all.plot(u["path_distance_m"] * 1e3, u["measured_y_m"] * 1e3, ".", ms=2, color="tab:red",
                label="uncorrected: measured deviation x_RC")
    ax_all.plot(c["path_distance_m"] * 1e3, c["measured_y_m"] * 1e3, ".", ms=2, color="tab:blue",
                label="corrected: measured x_E")
    ax_all.plot(corrected["path_distance_m"] * 1e3, corrected["true_y_m"] * 1e3, "-", lw=0.8, color="k",
                label="corrected: true error")
    ax_all.set_title("Fig. 5 analogue: D1 = %.2f mm, v = 5 mm/s, kp = 0, ki = 0.1" % (fit["d1_m"] * 1e3))
    ax_all.set_xlabel("path distance (mm)")
    ax_all.set_ylabel("lateral error (mm)")
    ax_all.grid(True, alpha=0.3)
    ax_all.legend(loc="lower left")

    ax_zoom.plot(c["path_distance_m"] * 1e3, c["measured_y_m"] * 1e3, ".-", ms=2, lw=0.3, color="tab:blue",
                 label="measured x_E (sensor)")
    ax_zoom.plot(corrected["path_distance_m"] * 1e3, corrected["true_y_m"] * 1e3, "-", lw=1.0, color="k",
                 label="true error")
    ax_zoom.axhline(0, color="grey", lw=0.5)
    ax_zoom.set_title("corrected run (the start-point decay is at 0 mm: the robot waits there during the lead-in)")
    ax_zoom.set_xlabel("path distance (mm)")
    ax_zoom.set_ylabel("x_E (mm)")
    ax_zoom.grid(True, alpha=0.3)
    ax_zoom.legend(loc="upper right")

    t0, window = fit["onset_s"], fit["window_s"]
    start = corrected[corrected["t_s"] <= t0 + 2.5 * window]
    cs = samples(start)
    ax_start.plot(start["t_s"], start["true_y_m"] * 1e3, "-", color="k", lw=1.2, label="true error")
    # A sample belongs to the error at its capture, one sensor latency before its delivery tick.
    if "measured_capture_utime" in cs.dtype.names:
        capture_s = cs["measured_capture_utime"] * 1e-6
    else:
        capture_s = cs["t_s"] - fit["sensor_latency_s"]
    ax_start.plot(capture_s, cs["measured_y_m"] * 1e3, "o", ms=3, color="tab:blue",
                  label="measured x_E (at its capture time)")
    tt = np.linspace(t0, t0 + 2.5 * window, 300)
    a, b, tau = fit["settled_m"], fit["amplitude_m"], fit["tau_fit_s"]
    ax_start.plot(tt, (a + b * np.exp(-(tt - t0) / tau)) * 1e3, "--", color="tab:orange",
                  label="tail after the dead time: tau = %.3f s" % tau)
    # Theorem 1 from t = 0, when rectification starts (r = 0 while the robot waits).
    tau_th, x0 = fit["tau_theorem_s"], corrected["true_y_m"][0]
    t_th = np.linspace(0.0, t0 + 2.5 * window, 300)
    ax_start.plot(t_th, x0 * np.exp(-t_th / tau_th) * 1e3, ":", color="tab:green", lw=2,
                  label="Theorem 1 from t = 0: tau = (1 + kp)/ki = %.3f s" % tau_th)
    efold = fit.get("efold_s", float("nan"))
    if np.isfinite(efold):
        ax_start.plot([efold], [x0 / np.e * 1e3], "s", color="tab:red", ms=6,
                      label="true error at 1/e of its start: %.3f s" % efold)
    ax_start.axvline(t0, color="grey", lw=0.5)
    ax_start.set_title("start of the corrected run")
    ax_start.set_xlabel("time (s)")
    ax_start.set_ylabel("x_E (mm)")
    ax_start.grid(True, alpha=0.3)
    ax_start.legend(loc="upper right")
    fig.tight_layout()
    fig.savefig(os.path.join(out_dir, "fig5.png"), dpi=110)
    plt.close(fig)


def plot_rms(out_dir):
    all_rows = read_runs(os.path.join(out_dir, "runs.csv"))
    rows = [r for r in all_rows if r["kind"] == "grid"]
    predictive = [r for r in all_rows if r["kind"] == "predictive"]
    speeds = sorted({float(r["speed_m_s"]) for r in rows})
    kps = sorted({float(r["kp"]) for r in rows})
    kis = sorted({float(r["ki_per_sample"]) for r in rows})
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]

    def cell_mean(v, kp, ki, key):
        vals = [float(r[key]) for r in rows
                if float(r["speed_m_s"]) == v and float(r["kp"]) == kp and float(r["ki_per_sample"]) == ki
                and r[key] != ""]
        return np.mean(vals) if vals else np.nan

    from matplotlib.lines import Line2D
    from matplotlib.ticker import FormatStrFormatter, NullFormatter

    fig, axes = plt.subplots(1, len(speeds), figsize=(6 * len(speeds), 4.8), squeeze=False)
    for ax, v in zip(axes[0], speeds):
        for j, kp in enumerate(kps):
            colour = colours[j % len(colours)]
            measured = [cell_mean(v, kp, ki, "rms_measured_mm") for ki in kis]
            true = [cell_mean(v, kp, ki, "rms_true_mm") for ki in kis]
            paper = [cell_mean(v, kp, ki, "paper_rms_mm") for ki in kis]
            ax.plot(kis, measured, "o-", color=colour)
            ax.plot(kis, true, "s--", color=colour, alpha=0.7)
            if not all(np.isnan(paper)):
                ax.plot(kis, paper, "D", mfc="none", ms=10, mew=1.5, color=colour)
        pred_true = [float(r["rms_true_mm"]) for r in predictive if float(r["speed_m_s"]) == v]
        if pred_true:
            ax.axhline(np.mean(pred_true), color="k", ls=":", lw=1.5)
        ax.set_title("RMS of x_E, v = %g mm/s" % (v * 1e3))
        ax.set_xlabel("ki per sensor sample")
        ax.set_ylabel("RMS (mm), log scale")
        ax.set_yscale("log")  # a diverging cell is orders of magnitude above the rest
        lo, hi = ax.get_ylim()
        ax.set_yticks([t for t in (0.01, 0.015, 0.02, 0.03, 0.05, 0.1, 0.2, 0.3, 0.5, 1, 2, 3, 5, 10, 20, 50)
                       if lo <= t <= hi])
        ax.yaxis.set_major_formatter(FormatStrFormatter("%g"))
        ax.yaxis.set_minor_formatter(NullFormatter())
        ax.set_xticks(kis)
        ax.grid(True, which="both", alpha=0.3)
        handles = [Line2D([], [], color=colours[j % len(colours)], lw=2, label="kp = %g" % kp)
                   for j, kp in enumerate(kps)]
        handles += [Line2D([], [], color="grey", marker="o", ls="-", label="sim, measured x_E"),
                    Line2D([], [], color="grey", marker="s", ls="--", label="sim, true error"),
                    Line2D([], [], color="grey", marker="D", mfc="none", ls="none", ms=9, label="paper (measured)")]
        if pred_true:
            handles.append(Line2D([], [], color="k", ls=":", lw=1.5,
                                  label="predictive mode, true error (%.4f mm)" % np.mean(pred_true)))
        ax.legend(handles=handles, fontsize=8)
    fig.tight_layout()
    fig.savefig(os.path.join(out_dir, "rms_vs_ki.png"), dpi=110)
    plt.close(fig)


def main(argv):
    if len(argv) != 2:
        print(__doc__, file=sys.stderr)
        return 2
    out_dir = argv[1]
    plot_fig5(out_dir)
    plot_rms(out_dir)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
