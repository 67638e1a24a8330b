"""rectify-report's command line on logs written here (no network): exit 0
with the summary and the refused events counted on a log holding malformed
messages, a damaged header and a truncated tail; 2 for usage errors, a
missing file, a file that is no LCM log, a log without joint states and an
output path that cannot be written (found before reading the log); 1 when
plotting fails, and a log in which the program never moves is still plotted.

    report_cli.py <rectify-report> <workdir>      (PYTHONPATH: the build's python/)
"""
import json
import os
import shutil
import struct
import subprocess
import sys

import rectify

SYNC = 0xEDA1DA01
failures = []


def check(ok, what):
    if not ok:
        failures.append(what)
        print("FAIL " + what, file=sys.stderr)


def event(num, channel, data, datalen=None):
    ch = channel.encode()
    n = len(data) if datalen is None else datalen
    return struct.pack(">IqqII", SYNC, num, 1700000000000000 + num, len(ch), n & 0xFFFFFFFF) + ch + data


def run_events(ticks, robot_state=False):
    """A simulated run's messages; robot_state: the robot's ticks on ROBOT_STATE (bridge mode), not JOINT_STATE."""
    out = []
    for t in range(ticks):
        utime = 1000000 + 4000 * t
        if t % 5 == 0:
            s = rectify.seam_offset_t()
            s.utime, s.seq, s.valid_mask, s.sensor_id = utime - 120000, t // 5, 6, "sim-laser0"
            s.offset = [0.0, 0.0001 * (t % 3), 0.0, 0.0, 0.0, 0.0]
            out.append(("RECTIFY_SEAM_OFFSET", s.encode()))
        programmed = [0.0 if t < 2 else 0.01 * t] * 6
        if robot_state:
            rs = rectify.robot_state_t()
            rs.utime, rs.tick, rs.n, rs.seq = utime, t, 6, t
            rs.measured, rs.programmed = [0.1 * t] * 6, programmed
            out.append(("RECTIFY_ROBOT_STATE", rs.encode()))
        else:
            js = rectify.joint_state_t()
            js.utime, js.tick, js.n, js.seq = utime, t, 6, t
            js.names = ["joint_%d" % (j + 1) for j in range(6)]
            js.position, js.velocity = [0.1 * t] * 6, [0.0] * 6
            out.append(("RECTIFY_JOINT_STATE", js.encode()))
        jc = rectify.joint_command_t()
        jc.utime, jc.tick, jc.n, jc.seq = utime, t, 6, t
        jc.programmed = programmed
        jc.commanded, jc.correction = list(jc.programmed), [0.0] * 6
        out.append(("RECTIFY_JOINT_COMMAND", jc.encode()))
        tr = rectify.sim_truth_t()
        tr.utime, tr.tick, tr.path_distance = utime, t, 0.001 * t
        tr.true_error = [0.0, 0.0002, 0.0, 0.0, 0.0, 0.0]
        out.append(("RECTIFY_SIM_TRUTH", tr.encode()))
        st = rectify.rectify_status_t()
        st.utime, st.tick = utime, t
        out.append(("RECTIFY_STATUS", st.encode()))
    return out


def write_log(path, events):
    with open(path, "wb") as f:
        for i, (ch, data) in enumerate(events):
            f.write(data if ch is None else event(i, ch, data))


def report(exe, *args, env=None):
    p = subprocess.run([exe, *args], capture_output=True, text=True, env=env, timeout=120)
    return p.returncode, p.stdout, p.stderr


def main():
    exe, work = sys.argv[1], sys.argv[2]
    shutil.rmtree(work, ignore_errors=True)
    os.makedirs(work)
    fp_js = rectify.joint_state_t._get_packed_fingerprint()

    clean = os.path.join(work, "clean.lcm")
    write_log(clean, run_events(40))
    rc, out, err = report(exe, clean, "--no-plot", "--summary-json", os.path.join(work, "clean.json"))
    check(rc == 0, "clean log: exit %d (%s)" % (rc, err))
    clean_summary = json.load(open(os.path.join(work, "clean.json")))

    # Malformed messages (what used to abort the tool), a damaged header, a truncated tail.
    evs = run_events(40)
    bad = [
        ("RECTIFY_JOINT_STATE", fp_js + struct.pack(">qqi", 1, 7, -1) + struct.pack(">q", 0)),
        ("RECTIFY_JOINT_STATE", fp_js + struct.pack(">qqi", 1, 7, -2**31)),
        ("RECTIFY_JOINT_STATE", fp_js + struct.pack(">qqi", 1, 7, 50000000)),
        ("RECTIFY_JOINT_STATE", fp_js + struct.pack(">qqi", 1, 7, 1) + struct.pack(">i", 0) +
         struct.pack(">ddq", 0, 0, 0)),
        ("RECTIFY_SEAM_OFFSET", rectify.sim_truth_t().encode()),
    ]
    for k, b in enumerate(bad):
        evs.insert(10 + 7 * k, b)
    damaged = bytearray(event(500, "RECTIFY_STATUS", rectify.rectify_status_t().encode()))
    damaged[0] ^= 0xFF
    evs.insert(60, (None, bytes(damaged)))
    evs.append((None, event(999, "RECTIFY_JOINT_STATE", b"abc", datalen=2**31 - 1)))
    bad_log = os.path.join(work, "malformed.lcm")
    write_log(bad_log, evs)
    js = os.path.join(work, "malformed.json")
    rc, out, err = report(exe, bad_log, "--no-plot", "--summary-json", js)
    check(rc == 0, "malformed log: exit %d, want 0 (%s)" % (rc, err))
    events = len(run_events(40)) + len(bad)
    check("5 of %d events refused as malformed" % events in out, "malformed log: refused count not reported:\n" + out)
    check("(4 refused: 3 length_field, 1 string_length)" in out, "malformed log: JOINT_STATE kinds:\n" + out)
    check("log damaged: 1 bad event header(s)" in out, "malformed log: damage not reported:\n" + out)
    check("log truncated" in out, "malformed log: truncation not reported:\n" + out)
    s = json.load(open(js))
    check(s["refused_events"] == 5 and s["log_bad_headers"] == 1 and s["log_truncated_bytes"] == 28 + 19 + 3,
          "malformed log: JSON %s" % s)
    for k in ("rms_measured_mm", "max_measured_mm", "rms_true_mm", "ticks_moving", "samples_measured", "ticks"):
        check(s[k] == clean_summary[k], "malformed log: %s %s differs from the clean log's %s" % (k, s[k], clean_summary[k]))

    def summary_of(name, evs, *args):
        path = os.path.join(work, name + ".lcm")
        write_log(path, evs)
        rc, out, err = report(exe, path, "--no-plot", "--summary-json", os.path.join(work, name + ".json"), *args)
        check(rc == 0, "%s: exit %d (%s)" % (name, rc, err))
        with open(os.path.join(work, name + ".json")) as f:
            return json.load(f), out  # fails on NaN written as such: JSON has none

    same = ("rms_measured_mm", "max_measured_mm", "rms_true_mm", "ticks_moving", "samples_measured", "ticks")

    # A bridge-mode log (a real robot's): its ticks on ROBOT_STATE, the programmed joints in them.
    s, out = summary_of("bridge", [e for e in run_events(40, robot_state=True) if e[0] != "RECTIFY_JOINT_COMMAND"])
    for k in same:
        check(s[k] == clean_summary[k], "bridge log: %s %s differs from the clean log's %s" % (k, s[k], clean_summary[k]))

    # Another sensor's samples (1 mm off) are left out, as the controller refuses them; a NaN one counted invalid.
    evs = run_events(40)
    for k in range(6):
        o = rectify.seam_offset_t()
        o.utime, o.seq, o.valid_mask, o.sensor_id = 1000000 + 4000 * (5 * k + 2), 1000 + k, 6, "other\tsensor"
        o.offset = [0.0, 0.001, 0.0, 0.0, 0.0, 0.0]
        evs.insert(10 * k + 3, ("RECTIFY_SEAM_OFFSET", o.encode()))
    s, out = summary_of("two_sensors", evs)
    for k in same:
        check(s[k] == clean_summary[k], "two sensors: %s %s differs from the clean log's %s" % (k, s[k], clean_summary[k]))
    check(s["other_sensor_samples"] == 6 and "seam sensor 'sim-laser0' (the first with a measured axis); 6 samples "
          "of other sensors left out" in out, "two sensors: the other's samples not counted:\n" + out)
    s, out = summary_of("other_sensor", evs, "--seam-sensor-id", "other\tsensor")
    # Its first sample comes at a tick before the program moves: not summarised.
    check(s["samples_measured"] == 5 and abs(s["rms_measured_mm"] - 1.0) < 1e-9 and
          "seam sensor 'other\\x09sensor' (as given)" in out, "--seam-sensor-id: %s\n%s" % (s, out))
    def nan_for_seq_2(e):
        if e[0] != "RECTIFY_SEAM_OFFSET" or rectify.seam_offset_t.decode(e[1]).seq != 2:
            return e
        m = rectify.seam_offset_t.decode(e[1])
        m.offset = [0.0, float("nan"), 0.0, 0.0, 0.0, 0.0]
        return e[0], m.encode()

    s, out = summary_of("nan_sample", [nan_for_seq_2(e) for e in run_events(40)])
    check(s["nonfinite_samples"] == 1 and s["samples_invalid"] == clean_summary["samples_invalid"] + 1 and
          s["rms_measured_mm"] is not None and "1 seam samples with a non-finite offset" in out,
          "a NaN sample: %s\n%s" % (s, out))

    # Ticks without a command do not move, whichever channel carries the states (the sim counts them so).
    def without_commands(evs, ticks):
        return [e for e in evs if not (e[0] == "RECTIFY_JOINT_COMMAND" and
                                       rectify.joint_command_t.decode(e[1]).tick in ticks)]

    a, _ = summary_of("gaps_js", without_commands(run_events(40), range(5, 10)))
    b, _ = summary_of("gaps_rs", without_commands(run_events(40, robot_state=True), range(5, 10)))
    check(a["ticks_moving"] == b["ticks_moving"] == clean_summary["ticks_moving"] - 5,
          "ticks without a command: %d moving (JOINT_STATE), %d (ROBOT_STATE), want %d"
          % (a["ticks_moving"], b["ticks_moving"], clean_summary["ticks_moving"] - 5))

    # A restart: the robot's ticks start again. Both runs are summarised, stream by stream; SIM_TRUTH before
    # its state, as the sim sends it, lands in the right stream.
    def truth_first(evs):
        out, i = list(evs), 0
        while i < len(out):
            if out[i][0] == "RECTIFY_JOINT_STATE":  # its tick's SIM_TRUTH (the next one) moved before it
                j = next(j for j in range(i + 1, len(out)) if out[j][0] == "RECTIFY_SIM_TRUTH")
                out.insert(i, out.pop(j))
                i += 1
            i += 1
        return out

    s, out = summary_of("restart", truth_first(run_events(40) + run_events(40)), "--csv",
                        os.path.join(work, "restart.csv"))
    check(s["ticks"] == 80 and s["streams"] == 2 and s["ticks_moving"] == 2 * clean_summary["ticks_moving"] and
          s["stray_states"] == 0 and "2 robot streams" in out, "a restart: %s\n%s" % (s, out))
    with open(os.path.join(work, "restart.csv")) as f:
        rows = [ln.split(",") for ln in f.read().splitlines()[1:]]
    check([float(r[8]) for r in rows] == [0.0002] * 80, "a restart: a tick without its truth in the CSV: %s"
          % [(r[0], r[8]) for r in rows if float(r[8]) != 0.0002])
    # A stray state (tick + 500) mid-run is left out, counted; the run stays one stream.
    evs = run_events(40)
    stray = rectify.joint_state_t()
    stray.utime, stray.tick, stray.n, stray.seq = 1000000 + 4000 * 520, 520, 6, 99
    stray.names, stray.position, stray.velocity = ["joint_%d" % (j + 1) for j in range(6)], [0.0] * 6, [0.0] * 6
    evs.insert(60, ("RECTIFY_JOINT_STATE", stray.encode()))
    s, out = summary_of("stray", evs)
    for k in same:
        check(s[k] == clean_summary[k], "stray state: %s %s differs from the clean log's %s" % (k, s[k], clean_summary[k]))
    check(s["streams"] == 1 and s["stray_states"] == 1 and "1 robot state(s) off the stream" in out,
          "stray state: %s\n%s" % (s, out))
    # A non-finite number in the summary is JSON null (a NaN truth; JSON has no NaN).
    evs = run_events(40)
    k = next(i for i, e in enumerate(evs) if e[0] == "RECTIFY_SIM_TRUTH" and rectify.sim_truth_t.decode(e[1]).tick == 20)
    bad_truth = rectify.sim_truth_t.decode(evs[k][1])
    bad_truth.true_error = [0.0, float("nan"), 0.0, 0.0, 0.0, 0.0]
    evs[k] = ("RECTIFY_SIM_TRUTH", bad_truth.encode())
    s, out = summary_of("nan_truth", evs)
    check(s["rms_true_mm"] is None and s["max_true_mm"] is not None, "a NaN truth: %s" % s)

    # What the controller said last: the last STATUS, and as it stood by, the last of one commanding; its
    # last_error whole and printable, the counters it names.
    evs = run_events(40)
    last = rectify.rectify_status_t()
    last.utime, last.tick, last.state, last.enabled, last.robot_link = 1000000 + 4000 * 39, 39, 5, False, 1
    last.last_error = 'the robot ticks every 2.000 ms "x"\n'
    last.last_error_utime = 2500000
    last.tick_rate_off, last.path_jumps, last.robot_period_us, last.rejected_jump = 3, 1, 2000.0, 7
    evs.append(("RECTIFY_STATUS", last.encode()))
    standby = rectify.rectify_status_t()
    standby.utime, standby.tick, standby.robot_link = last.utime, 39, 4
    standby.last_error = "another controller commands this robot"
    evs.append(("RECTIFY_STATUS", standby.encode()))
    s, out = summary_of("controller", evs)
    check((s.get("controller") or {}).get("robot_link") == "STANDBY" and (s.get("controller") or {}).get(
        "last_error") == standby.last_error and "controller, its last STATUS (of 42; tick 39): WAITING, disabled, "
          "robot STANDBY" in out, "the last STATUS, standing by: %s\n%s" % (s, out))
    c = s.get("commanding_controller") or {}
    check(c.get("state") == "DISABLED" and c.get("enabled") is False and c.get("robot_link") == "LOCKED" and
          c.get("last_error") == last.last_error and c.get("tick_rate_off") == 3 and c.get("path_jumps") == 1 and
          c.get("robot_period_us") == 2000.0 and c.get("rejected_jump") == 7 and s.get("statuses") == 42,
          "the controller's last STATUS: %s" % s)
    check("the last STATUS of a controller commanding (of 42; tick 39): DISABLED, disabled, robot LOCKED; robot tick"
          " period 2.000 ms" in out and "last error (at 2.500 s): 'the robot ticks every 2.000 ms \"x\"\\x0a'" in out and
          "counted: rejected_jump 7, path_jumps 1, tick_rate_off 3" in out,
          "the controller's last STATUS in the text:\n" + out)
    # Only a standing-by controller: its STATUS is the one there is.
    s, out = summary_of("standby_only", [e for e in run_events(10) if e[0] != "RECTIFY_STATUS"] +
                        [("RECTIFY_STATUS", standby.encode())])
    check((s.get("controller") or {}).get("robot_link") == "STANDBY" and "commanding_controller" not in s and
          "counted: nothing" in out,
          "a standing-by controller's STATUS only: %s\n%s" % (s, out))

    # Usage and input errors: 2.
    rc, _, _ = report(exe)
    check(rc == 2, "no arguments: exit %d, want 2" % rc)
    rc, _, _ = report(exe, clean, "--no-such-flag")
    check(rc == 2, "unknown flag: exit %d, want 2" % rc)
    rc, _, _ = report(exe, os.path.join(work, "missing.lcm"))
    check(rc == 2, "missing file: exit %d, want 2" % rc)
    rc, _, err = report(exe, clean, "--no-plot", "--ch-joint-state", "RECTIFY_JOINT.STATE")
    check(rc == 2 and "joint state channel" in err and "byte 46" in err,
          "--ch-joint-state with a '.': exit %d, want 2 (%s)" % (rc, err))
    rc, _, err = report(exe, clean, "--seam-sensor-id", "")
    check(rc == 2 and "--seam-sensor-id" in err, "--seam-sensor-id '': exit %d, want 2 (%s)" % (rc, err))
    rc, out, _ = report(exe, "--help")
    check(rc == 0 and "Exit codes" in out, "--help: exit %d" % rc)
    junk = os.path.join(work, "junk.lcm")
    with open(junk, "wb") as f:
        f.write(os.urandom(4096).replace(b"\xed\xa1\xda\x01", b"xxxx"))
    rc, _, err = report(exe, junk, "--no-plot")
    check(rc == 2 and "no LCM log event" in err, "not a log: exit %d, want 2 (%s)" % (rc, err))
    empty = os.path.join(work, "empty.lcm")
    open(empty, "wb").close()
    rc, _, _ = report(exe, empty, "--no-plot")
    check(rc == 2, "empty file: exit %d, want 2" % rc)
    nostate = os.path.join(work, "nostate.lcm")
    write_log(nostate, [e for e in run_events(10) if e[0] != "RECTIFY_JOINT_STATE"])
    rc, _, err = report(exe, nostate, "--no-plot")
    check(rc == 2 and "no valid RECTIFY_JOINT_STATE" in err, "no joint states: exit %d, want 2 (%s)" % (rc, err))
    for bad_out in (["--summary-json", os.path.join(work, "no/such/dir.json")], ["--csv", work],
                    ["--plot", "/nonexistent-dir/run.png"]):
        rc, out, err = report(exe, clean, *bad_out)
        check(rc == 2 and out == "",
              "unwritable %s: exit %d, want 2 before reading (%s%s)" % (bad_out, rc, out, err))

    # A log in which the program never moves still gets its plot (of every tick, against time).
    still = os.path.join(work, "still.lcm")
    write_log(still, run_events(2))
    png = os.path.join(work, "still.png")
    rc, _, err = report(exe, still, "--plot", png)
    check(rc == 0 and os.path.getsize(png) > 1000, "log without motion: exit %d, plot missing (%s)" % (rc, err))

    # Runtime failures: 1.
    if os.path.exists("/dev/full"):
        rc, _, err = report(exe, clean, "--no-plot", "--summary-json", "/dev/full")
        check(rc == 1 and "--summary-json" in err and "/dev/full" in err,
              "--summary-json /dev/full: exit %d, want 1 naming flag and file (%s)" % (rc, err))
    env = dict(os.environ, RECTIFY_PYTHON="/bin/false")
    rc, _, err = report(exe, clean, "--plot", os.path.join(work, "p.png"), env=env)
    check(rc == 1 and "plotting failed" in err, "failing plot: exit %d, want 1 (%s)" % (rc, err))

    if not failures:
        print("rectify-report: malformed, damaged and truncated logs reported (exit 0); a bridge-mode log, another "
              "sensor's samples, a NaN sample and a restart summarised; usage, input and output errors exit 2, a "
              "failing plot 1; a log without motion is plotted")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
