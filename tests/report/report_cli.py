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


def run_events(ticks):
    out = []
    for t in range(ticks):
        utime = 1000000 + 4000 * t
        if t % 5 == 0:
            s = rectify.seam_offset_t()
            s.utime, s.seq, s.valid_mask, s.sensor_id = utime - 120000, t // 5, 6, "sim-laser0"
            s.offset = [0.0, 0.0001 * (t % 3), 0.0, 0.0, 0.0, 0.0]
            out.append(("RECTIFY_SEAM_OFFSET", s.encode()))
        js = rectify.joint_state_t()
        js.utime, js.tick, js.n, js.seq = utime, t, 6, t
        js.names = ["joint_%d" % (j + 1) for j in range(6)]
        js.position, js.velocity = [0.1 * t] * 6, [0.0] * 6
        out.append(("RECTIFY_JOINT_STATE", js.encode()))
        jc = rectify.joint_command_t()
        jc.utime, jc.tick, jc.n, jc.seq = utime, t, 6, t
        jc.programmed = [0.0 if t < 2 else 0.01 * t] * 6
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

    # Usage and input errors: 2.
    rc, _, _ = report(exe)
    check(rc == 2, "no arguments: exit %d, want 2" % rc)
    rc, _, _ = report(exe, clean, "--no-such-flag")
    check(rc == 2, "unknown flag: exit %d, want 2" % rc)
    rc, _, _ = report(exe, os.path.join(work, "missing.lcm"))
    check(rc == 2, "missing file: exit %d, want 2" % rc)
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
        print("rectify-report: malformed, damaged and truncated logs reported (exit 0); usage, input and "
              "output errors exit 2, a failing plot 1; a log without motion is plotted")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
