#!/usr/bin/env python3
"""Every benchmark in one invocation, with its peers run in the same one.

Prints one table (markdown) of the figures the README's "Measured
performance" section reports: the step beside Eigen and KDL (rectify-bench),
its instruction counts (callgrind), the bare Bullet servo path
(rectify-bullet-bench) beside the in-process paper run (rectify-run), the
paper grid (rectify-experiment), and the processes over LCM (lockstep and
real time idle and under load, normal and real-time scheduling,
scripts/bench-multiprocess.sh); the peak resident set of each
program; and the machine it ran on. Speeds are measured, never asserted:
on a shared machine compare ratios from the same run, not absolute times.

  scripts/bench.sh [--build DIR] [--quick] [--realtime-s S] [--skip NAME,...] [--markdown FILE]
"""
import argparse
import json
import os
import platform
import re
import resource
import shutil
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PARTS = ("step", "callgrind", "bullet", "inprocess", "grid", "lcm")


def run(cmd, **kw):
    """Runs cmd (a script that starts others); returns (stdout+stderr text, wall seconds)."""
    t0 = time.monotonic()
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, **kw)
    out, _ = p.communicate()
    wall = time.monotonic() - t0
    if p.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} exited {p.returncode}:\n{out[-2000:]}")
    return out, wall


def peak_rss_mib(cmd, **kw):
    """Runs cmd with fork/exec and wait4: (output, wall s, peak RSS MiB of that process alone)."""
    with tempfile.TemporaryFile(mode="w+") as log:
        t0 = time.monotonic()
        pid = os.fork()
        if pid == 0:
            try:
                os.dup2(log.fileno(), 1)
                os.dup2(log.fileno(), 2)
                if kw.get("cwd"):
                    os.chdir(kw["cwd"])
                os.execvp(cmd[0], cmd)
            finally:
                os._exit(127)
        _, status, usage = os.wait4(pid, 0)
        wall = time.monotonic() - t0
        log.seek(0)
        out = log.read()
    code = os.waitstatus_to_exitcode(status)
    if code != 0:
        raise RuntimeError(f"{' '.join(cmd)} exited {code}:\n{out[-2000:]}")
    return out, wall, usage.ru_maxrss / 1024.0  # ru_maxrss is in KiB on Linux


def machine():
    cpu = "unknown CPU"
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    mem_gib = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 2**30
    load = os.getloadavg()
    return (f"{platform.node()}: {cpu}, {os.cpu_count()} CPUs, {mem_gib:.1f} GiB, "
            f"Linux {platform.release()}, load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} at start")


def number(pattern, text, what):
    m = re.search(pattern, text, re.M)
    if not m:
        raise RuntimeError(f"could not read {what} from:\n{text[-1500:]}")
    return float(m.group(1))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog="Parts: " + ", ".join(PARTS) + ". Exit 0, or 1 if a benchmark failed.")
    ap.add_argument("--build", default=os.environ.get("RECTIFY_BUILD_DIR", os.path.join(ROOT, "build")),
                    help="build tree (default: build/)")
    ap.add_argument("--quick", action="store_true",
                    help="shorter runs: 2000-call step timing, a 100 mm seam, a reduced grid, 10 s of real time")
    ap.add_argument("--realtime-s", type=float, default=None, help="seconds of real time over LCM (default 60, quick 10)")
    ap.add_argument("--skip", default="", help="comma-separated parts to leave out")
    ap.add_argument("--markdown", help="also write the table to this file")
    a = ap.parse_args()
    skip = {s for s in a.skip.split(",") if s}
    if skip - set(PARTS):
        ap.error(f"--skip: unknown part(s) {sorted(skip - set(PARTS))}; parts are {', '.join(PARTS)}")
    b = os.path.abspath(a.build)
    exe = {n: os.path.join(b, p) for n, p in {
        "bench": "apps/rectify-bench", "bullet": "sim/rectify-bullet-bench", "run": "apps/run/rectify-run",
        "experiment": "apps/experiment/rectify-experiment"}.items()}
    for n, p in exe.items():
        if not os.access(p, os.X_OK):
            sys.exit(f"bench: {p} not built (run ./test.sh or scripts/setup.sh, or give --build)")
    realtime_s = a.realtime_s if a.realtime_s is not None else (10.0 if a.quick else 60.0)

    rows = []  # (figure, value, peer or note, peak RSS)

    def part(name, fn):
        if name in skip:
            return
        print(f"[bench] {name} ...", file=sys.stderr, flush=True)
        try:
            fn()
        except Exception as e:  # one failing part must not hide the others
            rows.append((name, "FAILED", str(e).splitlines()[0][:100], ""))
            part.failed = True
    part.failed = False

    def step():
        out, _, rss = peak_rss_mib([exe["bench"], "-n", "2000" if a.quick else "200000"])
        cb = number(r"analytic Jacobian callback \(ns\)\s+(\d+)", out, "step median")
        given = number(r"Jacobian given \(memcpy callback\) \(ns\)\s+(\d+)", out, "given median")
        eigen = number(r"Eigen 6x6 DLS via LLT, J given \(ns\)\s+(\d+)", out, "Eigen median")
        jac = number(r"KDL ChainJntToJacSolver::JntToJac \(ns\)\s+(\d+)", out, "KDL JntToJac")
        wdls = number(r"KDL ChainIkSolverVel_wdls::CartToJnt \(ns\)\s+(\d+)", out, "KDL wdls")
        rows.append(("rectify_step, 6 joints, analytic Jacobian (median)", f"{cb:.0f} ns",
                     f"KDL JntToJac + wdls {jac + wdls:.0f} ns: {(jac + wdls) / cb:.1f}x", f"{rss:.1f}"))
        rows.append(("rectify_step, Jacobian given (median)", f"{given:.0f} ns",
                     f"Eigen LLT DLS, J given: {eigen:.0f} ns", ""))

    def callgrind():
        if not shutil.which("valgrind"):
            raise RuntimeError("valgrind not found (scripts/setup.sh installs it)")
        out, _ = run([os.path.join(ROOT, "scripts/bench-callgrind.sh"), b])
        for label, key in (("rectify_step instructions, analytic Jacobian", r"^rectify_step, 6 joints, analytic.*?(\d+) instr"),
                           ("  of which the analytic Jacobian callback", r"of which the analytic Jacobian callback\s+(\d+)"),
                           ("rectify_step instructions, Jacobian given", r"^rectify_step, 6 joints, Jacobian given.*?(\d+) instr"),
                           ("  of which rectify_dls_solve", r"of which rectify_dls_solve\s+(\d+)"),
                           ("rectify_step instructions, PREDICTIVE", r"^rectify_step, PREDICTIVE.*?(\d+) instr"),
                           ("rectify_submit_measurement instructions", r"^rectify_submit_measurement\s+(\d+)")):
            rows.append((label, f"{number(key, out, label):.0f}", "callgrind, per call", ""))
        if re.search(r"^in-process paper run", out, re.M):
            loop = number(r"^in-process paper run.*?(\d+) instructions/tick", out, "in-process per tick")
            servo = number(r"^bare Bullet servo path, per servo tick\s+(\d+)", out, "servo path per tick")
            rows.append(("in-process paper run (500 mm) instructions per servo tick", f"{loop:.0f}",
                         f"bare servo path {servo:.0f}: {100 * servo / loop:.0f} %", ""))

    bare = {}

    def bullet():
        out, _, rss = peak_rss_mib([exe["bullet"], "--", os.path.join(ROOT, "urdf/er10l_c10.urdf"), "tcp",
                                    "1" if a.quick else "2"])
        bare["servo"] = number(r"servo path.*real-time factor ([\d.]+)", out, "servo path RTF")
        bare["best"] = number(r"servo path.*\(best ([\d.]+)\)", out, "servo path best RTF")
        rows.append(("bare Bullet servo path, real-time factor", f"{bare['servo']:.1f}x (best {bare['best']:.1f}x)",
                     "the floor for the in-process run; median (best) of 7 batches", f"{rss:.1f}"))

    def inprocess():
        # Best of three, against the servo path's best batch: the least
        # disturbed figure of each (this machine's pace drifts from run to run).
        rtfs, rss = [], 0.0
        with tempfile.TemporaryDirectory() as d:
            summary = os.path.join(d, "s.json")
            cmd = [exe["run"], "-q", "--summary-json", summary] + (["--length-mm", "100"] if a.quick else [])
            for _ in range(3):
                _, _, r = peak_rss_mib(cmd)
                rss = max(rss, r)
                with open(summary) as f:
                    s = json.load(f)
                rtfs.append(s["simulated_s"] / s["wall_s"])
        rtf = max(rtfs)
        peer = f"{100 * rtf / bare['best']:.0f} % of the bare servo path's best" if "best" in bare else ""
        rows.append((f"in-process paper run ({'100' if a.quick else '500'} mm), real-time factor",
                     f"{rtf:.1f}x (best of {', '.join(f'{x:.1f}' for x in rtfs)})", peer, f"{rss:.1f}"))

    def grid():
        with tempfile.TemporaryDirectory() as d:
            cmd = [exe["experiment"], "-q", "--no-plots", "-o", d]
            if a.quick:
                cmd += ["--length-mm", "100", "--kps", "0", "--repeats", "1"]
            _, wall, rss = peak_rss_mib(cmd)
            with open(os.path.join(d, "runs.csv")) as f:
                n = sum(1 for _ in f) - 1
        rows.append((f"paper grid{' (reduced)' if a.quick else ''}: {n} runs, rectify-experiment", f"{wall:.1f} s",
                     f"{os.cpu_count()} cores", f"{rss:.1f}"))

    def lcm():
        with tempfile.TemporaryDirectory() as d:
            scenario = os.path.join(ROOT, "tests/mp/short.toml" if a.quick else "scenarios/paper.toml")
            run([os.path.join(ROOT, "scripts/bench-multiprocess.sh"), "--build", b, "--duration-s", f"{realtime_s:g}",
                 "--scenario", scenario, "--keep", d, "--repeats", "1" if a.quick else "3"])
            one = json.load(open(os.path.join(d, "c.json")))
            locks = {n: json.load(open(os.path.join(d, n + ".json"))) for n in ("b", "b_loop", "b_loop_cpu")}
            rtfs = {n: open(os.path.join(d, n + ".rtfs")).read().split() for n in ("b", "b_loop", "b_loop_cpu", "c")}
            rts = {n: json.load(open(os.path.join(d, n + ".json"))) for n in ("a", "a_rt", "a_load", "a_load_rt")}
            ctls = {}
            for n in rts:
                try:
                    with open(os.path.join(d, n + ".ctl.json")) as f:
                        ctls[n] = json.load(f)
                except OSError:
                    ctls[n] = None

            def rss(name):
                try:
                    with open(os.path.join(d, name + ".rss")) as f:
                        return float(f.read().split()[-1]) / 1024.0
                except (OSError, ValueError, IndexError):
                    return float("nan")
            rss_rt = {n: f"sim {rss(n + '.sim'):.1f}, controller {rss(n + '.ctl'):.1f}" for n in rts}
            steal = {}
            for n in rts:
                try:
                    with open(os.path.join(d, n + ".steal")) as f:
                        steal[n] = f"{10 * int(f.read()):d} ms"
                except (OSError, ValueError):
                    steal[n] = "?"
            rss_lock = {n: f"sim {rss(n + '.sim'):.1f}, controller {rss(n + '.ctl'):.1f}" for n in locks}
        one_rtf = one["simulated_s"] / one["wall_s"]
        for n, what in (("b", "over LCM"), ("b_loop", "--loop-socket"),
                        ("b_loop_cpu", "--loop-socket, --cpu 0 / 1, --no-robot-state")):
            r = locks[n]
            lock_rtf = r["simulated_s"] / r["wall_s"]
            rows.append((f"lockstep ({os.path.basename(scenario)}), {what}: real-time factor",
                         f"{lock_rtf:.1f}x (runs {', '.join(rtfs[n])})",
                         f"one process, same scenario: {one_rtf:.1f}x (runs {', '.join(rtfs['c'])}): "
                         f"{100 * lock_rtf / one_rtf:.0f} %", rss_lock[n]))
        for n, what in (("a", "idle, normal scheduling"), ("a_rt", "idle, --rt-priority 80 --lock-memory --cpu"),
                        ("a_load", "a busy process per CPU, normal scheduling"),
                        ("a_load_rt", "a busy process per CPU, --rt-priority 80 --lock-memory --cpu")):
            rt, ctl = rts[n], ctls[n]
            rows.append((f"real time over LCM, {rt['simulated_s']:.0f} s, {what}: missed servo deadlines",
                         f"{rt['missed_deadlines']} of {rt['ticks']}",
                         f"command timeouts {rt['command_timeouts']}; in effect: {rt['realtime']}", rss_rt[n]))
            rows.append(("  state-to-command latency p50 / p99 / max",
                         f"{rt['latency_p50_us']:.0f} / {rt['latency_p99_us']:.0f} / {rt['latency_max_us']:.0f} us",
                         f"tick start late p99 / max {rt['tick_lateness_p99_us']} / {rt['tick_lateness_max_us']} us;"
                         f" {rt['ticks_before_first_command']} tick(s) before the first command; hypervisor steal "
                         f"{steal[n]}",
                         ""))
            if ctl:
                rows.append(("  controller: answer after due p50 / p99 / max",
                             f"{ctl['p50_us']} / {ctl['p99_us']} / {ctl['max_us']} us",
                             f"deadline misses (over {ctl['budget_us']} us) {ctl['over_budget']} of {ctl['answers']}",
                             ""))

    t0 = time.monotonic()
    where = machine()
    for name, fn in (("step", step), ("callgrind", callgrind), ("bullet", bullet), ("inprocess", inprocess),
                     ("grid", grid), ("lcm", lcm)):
        part(name, fn)
    lines = [f"Machine: {where}", f"Build: {b}; {time.monotonic() - t0:.0f} s for the whole benchmark", "",
             "| figure | value | peer, same run | peak RSS MiB |", "| --- | --- | --- | --- |"]
    lines += [f"| {f} | {v} | {p} | {r} |" for f, v, p, r in rows]
    text = "\n".join(lines)
    print(text)
    if a.markdown:
        with open(a.markdown, "w") as f:
            f.write(text + "\n")
    return 1 if part.failed else 0


if __name__ == "__main__":
    sys.exit(main())
