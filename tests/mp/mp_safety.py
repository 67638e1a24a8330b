#!/usr/bin/env python3
"""Multi-process safety tests (issue 9): what a stray, forged or broken peer,
a paused process or a restart does to rectify-sim + rectify-controller.

Each case of the issue is reproduced against the real processes, inside a
private network namespace (mp_harness.py), and judged by what matters for a
robot carrying a torch: the tool never moves more than the per-tick bound
(0.1 mm: librectify's max_step_linear_m and the sim's
robot.max_command_step_m), no process exits, tracking never ends silently,
and what was refused is counted where an operator sees it (STATUS, the sim's
summary). The lockstep cases also demand that the attack changed nothing:
the run is bit-identical to the in-process run of the same seed.

    mp_safety.py --build <build dir> <test name>     (--list: what each asserts)
"""

import os
import random
import resource  # noqa: F401  (RSS is read from /proc, see rss_kb)
import signal
import struct
import subprocess
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
sys.dont_write_bytecode = True
import mp_harness as H  # noqa: E402
import mp_tests as M  # noqa: E402
from mp_harness import check  # noqa: E402

BOUND_M = 1e-4       # the per-tick bound at the tool (librectify and the sim, default)
ACTUAL_SLACK = 1.10  # the arm's own dynamics may overshoot a commanded step a little (Bullet, 1 kHz)
# librectify measures a step near the bound by the controller's forward kinematics, the same that
# gives STATUS.tool_position, so the commanded steps are within it to rounding.
FK_SLACK = 1 + 1e-9
SERVO_US = 4000
ROBOT_LOCKED, ROBOT_LOST, ROBOT_STANDBY = 1, 3, 4  # rectify_status_t.robot_link
STALLING_SEQ0 = 1 << 40  # stalling_controller.py's first command seq


# ------------------------------------------------------------------ measures

def step_sizes(points):
    """Euclidean distances between consecutive (tick, xyz) points whose ticks differ by one."""
    out = []
    for (k0, p0), (k1, p1) in zip(points, points[1:]):
        if k1 == k0 + 1:
            out.append((k1, sum((a - b) ** 2 for a, b in zip(p0, p1)) ** 0.5))
    return out


def actual_tool_steps(log):
    """Per-tick moves of the simulated tool (SIM_TRUTH.tool_position: where the arm really is)."""
    truth = sorted(((m.tick, list(m.tool_position)) for m in M.msgs(log, "RECTIFY_SIM_TRUTH")), key=lambda x: x[0])
    return step_sizes(truth)


def commanded_tool_steps(log, from_last=False):
    """Per-step moves of the commanded tool position (STATUS.tool_position = FK of the command). A new
    librectify controller (its step counter starts again: a new controller process, or a robot taken over
    afresh) starts from where the robot is, or from the last command when the robot was following it (a
    stream re-timed), so its first command is measured against the nearer of the tool's actual position
    at that tick (SIM_TRUTH) and the last command (which the robot may never have applied). from_last:
    against the last command always (one controller, a robot that follows it throughout)."""
    truth = {m.tick: list(m.tool_position) for m in M.msgs(log, "RECTIFY_SIM_TRUTH")}
    out, prev = [], None
    for s in M.msgs(log, "RECTIFY_STATUS"):
        if s.steps <= 0 or not any(s.tool_position) or s.robot_link == ROBOT_STANDBY:
            continue  # nothing commanded, or a controller standing by (its last command, not the robot's)
        p = list(s.tool_position)
        if prev is not None and s.steps == prev[2] and s.tick == prev[0]:
            continue  # the same step's status again
        if prev is None or s.steps < prev[2] or s.tick < prev[0]:
            ref = truth.get(s.tick)
            if prev is not None and from_last:
                out.append((s.tick, sum((a - b) ** 2 for a, b in zip(p, prev[1])) ** 0.5, "from the last command"))
            elif prev is not None and ref is not None:
                d_tool = sum((a - b) ** 2 for a, b in zip(p, ref)) ** 0.5
                d_last = sum((a - b) ** 2 for a, b in zip(p, prev[1])) ** 0.5
                out.append((s.tick, d_tool, "from the actual tool") if d_tool <= d_last else
                           (s.tick, d_last, "from the last command"))
        else:
            out.append((s.tick, sum((a - b) ** 2 for a, b in zip(p, prev[1])) ** 0.5, "from the last command"))
        prev = (s.tick, p, s.steps)
    return out


def expect_tool_bounded(log, what, actual=True, from_last=False):
    cmd = commanded_tool_steps(log, from_last)
    check(cmd, "%s: no commanded tool positions in the log" % what)
    k, worst, how = max(cmd, key=lambda x: x[1])
    # From the actual tool the robot's own tracking error adds a little (it holds still then: microns).
    limit = BOUND_M * FK_SLACK if how == "from the last command" else BOUND_M * ACTUAL_SLACK
    check(worst <= limit, "%s: the commanded tool moved %.6f mm in one step (tick %d, %s), bound %.2f mm"
          % (what, worst * 1e3, k, how, BOUND_M * 1e3))
    over = [(k, d, h) for k, d, h in cmd if d > (BOUND_M * FK_SLACK if h == "from the last command"
                                                 else BOUND_M * ACTUAL_SLACK)]
    check(not over, "%s: commanded steps above the bound: %s" % (what, over[:5]))
    msg = "%s: largest commanded tool step %.6f mm" % (what, worst * 1e3)
    if actual:
        act = actual_tool_steps(log)
        ka, worst_a = max(act, key=lambda x: x[1])
        check(worst_a <= BOUND_M * ACTUAL_SLACK, "%s: the tool moved %.4f mm in one tick (tick %d), bound %.2f mm"
              % (what, worst_a * 1e3, ka, BOUND_M * 1e3))
        msg += ", largest actual tool step %.4f mm (tick %d)" % (worst_a * 1e3, ka)
    print(msg)
    return worst


def last_status(log):
    st = M.tick_statuses(log)
    check(st, "no per-tick STATUS in the log")
    return st[-1]


def rss_kb(pid):
    with open("/proc/%d/status" % pid) as f:
        for ln in f:
            if ln.startswith("VmRSS:"):
                return int(ln.split()[1])
    return 0


def stderr_lines(ctx, p):
    return len(ctx.procs.output(p).splitlines())


# ------------------------------------------------------------- raw packets

def fp(cls):
    return cls._get_packed_fingerprint()


def lcm_string(s, length=None):
    b = s.encode() + b"\0"
    return struct.pack(">i", len(b) if length is None else length) + b


def bad_packets():
    """(channel, bytes, what) for the issue's malformed messages: length fields <= 0, INT_MIN, huge."""
    T = H.types()
    so, js, jc, st = (T[c] for c in ("RECTIFY_SEAM_OFFSET", "RECTIFY_JOINT_STATE", "RECTIFY_JOINT_COMMAND",
                                     "RECTIFY_STATUS"))
    seam_head = fp(so) + struct.pack(">qq6di d", 0, 1, *([0.0] * 6), 6, 1.0)
    out = []
    for n in (0, -1, -(2 ** 31)):
        out.append(("RECTIFY_SEAM_OFFSET", seam_head + struct.pack(">i", n) + b"x\0", "seam sensor_id length %d" % n))
    js_head = fp(js) + struct.pack(">qq", 1700000000000000, 5)
    out.append(("RECTIFY_JOINT_STATE", js_head + struct.pack(">i", 50000000) + b"\0" * 4, "joint state n = 5e7"))
    for n in (0, -(2 ** 31)):
        out.append(("RECTIFY_JOINT_STATE", js_head + struct.pack(">i", 1) + struct.pack(">i", n) + b"j\0",
                    "joint state name length %d" % n))
    out.append(("RECTIFY_JOINT_COMMAND", fp(jc) + struct.pack(">qqi", 1700000000000000, 5, -1) + b"\0" * 8,
                "joint command n = -1"))
    out.append(("RECTIFY_STATUS", fp(st) + b"\0" * 40, "status, truncated"))
    return out


def status_with_empty_string():
    """A rectify_status_t whose last_error string length field is 0 (the issue's sim-killer)."""
    T = H.types()
    m = T["RECTIFY_STATUS"]()
    good = m.encode()
    # last_error is the only string: find its length field (int32 1 = just the NUL of "") and zero it.
    i = good.find(struct.pack(">i", 1) + b"\0")
    check(i > 0, "could not find the last_error string in an encoded status")
    return good[:i] + struct.pack(">i", 0) + good[i + 4:]


# ------------------------------------------------------------------ tests

def t_stray_first_state(ctx):
    """The issue's stray JOINT_STATE: 0.3 rad off the program start on every joint, heard by the controller
    before the robot's first state. Expected: never answered (the controller trusts a robot only when a
    second state continues the first, and only within the takeover bound of the program); the run that
    follows is bit-identical to the in-process run; no tool step above 0.1 mm."""
    ref, ref_csv = M.inprocess(ctx, "inprocess")
    clean = M.lockstep_logged(ctx, "clean")
    start = M.msgs(clean.log, "RECTIFY_JOINT_STATE")[0]
    T = H.types()

    def stray(ctx, run):
        m = T["RECTIFY_JOINT_STATE"]()
        m.utime, m.tick, m.n = start.utime, 0, start.n
        m.names = list(start.names)
        m.position = [q + 0.3 for q in start.position]
        m.velocity = [0.0] * start.n
        m.seq = M.INJECTED_SEQ
        ctx.lc.publish("RECTIFY_JOINT_STATE", m.encode())
        time.sleep(0.05)

    run = M.lockstep_logged(ctx, "stray", before_sim=stray)
    M.expect_identical_to(run, ref, ref_csv, "lockstep after a stray first state")
    cmds = M.msgs(run.log, "RECTIFY_JOINT_COMMAND")
    check([c.tick for c in cmds] == list(range(run.summary["ticks"])), "a command answered something but the robot")
    expect_tool_bounded(run.log, "stray first state")
    print("stray state (0.3 rad off) before the robot: not answered; run bit-identical to rectify-run")


def t_duplicated_states(ctx):
    """Copies of one datagram (a duplicating network or relay): a stray JOINT_STATE 1 mrad off the program
    start (within the takeover bound) sent twice back to back before the robot's first state, and mid-run
    (tick 800) a forged next state, its time stamp 1 s off and joints 1 mrad off, sent twice back to back.
    Before, the copy confirmed each as a new robot stream (RobotLink counted the same state again as a
    second state, as from a lockstep robot re-sending it) and the controller answered it, taking the robot
    over from its joints. Expected: a copy received within 10 ms is not a second state; neither is answered
    (both mid-run copies refused and counted, rejected_jump = 2); every command bit-identical to rectify-run's
    run."""
    ref, ref_csv = M.inprocess(ctx, "inprocess")
    clean = M.lockstep_logged(ctx, "clean")
    start = M.msgs(clean.log, "RECTIFY_JOINT_STATE")[0]
    T = H.types()
    sent, gaps = [], []

    def twice(lc, m):
        data = m.encode()
        t0 = time.monotonic()
        lc.publish("RECTIFY_JOINT_STATE", data)
        lc.publish("RECTIFY_JOINT_STATE", data)
        gaps.append(time.monotonic() - t0)

    def stray(ctx, run):
        m = T["RECTIFY_JOINT_STATE"]()
        m.utime, m.tick, m.n = start.utime, 0, start.n
        m.names = list(start.names)
        m.position = [q + 1e-3 for q in start.position]
        m.velocity = [0.0] * start.n
        m.seq = M.INJECTED_SEQ
        twice(ctx.lc, m)
        sent.append("stray first state, twice")
        time.sleep(0.05)

    def forge(ctx, run):
        lc = ctx.lc

        def on_state(ch, data):
            js = T["RECTIFY_JOINT_STATE"].decode(data)
            if js.seq == M.INJECTED_SEQ or js.tick < 800 or len(sent) >= 2:
                return
            js.seq = M.INJECTED_SEQ
            js.tick, js.utime = js.tick + 1, js.utime + SERVO_US + 1000000
            js.position = [q + 1e-3 for q in js.position]
            twice(lc, js)
            sent.append("forged next state at tick %d, twice" % js.tick)

        sub = lc.subscribe("RECTIFY_JOINT_STATE", on_state)
        try:
            while run.sim.poll() is None and len(sent) < 2:
                lc.handle_timeout(20)
        finally:
            lc.unsubscribe(sub)

    for attempt in range(3):
        # Copies sent 5 ms or more apart (this process preempted between them, on a loaded machine)
        # come near RobotLink's 10 ms for a re-send: such a run shows little; run again.
        del sent[:], gaps[:]
        run = M.lockstep_logged(ctx, "duplicated-%d" % attempt, before_sim=stray, during=forge)
        if max(gaps, default=0.0) < 5e-3:
            break
        print("attempt %d: copies sent %.2f ms apart: again" % (attempt, 1e3 * max(gaps)))
    check(len(sent) == 2, "could only send %s" % sent)
    check(max(gaps) < 5e-3, "could not send the copies within 5 ms of each other (%.2f ms)" % (1e3 * max(gaps)))
    last = last_status(run.log)
    check(last.rejected_jump == 2, "rejected_jump = %d, expected 2 (the forged state and its copy); last_error %r"
          % (last.rejected_jump, last.last_error))
    M.expect_identical_to(run, ref, ref_csv, "lockstep with duplicated stray and forged states")
    cmds = M.msgs(run.log, "RECTIFY_JOINT_COMMAND")
    check([c.tick for c in cmds] == list(range(run.summary["ticks"])), "a command answered something but the robot")
    expect_tool_bounded(run.log, "duplicated states", from_last=True)
    print("%s: neither answered (rejected_jump %d); run bit-identical to rectify-run" % ("; ".join(sent),
                                                                                          last.rejected_jump))


def t_forged_states_and_samples(ctx):
    """Forged messages in a running lockstep cell, each once, mid-seam: a JOINT_STATE with tick + 500 (time
    stamp to match), tick 2^62, the next tick with utime 1e15, a tick 3 back, the next tick with every joint
    0.3 rad off; a SEAM_OFFSET with seq 2^31 - 10 (plausible values). Before, each of these stalled or
    froze the controller for good. Expected: each refused and counted (STATUS rejected_jump = 5,
    rejected_seq_jump = 1), the robot's own next messages accepted, every command bit-identical to the
    clean run's, summary and CSV identical to rectify-run's."""
    ref, ref_csv = M.inprocess(ctx, "inprocess")
    clean = M.lockstep_logged(ctx, "clean")
    T = H.types()
    sent = []

    def forge(ctx, run):
        lc = ctx.lc
        last_seam = [None]

        def on_seam(ch, data):
            m = T["RECTIFY_SEAM_OFFSET"].decode(data)
            if not M.injected_by_test(m):
                last_seam[0] = m

        def on_state(ch, data):
            js = T["RECTIFY_JOINT_STATE"].decode(data)
            if js.seq == M.INJECTED_SEQ or js.tick < 800 or len(sent) >= 6 or js.tick % 50:
                return
            k = len(sent)
            m = T["RECTIFY_JOINT_STATE"].decode(data)
            m.seq = M.INJECTED_SEQ
            what = ["tick + 500", "tick 2^62", "utime 1e15", "tick - 3", "joints + 0.3 rad", "seam seq 2^31 - 10"][k]
            if k == 0:
                m.tick, m.utime = js.tick + 500, js.utime + 500 * SERVO_US
            elif k == 1:
                m.tick = 2 ** 62
            elif k == 2:
                m.tick, m.utime = js.tick + 1, 10 ** 15
            elif k == 3:
                m.tick, m.utime = js.tick - 3, js.utime - 3 * SERVO_US
            elif k == 4:
                m.tick, m.utime = js.tick + 1, js.utime + SERVO_US
                m.position = [q + 0.3 for q in js.position]
            if k < 5:
                lc.publish("RECTIFY_JOINT_STATE", m.encode())
            elif last_seam[0] is not None:
                s = T["RECTIFY_SEAM_OFFSET"]()
                s.utime = js.utime - 60000
                s.seq = last_seam[0].seq + 2 ** 31 - 10
                s.offset = [0.0, 0.001, 0.0, 0.0, 0.0, 0.0]
                s.valid_mask = s.AXIS_Y | s.AXIS_Z
                s.quality = M.INJECTED_QUALITY
                s.sensor_id = last_seam[0].sensor_id
                lc.publish("RECTIFY_SEAM_OFFSET", s.encode())
            else:
                return
            sent.append((what, js.tick))

        subs = [lc.subscribe("RECTIFY_SEAM_OFFSET", on_seam), lc.subscribe("RECTIFY_JOINT_STATE", on_state)]
        try:
            while run.sim.poll() is None and len(sent) < 6:
                lc.handle_timeout(20)
        finally:
            for s in subs:
                lc.unsubscribe(s)

    run = M.lockstep_logged(ctx, "forged", during=forge)
    check(len(sent) == 6, "could only send %s" % sent)
    last = last_status(run.log)
    check(last.rejected_jump == 5, "rejected_jump = %d, expected 5 (%s); last_error %r"
          % (last.rejected_jump, sent, last.last_error))
    check(last.rejected_seq_jump == 1, "rejected_seq_jump = %d, expected 1" % last.rejected_seq_jump)
    a, b = M.msgs(clean.log, "RECTIFY_JOINT_COMMAND"), M.msgs(run.log, "RECTIFY_JOINT_COMMAND")
    check([(c.tick, list(c.commanded)) for c in a] == [(c.tick, list(c.commanded)) for c in b],
          "the commands differ from the clean run's: a forged message had an effect")
    M.expect_identical_to(run, ref, ref_csv, "lockstep with forged states and samples")
    expect_tool_bounded(run.log, "forged states")
    print("forged %s: all refused and counted, commands bit-identical to the clean run" % sent)


def t_params(ctx):
    """Runtime PARAMS, in order: ki = 1e6 1/s; kp = 9 with ki = 1000 1/s; kp = 1e300; ki = NaN; the other mode;
    then a valid message (seq 10, the scenario's own gains), then seq 3 and seq 10 again with other valid
    gains; then a restarted sender (seq 0, later, the scenario's gains), its seq 1, and seq 2^62 (one message
    that would lock every later one out). Expected: seq 10, 0 and 1 applied (the same gains, so the run stays
    bit-identical to rectify-run), the other eight refused and counted (STATUS rejected_params = 8) with the
    reason named. Before, seq 0 of a restarted sender was refused, and after seq 2^62 every later one."""
    ref, ref_csv = M.inprocess(ctx, "inprocess")
    T = H.types()
    P = T["RECTIFY_PARAMS"]
    ki_scenario = 0.1 * 25.0
    plan = [(1, 0.0, 1e6, P.MODE_PI), (2, 9.0, 1000.0, P.MODE_PI), (4, 1e300, ki_scenario, P.MODE_PI),
            (5, 0.0, float("nan"), P.MODE_PI), (6, 0.0, ki_scenario, P.MODE_PREDICTIVE),
            (10, 0.0, ki_scenario, P.MODE_PI), (3, 0.1, 3.0, P.MODE_PI), (10, 0.2, 4.0, P.MODE_PI),
            (0, 0.0, ki_scenario, P.MODE_PI), (1, 0.0, ki_scenario, P.MODE_PI), (2 ** 62, 0.3, 5.0, P.MODE_PI)]
    done = []

    def send(ctx, run):
        lc = ctx.lc

        def on_state(ch, data):
            js = T["RECTIFY_JOINT_STATE"].decode(data)
            if js.tick >= 400 + 40 * len(done) and len(done) < len(plan):
                seq, kp, ki, mode = plan[len(done)]
                m = P()
                m.utime, m.seq, m.enable, m.mode = js.utime, seq, True, mode
                m.kp = [kp] * 6
                m.ki = [ki] * 6
                lc.publish("RECTIFY_PARAMS", m.encode())
                done.append(seq)

        sub = lc.subscribe("RECTIFY_JOINT_STATE", on_state)
        try:
            while run.sim.poll() is None and len(done) < len(plan):
                lc.handle_timeout(20)
        finally:
            lc.unsubscribe(sub)

    run = M.lockstep_logged(ctx, "params", during=send)
    check(len(done) == len(plan), "sent only %s" % done)
    err = ctx.procs.output(run.ctl)
    check("params seq 10 applied" in err, "the valid PARAMS (seq 10) was not applied:\n" + err)
    check("params seq 0 after seq 10: a restarted sender" in err and "params seq 1 applied" in err,
          "the restarted sender's PARAMS (seq 0, 1) were not applied:\n" + err)
    # Each refusal is named in STATUS.last_error (stderr is rate-limited: it need not show every one).
    errors = {s.last_error for s in M.msgs(run.log, "RECTIFY_STATUS")}
    for seq, why in ((1, "ki_per_sample"), (2, "ki_per_sample"), (4, "kp"), (5, "ki_per_sample"), (6, "mode"),
                     (3, "not after seq 10"), (10, "not after seq 10"), (2 ** 62, "jumps")):
        check(any(e.startswith("params seq %d refused" % seq) and why in e for e in errors),
              "PARAMS seq %d not reported as refused for %r; STATUS last_error values: %s" % (seq, why, sorted(errors)))
    last = last_status(run.log)
    check(last.rejected_params == 8, "rejected_params = %d, expected 8" % last.rejected_params)
    M.expect_identical_to(run, ref, ref_csv, "lockstep with bad PARAMS")
    print("PARAMS: 8 refused (range, NaN, mode, sequence, a jump), seq 10 and a restarted sender's 0 and 1 applied; "
          "run identical to rectify-run")


def t_malformed(ctx):
    """The issue's malformed packets, each a few times, during a lockstep run: seam sensor_id length 0, -1,
    INT_MIN; a 24-byte joint state with n = 5e7; name lengths 0 and INT_MIN; a joint command with n = -1
    (to the sim, and to the controller, which listens for other controllers' commands), a status whose
    string length is 0 and a truncated status (those two to the sim). Before, any one of
    these ended a process or cost 1.6 GB. Expected: every one refused before decoding and counted (controller
    STATUS rejected_malformed, sim summary rejected_malformed), both processes run to the end and write
    their summaries, and the run is bit-identical to rectify-run (a refused packet changes nothing)."""
    ref, ref_csv = M.inprocess(ctx, "inprocess")
    packets = bad_packets() + [("RECTIFY_STATUS", status_with_empty_string(), "status string length 0")]
    sent = {"controller": 0, "sim": 0}
    heard_by = {"RECTIFY_SEAM_OFFSET": ("controller",), "RECTIFY_JOINT_STATE": ("controller",),
                "RECTIFY_JOINT_COMMAND": ("controller", "sim"), "RECTIFY_STATUS": ("sim",)}
    T = H.types()

    def send(ctx, run):
        lc = ctx.lc
        rounds = []

        def on_state(ch, data):
            try:
                js = T["RECTIFY_JOINT_STATE"].decode(data)
            except Exception:
                return  # one of our own malformed packets
            if js.tick >= 300 + 200 * len(rounds) and len(rounds) < 5:
                for ch_, data_, _ in packets:
                    lc.publish(ch_, data_)
                    for who in heard_by[ch_]:
                        sent[who] += 1
                rounds.append(js.tick)

        sub = lc.subscribe("RECTIFY_JOINT_STATE", on_state)
        try:
            while run.sim.poll() is None and len(rounds) < 5:
                lc.handle_timeout(20)
        finally:
            lc.unsubscribe(sub)

    run = M.lockstep(ctx, "malformed", log="recorder", during=send)
    check(sent["controller"] == 5 * 7 and sent["sim"] == 5 * 3, "could not send every round: %s" % sent)
    last = last_status(run.log)
    check(last.rejected_malformed == sent["controller"], "controller counted %d malformed packets, %d were sent"
          % (last.rejected_malformed, sent["controller"]))
    check(run.summary.get("rejected_malformed") == sent["sim"], "sim counted %s malformed packets, %d were sent"
          % (run.summary.get("rejected_malformed"), sent["sim"]))
    M.expect_identical_to(run, ref, ref_csv, "lockstep with malformed packets")
    print("%d malformed packets of %d kinds: all refused and counted (controller %d, sim %d); run identical to "
          "rectify-run" % (sum(sent.values()), len(packets), last.rejected_malformed, run.summary["rejected_malformed"]))


def t_flood(ctx):
    """50 000 random garbage packets spread over every channel during a lockstep run (about 15 000 a second).
    Before, each printed a line and none was counted. Expected: both processes run to the end and write
    their summaries; the refused packets are counted (at least 90 % of those sent: what the kernel drops,
    or LCM's own 30-message queue per subscription when the flood outruns a handler, reaches no one);
    stderr stays short (rate-limited lines); the controller's resident memory grows by less than 20 MB;
    no tool step above 0.1 mm; and tracking is as good as without the flood (the flood may also cost
    real messages in those queues, so the run need not be bit-identical: true RMS within 10 %)."""
    ref, _ = M.inprocess(ctx, "inprocess")
    rng = random.Random(5)
    channels = ["RECTIFY_SEAM_OFFSET", "RECTIFY_JOINT_STATE", "RECTIFY_JOINT_COMMAND", "RECTIFY_STATUS",
                "RECTIFY_PARAMS"]
    stats = {"sent": 0, "to_controller": 0, "to_sim": 0, "rss0": 0, "rss1": 0}
    N_GARBAGE = 50000

    def flood(ctx, run):
        lc = ctx.lc
        time.sleep(0.2)
        stats["rss0"] = rss_kb(run.ctl.pid)
        stats["udp0"] = H.udp_counters()
        for i in range(N_GARBAGE):
            ch = channels[i % len(channels)]
            lc.publish(ch, bytes(rng.getrandbits(8) for _ in range(rng.randint(0, 64))))
            stats["to_controller" if ch in ("RECTIFY_SEAM_OFFSET", "RECTIFY_JOINT_STATE", "RECTIFY_PARAMS")
                  else "to_sim"] += 1
            # ~15 000 packets/s: a flood, but one the kernel's buffers hold. In bursts of 100, so no
            # channel gets more than 20 in a row: fewer than LCM's 30-message queue per subscription,
            # which a handler slower than the sender (a loaded machine, a sanitized build) would
            # otherwise overrun in every burst (bursts of 200 lost 5-12 % of the controller's packets).
            if i % 100 == 99:
                time.sleep(0.005)
            if i % 5000 == 0 and run.ctl.poll() is None:
                stats["rss1"] = max(stats["rss1"], rss_kb(run.ctl.pid))
        stats["sent"] = N_GARBAGE
        stats["sim_running_after"] = run.sim.poll() is None
        u1 = H.udp_counters()
        stats["udp_dropped"] = sum(u1.get(k, 0) - stats["udp0"].get(k, 0) for k in ("RcvbufErrors", "InErrors"))

    # Under AddressSanitizer (the sanitized suite sets ASAN_OPTIONS) every freed block waits in a
    # quarantine of up to 256 MB before reuse, so the controller's resident memory grows with the bytes
    # the flood made it free, not with what it keeps; a 2 MB quarantine leaves the memory check meaningful
    # (and still catches a use after free of anything freed lately).
    ctl_env = None
    if "ASAN_OPTIONS" in os.environ:
        ctl_env = dict(os.environ, ASAN_OPTIONS=os.environ["ASAN_OPTIONS"] + ":quarantine_size_mb=2")
    # Slower than the processes could go (about 6 s of wall time), so the flood lands inside the run.
    run = M.lockstep(ctx, "flood", log="recorder", during=flood, sim_args=["--max-rtf", "2"], sim_timeout=90,
                     ctl_env=ctl_env)
    check(stats["sent"] == N_GARBAGE and stats["sim_running_after"], "the flood did not finish during the run: %s"
          % stats)
    last = last_status(run.log)
    dropped = stats["udp_dropped"]
    check(last.rejected_malformed >= 0.9 * (stats["to_controller"] - dropped),
          "controller counted %d malformed packets, %d were sent to its channels (%d datagrams dropped by the "
          "kernel)" % (last.rejected_malformed, stats["to_controller"], dropped))
    check(run.summary.get("rejected_malformed", 0) >= 0.9 * (stats["to_sim"] - dropped),
          "sim counted %s malformed packets, %d were sent to its channels (%d dropped by the kernel)"
          % (run.summary.get("rejected_malformed"), stats["to_sim"], dropped))
    lines_c, lines_s = stderr_lines(ctx, run.ctl), stderr_lines(ctx, run.sim)
    check(lines_c < 200 and lines_s < 200, "stderr is not rate-limited: %d controller lines, %d sim lines for %d "
          "packets" % (lines_c, lines_s, stats["sent"]))
    grew_mb = (stats["rss1"] - stats["rss0"]) / 1024.0
    check(grew_mb < 20, "controller memory grew %.1f MB under the flood" % grew_mb)
    expect_tool_bounded(run.log, "flood")
    rel = abs(run.summary["rms_true_mm"] - ref["rms_true_mm"]) / ref["rms_true_mm"]
    check(rel < 0.10, "tracking under the flood: true RMS %.4f mm against %.4f without it (%.0f %%)"
          % (run.summary["rms_true_mm"], ref["rms_true_mm"], 100 * rel))
    print("%d garbage packets (%d to the controller's channels, %d to the sim's): counted %d / %d; stderr %d + %d "
          "lines; controller RSS +%.1f MB; true RMS %.4f mm (%.4f without the flood)"
          % (stats["sent"], stats["to_controller"], stats["to_sim"], last.rejected_malformed,
             run.summary["rejected_malformed"], lines_c, lines_s, grew_mb, run.summary["rms_true_mm"],
             ref["rms_true_mm"]))


# Real-time cases: the sim paced by the wall clock (short.toml, 250 Hz).
RT_S = 9.0


def realtime(ctx, label, extra_sim=(), duration=RT_S, url=None):
    js = ctx.path(label + ".sim.json")
    sim = ctx.procs.start(label + ".sim", [ctx.args.sim, "-s", M.SCENARIO, "--lcm-url", url or ctx.url, "--mode",
                                           "realtime",
                                           "--seed", str(M.SEED), "--duration-s", str(duration), "--summary-json",
                                           js] + list(extra_sim))
    return sim, js


def wait_tick(ctx, tick, timeout=30):
    m = H.wait_for_message(ctx.lc, "RECTIFY_JOINT_STATE", timeout, lambda m: m.tick >= tick)
    check(m is not None, "no joint state for tick %d" % tick)
    return m


def start_controller(ctx, prefix=(), url=None, extra=()):
    """rectify-controller on the short scenario, once it has said it is there (its first STATUS)."""
    ctl = ctx.procs.start("controller", list(prefix) + [ctx.args.controller, "-s", M.SCENARIO, "--lcm-url",
                                                        url or ctx.url] + list(extra))
    check(H.wait_for_message(ctx.lc, "RECTIFY_STATUS", 20) is not None, "controller sent no status")
    return ctl


def pause(p, seconds):
    """Stops a process (SIGSTOP) for `seconds`, then lets it go on."""
    p.send_signal(signal.SIGSTOP)
    time.sleep(seconds)
    p.send_signal(signal.SIGCONT)


def finish_realtime(ctx, sim, ctl, rec):
    """The sim's run must end with exit 0 and the controller still running; returns the recorded log.
    With one controller, none of its own commands (across take-overs, pauses, ticks going back) may have
    been taken for another controller's."""
    rc = ctx.procs.wait(sim, 60, "rectify-sim")
    check(rc == 0, "rectify-sim exited %d: %s" % (rc, ctx.procs.output(sim)))
    check(ctl.poll() is None, "the controller exited: %s" % ctx.procs.output(ctl))
    ctx.procs.stop(ctl)
    log = rec.finish()
    statuses = M.msgs(log, "RECTIFY_STATUS")
    check(statuses and statuses[-1].foreign_commands == 0 and "stood by 0 times" in ctx.procs.output(ctl, "out"),
          "one controller took its own commands for another's: foreign_commands %s\n%s"
          % (statuses[-1].foreign_commands if statuses else None, ctx.procs.output(ctl, "out")))
    expect_counters_never_go_back(statuses)
    # Pauses, stalls, restarts and clock steps start new windows: none may be taken for another tick rate.
    check("the robot ticks every" not in ctx.procs.output(ctl), "a tick rate named in a real-time run:\n"
          + ctx.procs.output(ctl)[-1500:])
    return log


# STATUS counters that count since the controller started (steps alone is the live librectify controller's).
COUNTERS = ("measurements_accepted", "measurements_empty", "rejected_nonfinite", "rejected_implausible",
            "rejected_duplicate", "rejected_out_of_order", "rejected_future", "rejected_mask", "rejected_seq_jump",
            "kinematics_faults", "servo_gaps", "command_step_limited", "rejected_jump", "robot_timeouts",
            "seam_points", "seam_overflows", "seam_unplaced", "path_jumps", "tick_rate_off")


def expect_counters_never_go_back(statuses):
    """One controller's STATUS counters, in the order it sent them, across its take-overs (each a fresh
    librectify controller, whose own counters start at 0 again)."""
    for a, b in zip(statuses, statuses[1:]):
        back = [c for c in COUNTERS if getattr(b, c) < getattr(a, c)]
        check(b.seq < a.seq or not back, "STATUS counters went back (seq %d, tick %d -> seq %d, tick %d): %s"
              % (a.seq, a.tick, b.seq, b.tick, ", ".join("%s %d -> %d" % (c, getattr(a, c), getattr(b, c))
                                                         for c in back)))


def expect_tracking_after(log, tick, what):
    st = [s for s in M.tick_statuses(log) if s.tick >= tick]
    check(st, "%s: no status after tick %d" % (what, tick))
    tracking = [s for s in st if M.STATE.get(s.state) == "TRACKING" and s.robot_link == 1]
    check(tracking, "%s: tracking did not resume after tick %d (states %s)"
          % (what, tick, sorted({M.STATE.get(s.state, s.state) for s in st})))
    return tracking[0].tick


def t_controller_pause(ctx):
    """Real time: the controller is stopped (SIGSTOP) for 3 s at tick ~750 and continued. Before, its
    commands skipped ~700 ticks and the correction moved 3.4x the rate limit in one tick (1.64 mm).
    Expected: the sim holds and reports the timeout; the controller takes the stream that moved on as a
    new one and resumes from the joints the robot holds (within the takeover bound: 15 mm behind along
    the path at 5 mm/s), and the arm lagging its commands while it catches up is not taken for a robot
    not following; no commanded or actual tool step above 0.1 mm; both processes run on; tracking
    resumes; the sim's summary is written."""
    rec = H.Recorder(ctx.lc, ctx.path("pause.lcmlog"))
    ctl = start_controller(ctx)
    sim, js = realtime(ctx, "pause")
    wait_tick(ctx, 750)
    pause(ctl, 3.0)
    log = finish_realtime(ctx, sim, ctl, rec)
    err = ctx.procs.output(ctl)
    check("new robot stream" in err and "joined at tick" in err,
          "the controller did not take the moved-on stream over:\n" + err)
    # Catching up 15 mm, the arm lags the commands by up to ~3 mm while it moves: that is following.
    check("robot not following" not in err, "the catch-up was taken for a robot not following:\n" + err)
    summary = H.load_json(js)
    check(summary["command_timeouts"] >= 1, "the sim reported no command timeout: %s" % summary)
    expect_tool_bounded(log, "controller paused 3 s")
    k = expect_tracking_after(log, 750 + 800, "controller paused 3 s")
    # The states that waited while it was stopped were answered late, and STATUS says so.
    last = M.msgs(log, "RECTIFY_STATUS")[-1]
    check(last.deadline_misses >= 1 and last.worst_lateness_us > 1000000,
          "STATUS after a 3 s pause: deadline_misses %d, worst_lateness_us %d" % (last.deadline_misses,
                                                                                last.worst_lateness_us))
    print("controller paused 3 s: resumed and tracking again at tick %d; summary written; STATUS: %d deadline "
          "misses, worst lateness %.2f s" % (k, last.deadline_misses, last.worst_lateness_us * 1e-6))


def t_sim_restart(ctx):
    """Real time: the sim is stopped (SIGTERM: it writes its summary) at tick ~750 and a new one started (tick 0
    again, the arm at the program start). Before, the controller rejected 997 states as stale and every
    seam sample as out of order, then the tool lurched 1.74 mm. Expected: the first sim's summary is
    written; the controller takes the new robot as a new stream at its start; no commanded or actual tool
    step above 0.1 mm in either run; seam samples are accepted again and tracking resumes."""
    rec = H.Recorder(ctx.lc, ctx.path("restart.lcmlog"))
    ctl = start_controller(ctx)
    sim1, js1 = realtime(ctx, "first")
    wait_tick(ctx, 750)
    ctx.procs.stop(sim1, signal.SIGTERM)
    check(os.path.exists(js1), "the stopped sim wrote no summary")
    time.sleep(0.5)
    sim2, js2 = realtime(ctx, "second", duration=6.0)
    rc = ctx.procs.wait(sim2, 60, "the second rectify-sim")
    check(rc == 0, "the second rectify-sim exited %d: %s" % (rc, ctx.procs.output(sim2)))
    check(ctl.poll() is None, "the controller exited: %s" % ctx.procs.output(ctl))
    ctx.procs.stop(ctl)
    log = rec.finish()
    err = ctx.procs.output(ctl)
    check("new robot stream" in err, "the controller did not take the restarted sim as a new stream:\n" + err)
    check("the robot ticks every" not in err, "the restart was taken for another tick rate:\n" + err)
    expect_tool_bounded(log, "sim restarted", actual=False)
    # The actual tool: within each sim's run (ticks restart at 0, so judge them apart).
    truth = M.msgs(log, "RECTIFY_SIM_TRUTH")
    split = next(i for i in range(1, len(truth)) if truth[i].tick < truth[i - 1].tick)
    for part, name in ((truth[:split], "first sim"), (truth[split:], "second sim")):
        steps = step_sizes([(m.tick, list(m.tool_position)) for m in part])
        k, worst = max(steps, key=lambda x: x[1])
        check(worst <= BOUND_M * ACTUAL_SLACK, "%s: the tool moved %.4f mm in one tick (tick %d)"
              % (name, worst * 1e3, k))
    statuses = M.msgs(log, "RECTIFY_STATUS")
    after = [s for s in statuses if s.tick > 300 and s.seq > 0][-1]
    check(after.measurements_accepted > 0 and M.STATE.get(after.state) == "TRACKING",
          "after the restart: state %s, %d samples accepted" % (M.STATE.get(after.state), after.measurements_accepted))
    print("sim restarted: new stream taken at its start, tool steps within 0.1 mm, tracking (%d samples accepted)"
          % after.measurements_accepted)


def t_sim_guard(ctx):
    """Real time, the sim as the robot: (1) the test sends the sim a JOINT_COMMAND for the current tick 1 rad
    away on every joint (before, the tool moved 6.3 mm in one tick); (2) the sim itself is stopped for
    2 s (before, it then ran 500 ticks without commands and lurched 1.18 mm/tick). Expected: the sim
    follows the bad command only at its limits (actual tool step <= 0.1 mm) and reports it
    (limited_commands >= 1 in its summary); after its own pause it goes on from the wall clock without a
    burst (stalls >= 1, no tool step above the bound); the run completes with its summary."""
    rec = H.Recorder(ctx.lc, ctx.path("guard.lcmlog"))
    ctl = start_controller(ctx)
    sim, js = realtime(ctx, "guard")
    T = H.types()
    st = wait_tick(ctx, 600)
    # The controller answers each state within ~0.1 ms, and the sim applies one command per tick: stop it
    # for a moment, so the forged command is the one the sim hears.
    ctl.send_signal(signal.SIGSTOP)
    bad = T["RECTIFY_JOINT_COMMAND"]()
    bad.n = st.n
    bad.commanded = [q + 1.0 for q in st.position]
    bad.programmed = list(st.position)
    bad.correction = [1.0] * st.n
    bad.seq = M.INJECTED_SEQ
    for k in range(3):
        now = wait_tick(ctx, st.tick + 2 + k)
        bad.tick, bad.utime = now.tick, now.utime
        ctx.lc.publish("RECTIFY_JOINT_COMMAND", bad.encode())
    time.sleep(0.3)
    ctl.send_signal(signal.SIGCONT)
    wait_tick(ctx, 1000)
    pause(sim, 2.0)
    rc = ctx.procs.wait(sim, 60, "rectify-sim")
    check(rc == 0, "rectify-sim exited %d: %s" % (rc, ctx.procs.output(sim)))
    ctx.procs.stop(ctl)
    log = rec.finish()
    summary = H.load_json(js)
    check(summary["limited_commands"] >= 1, "the sim did not report the limited command: %s" % summary)
    check(summary["stalls"] >= 1, "the sim did not report its own stall: %s" % summary)
    act = actual_tool_steps(log)
    k, worst = max(act, key=lambda x: x[1])
    check(worst <= BOUND_M * ACTUAL_SLACK, "the tool moved %.4f mm in one tick (tick %d)" % (worst * 1e3, k))
    last = M.msgs(log, "RECTIFY_STATUS")[-1]
    check(last.robot_timeouts >= 1, "STATUS after the robot's 2 s silence: robot_timeouts %d" % last.robot_timeouts)
    print("sim: 1 rad command followed at its limits (largest tool step %.4f mm), its own 2 s stall taken "
          "without a burst; summary %s" % (worst * 1e3, {k: summary[k] for k in ("limited_commands", "stalls",
                                                                                 "command_timeouts")}))


def _proc_sched(pid):
    """(policy, rt priority, allowed CPUs) of a running process, from /proc."""
    with open("/proc/%d/stat" % pid) as f:
        fields = f.read().rsplit(")", 1)[1].split()
    with open("/proc/%d/status" % pid) as f:
        cpus = next(line.split(":", 1)[1].strip() for line in f if line.startswith("Cpus_allowed_list"))
    return int(fields[38]), int(fields[37]), cpus  # stat fields 41 (policy) and 40 (rt_priority), 1-based


def t_realtime_flags(ctx):
    """Real time with the scheduling flags: the sim with --rt-priority 50 --lock-memory --cpu 0, the
    controller with --rt-priority 40 --cpu 1000 (no such CPU). Expected: where permitted (root here) the
    running processes are SCHED_FIFO at those priorities and the sim on CPU 0, as /proc shows, and the
    sim's summary says what was in effect; where not, each refused part is named on stderr with its
    reason; the bad CPU is named and the controller runs on; the run completes, its summary carries the
    tick lateness, and STATUS the controller's deadline misses, worst lateness and robot timeouts."""
    rec = H.Recorder(ctx.lc, ctx.path("rt.lcmlog"))
    ctl = start_controller(ctx, extra=("--rt-priority", "40", "--cpu", "1000"))
    sim, js = realtime(ctx, "rt", extra_sim=("--rt-priority", "50", "--lock-memory", "--cpu", "0"), duration=4.0)
    wait_tick(ctx, 250)
    root = os.geteuid() == 0
    sim_policy, sim_prio, sim_cpus = _proc_sched(sim.pid)
    ctl_policy, ctl_prio, _ = _proc_sched(ctl.pid)
    log = finish_realtime(ctx, sim, ctl, rec)
    summary = H.load_json(js)
    sim_err, ctl_err = ctx.procs.output(sim), ctx.procs.output(ctl)
    check("--cpu 1000 not applied" in ctl_err, "the controller did not name the bad CPU:\n" + ctl_err)
    check(sim_cpus == "0", "the sim runs on CPUs %s, not 0" % sim_cpus)
    if root:
        check((sim_policy, sim_prio) == (1, 50), "sim: policy %d priority %d, not SCHED_FIFO 50" % (sim_policy,
                                                                                                   sim_prio))
        check((ctl_policy, ctl_prio) == (1, 40), "controller: policy %d priority %d, not SCHED_FIFO 40"
              % (ctl_policy, ctl_prio))
        asan = "built with AddressSanitizer" in sim_err  # the sanitized suite: no mlockall
        check("SCHED_FIFO 50" in summary["realtime"] and ("memory locked" in summary["realtime"]) != asan,
              "the sim's summary: realtime %r; stderr %s" % (summary["realtime"], sim_err))
    else:
        check("--rt-priority 50 not applied" in sim_err, "the sim did not say SCHED_FIFO was refused:\n" + sim_err)
    for key in ("tick_lateness_p99_us", "tick_lateness_max_us", "late_ticks"):
        check(isinstance(summary.get(key), int) and summary[key] >= 0, "the sim's summary: %s = %r"
              % (key, summary.get(key)))
    last = M.msgs(log, "RECTIFY_STATUS")[-1]
    check(0 < last.worst_lateness_us < 10000000 and last.deadline_misses >= 0 and last.robot_timeouts == 0,
          "STATUS: deadline_misses %d, worst_lateness_us %d, robot_timeouts %d"
          % (last.deadline_misses, last.worst_lateness_us, last.robot_timeouts))
    print("real-time flags: sim %s, policy %d priority %d on CPUs %s; controller policy %d priority %d; tick "
          "lateness p99 %d us, max %d us; STATUS deadline misses %d, worst lateness %d us"
          % (summary["realtime"], sim_policy, sim_prio, sim_cpus, ctl_policy, ctl_prio,
             summary["tick_lateness_p99_us"], summary["tick_lateness_max_us"], last.deadline_misses,
             last.worst_lateness_us))


def t_link_down(ctx):
    """Real time, two hosts: rectify-sim here, rectify-controller in a second namespace joined by a veth
    pair (as mp_two_hosts, ttl=1). At tick ~750 both ends of the link go down for 2 s; the multicast routes
    go with them, so every LCM send on either side fails (ENETUNREACH) and nothing crosses. Then the link
    and the routes come back. Expected: neither process exits; each names the failed sends on stderr (at
    once, then at most a line a second, and when sends work again) and counts them in its summary
    (`lcm_send_failures` in the sim's JSON); the sim holds and reports the command timeout; the controller
    reports the robot lost, then takes the stream that moved on as a new one and resumes from the joints
    the robot holds; no commanded or actual tool step above 0.1 mm; tracking resumes."""
    peer = H.PeerHost(ctx.procs)
    rec = H.Recorder(ctx.lc, ctx.path("link.lcmlog"))
    ctl = start_controller(ctx, prefix=peer.prefix(), url=H.url(1))
    sim, js = realtime(ctx, "link", url=H.url(1))
    wait_tick(ctx, 750)
    H._sh(["ip", "link", "set", peer.local_if, "down"])
    peer.run(["ip", "link", "set", peer.peer_if, "down"])
    time.sleep(2.0)
    H._sh(["ip", "link", "set", peer.local_if, "up"])
    peer.run(["ip", "link", "set", peer.peer_if, "up"])
    H._sh(["ip", "route", "replace", "224.0.0.0/4", "dev", peer.local_if])
    peer.run(["ip", "route", "replace", "224.0.0.0/4", "dev", peer.peer_if])
    log = finish_realtime(ctx, sim, ctl, rec)
    summary = H.load_json(js)
    sim_err, ctl_err = ctx.procs.output(sim), ctx.procs.output(ctl)
    for who, err in (("rectify-sim", sim_err), ("rectify-controller", ctl_err)):
        lines = err.splitlines()
        failed = [ln for ln in lines if "LCM send on" in ln and "failed (" in ln]
        again = [ln for ln in lines if "LCM sends work again" in ln]
        check(failed and again, "%s did not say its sends failed and worked again:\n%s" % (who, err))
        check(len(failed) + len(again) <= 4, "%s: %d lines about LCM sends in a 2 s outage (at most one a second):"
              "\n%s" % (who, len(failed) + len(again), err))
    check(summary["lcm_send_failures"] >= 250, "the sim's summary: lcm_send_failures %r over a 2 s outage"
          % summary.get("lcm_send_failures"))
    ctl_out = ctx.procs.output(ctl, "out")
    check("LCM sends lost" in ctl_out and "LCM sends lost 0" not in ctl_out,
          "the controller's summary does not count its lost sends:\n" + ctl_out)
    check(summary["command_timeouts"] >= 1, "the sim reported no command timeout: %s" % summary)
    check("robot lost" in ctl_err and "new robot stream" in ctl_err,
          "the controller did not report the robot lost and take the moved-on stream:\n" + ctl_err)
    expect_tool_bounded(log, "link down 2 s")
    k = expect_tracking_after(log, 750 + 700, "link down 2 s")
    print("link down 2 s: %d LCM sends lost by the sim and named on both sides; tracking again at tick %d"
          % (summary["lcm_send_failures"], k))


def t_commands_lost(ctx):
    """Real time, two hosts as in mp_safety_link_down, the controller with its automatic following bound
    (3 x 0.1 mm per servo period of the 44 ms actuator delay: 3.3 mm). At tick ~750 the controller's host
    routes multicast into a second, empty veth pair for 2 s: its commands and statuses vanish without an
    error, while the robot's states still reach it. Before the watchdog the controller went on commanding
    the program from a robot that stood still, and when its commands came back the first one was 10 mm
    from the tool. Expected: the controller names the robot not following (stderr, summary) and takes it
    over again from its measured joints each time the robot has stood still for the actuator delay
    (11 ticks) with its tool 3.3 mm from the last command; when commands come back, the first is within
    3.3 mm + one step (0.1 mm) of the tool, the sim follows it at its own limits (actual tool steps
    <= 0.1 mm); neither process exits; tracking resumes."""
    bound = 3 * 1e-4 * 11
    peer = H.PeerHost(ctx.procs)
    rec = H.Recorder(ctx.lc, ctx.path("lost.lcmlog"))
    ctl = start_controller(ctx, prefix=peer.prefix(), url=H.url(1))
    sim, js = realtime(ctx, "lost", url=H.url(1))
    wait_tick(ctx, 750)
    peer.run(["ip", "link", "add", "mp-void0", "type", "veth", "peer", "name", "mp-void1"])
    peer.run(["ip", "link", "set", "mp-void0", "up"])
    peer.run(["ip", "link", "set", "mp-void1", "up"])
    peer.run(["ip", "route", "replace", "224.0.0.0/4", "dev", "mp-void0"])
    time.sleep(2.0)
    peer.run(["ip", "route", "replace", "224.0.0.0/4", "dev", peer.peer_if])
    log = finish_realtime(ctx, sim, ctl, rec)
    summary = H.load_json(js)
    ctl_err, ctl_out = ctx.procs.output(ctl), ctx.procs.output(ctl, "out")
    check("robot not following" in ctl_err, "the controller did not name the robot not following:\n" + ctl_err)
    times = [int(w) for w in ctl_out.split("not following ")[-1].split()[:1]] if "not following " in ctl_out else []
    check(times and times[0] >= 2 and "(bound 3.300 mm)" in ctl_out,
          "the controller's summary: not following %s (a 2 s outage at 5 mm/s, the automatic bound 3.3 mm: "
          "more than once)\n%s" % (times, ctl_out))
    check(summary["command_timeouts"] >= 1, "the sim reported no command timeout: %s" % summary)
    cmd = commanded_tool_steps(log)
    k, worst, how = max(cmd, key=lambda x: x[1])
    check(worst <= bound + BOUND_M * ACTUAL_SLACK, "the commanded tool moved %.4f mm in one step (tick %d, %s); "
          "the watchdog bounds it to %.2f mm + one step" % (worst * 1e3, k, how, bound * 1e3))
    act = actual_tool_steps(log)
    ka, worst_a = max(act, key=lambda x: x[1])
    check(worst_a <= BOUND_M * ACTUAL_SLACK, "the tool moved %.4f mm in one tick (tick %d)" % (worst_a * 1e3, ka))
    k_track = expect_tracking_after(log, 750 + 700, "commands lost 2 s")
    print("commands lost 2 s one way: not following %d times; largest commanded step %.4f mm (tick %d, %s), "
          "actual %.4f mm; tracking again at tick %d" % (times[0], worst * 1e3, k, how, worst_a * 1e3, k_track))


def t_params_survive_takeover(ctx):
    """Real time: the operator turns rectification off by PARAMS (seq 1, enable false) at tick ~300, then
    the controller is paused 1 s (SIGSTOP) at tick ~600, so the stream moves on and it takes the robot
    over afresh. Before, the take-over built librectify from the file's settings again: rectification came
    back on, unasked. Expected: the take-over happens ("joined at tick"), and every STATUS after the
    PARAMS was applied says enabled = false, the take-over's included."""
    T = H.types()
    P = T["RECTIFY_PARAMS"]
    rec = H.Recorder(ctx.lc, ctx.path("off.lcmlog"))
    ctl = start_controller(ctx)
    sim, js = realtime(ctx, "off", duration=6.0)
    st = wait_tick(ctx, 300)
    m = P()
    m.utime, m.seq, m.enable, m.mode = st.utime, 1, False, P.MODE_PI
    m.kp = [0.0] * 6
    m.ki = [0.1 * 25.0] * 6
    ctx.lc.publish("RECTIFY_PARAMS", m.encode())
    wait_tick(ctx, 600)
    pause(ctl, 1.0)
    log = finish_realtime(ctx, sim, ctl, rec)
    err = ctx.procs.output(ctl)
    check("params seq 1 applied (enable 0" in err, "the PARAMS was not applied:\n" + err)
    joined = [int(ln.split("joined at tick ")[1].split(",")[0]) for ln in err.splitlines() if "joined at tick" in ln]
    check(len(joined) >= 2, "the controller did not take the moved-on stream over:\n" + err)
    statuses = M.tick_statuses(log)
    off = [s for s in statuses if s.tick > 350]
    after = [s for s in off if s.tick >= joined[-1]]
    check(after, "no STATUS after the take-over at tick %d" % joined[-1])
    on = [s.tick for s in off if s.enabled]
    check(not on, "rectification on again after the PARAMS turned it off, at ticks %s (take-over at tick %d)"
          % (on[:5], joined[-1]))
    print("PARAMS enable false kept through the take-over at tick %d (%d statuses after it, all disabled)"
          % (joined[-1], len(after)))


def commands_by_tick(log):
    """tick -> the distinct (seq, commanded joints) sent for it on JOINT_COMMAND (more than one: two
    controllers answered the same state)."""
    out = {}
    for m in M.msgs(log, "RECTIFY_JOINT_COMMAND"):
        out.setdefault(m.tick, set()).add((m.seq, tuple(m.commanded)))
    return out


def t_second_controller(ctx):
    """Real time: a second rectify-controller (ki 0.4 where the first runs 0.1) is started at tick ~750
    while the first commands the robot, on the same channels. Before, both answered every state; the sim
    followed whichever command came first each tick, jumping between the two streams (commands up to
    0.68 mm from the last, 731 followed only at the robot's limits, the true RMS 3x the clean run's),
    and no process said a word. Expected: the second hears the first's commands while it locks onto the
    robot and stands by before its own first command: it names the other controller on stderr, its
    STATUS says ROBOT_STANDBY with foreign_commands > 0, and the channel carries one command per tick
    (a first answer more than a servo period late could let the second send one or two; then both stand
    back and one takes the robot). At tick ~1300 the first is killed (SIGKILL): the second, the only one
    left, commands the robot (taking it over once it has heard no other command for its wait, 50-100
    states), and tracks it; the commanded and actual tool steps stay within the bound throughout."""
    rec = H.Recorder(ctx.lc, ctx.path("second.lcmlog"))
    first = start_controller(ctx)
    sim, js = realtime(ctx, "second")
    wait_tick(ctx, 750)
    second = ctx.procs.start("controller2", [ctx.args.controller, "-s", M.SCENARIO, "--lcm-url", ctx.url, "--ki",
                                             "0.4"])
    standby = H.wait_for_message(ctx.lc, "RECTIFY_STATUS", 20, lambda m: m.robot_link == ROBOT_STANDBY)
    check(standby is not None, "the second controller did not stand by:\n" + ctx.procs.output(second))
    wait_tick(ctx, 1300)
    killed_at = wait_tick(ctx, 0).tick
    first.kill()
    first.wait()
    rc = ctx.procs.wait(sim, 60, "rectify-sim")
    check(rc == 0, "rectify-sim exited %d: %s" % (rc, ctx.procs.output(sim)))
    check(second.poll() is None, "the second controller exited: %s" % ctx.procs.output(second))
    ctx.procs.stop(second)
    log = rec.finish()
    err, out = ctx.procs.output(second), ctx.procs.output(second, "out")
    check("another controller commands this robot on RECTIFY_JOINT_COMMAND" in err and "standing by" in err,
          "the second controller did not name the first:\n" + err)
    check(standby.foreign_commands > 0 and "another controller" in standby.last_error,
          "the stand-by STATUS: foreign_commands %d, last_error %r" % (standby.foreign_commands, standby.last_error))
    summary = H.load_json(js)
    by_tick = commands_by_tick(log)
    two = sorted(k for k, v in by_tick.items() if len(v) > 1)
    check(len(two) <= 3 and summary["conflicting_commands"] <= 3,
          "ticks with two commands (both controllers commanded): %s; the sim: %d conflicting"
          % (two[:10], summary["conflicting_commands"]))
    took = [int(ln.split("took the robot over at tick ")[1].split()[0]) for ln in err.splitlines()
            if "took the robot over at tick " in ln]
    check(took, "the second controller never took the robot over:\n" + err)
    if not two:  # the usual case: it never commanded while the first lived
        check(summary["conflicting_commands"] == 0, "the sim saw conflicting commands: %s" % summary)
        check(len(took) == 1 and took[0] > killed_at, "the second controller took over at %s (the first killed at "
              "tick %d):\n%s" % (took, killed_at, err))
        check(summary["command_timeouts"] >= 1, "the sim reported no command timeout: %s" % summary)
    expect_tool_bounded(log, "a second controller, then the first killed")
    k = expect_tracking_after(log, max(took[-1], killed_at + 100), "the second controller, alone")
    heard = int(err.split("a command for tick ")[1].split()[0])
    print("second controller: stood by on hearing the first's command for tick %d (%d ticks with two commands), took "
          "the robot over at tick %s (the first killed at %d), tracking at tick %d"
          % (heard, len(two), took, killed_at, k))


def t_two_controllers_at_once(ctx):
    """Real time: two rectify-controllers (ki 0.1 and 0.2) wait for the robot, then the sim starts: both
    lock onto its stream at the same tick and both command it. Their commands are the same message
    until the first seam sample (a controller takes a bit-identical command for its own: harmless), and
    differ after it. Before, both commanded the robot to the end. Expected: each hears the other's
    commands once they differ and stands back; the sim names the conflicting commands of those ticks;
    the one whose random wait ends first takes the robot over and commands it alone (the other hears it
    and stands by again), so after the first 250 ticks every tick has one command; bounded; tracking.
    When the sim ends, both report the robot lost, the one standing by too."""
    rec = H.Recorder(ctx.lc, ctx.path("both.lcmlog"))
    a = start_controller(ctx)
    b = ctx.procs.start("controller2", [ctx.args.controller, "-s", M.SCENARIO, "--lcm-url", ctx.url, "--ki", "0.2"])
    check(H.wait_for_message(ctx.lc, "RECTIFY_STATUS", 20, lambda m: m.seq > 3) is not None, "no hello STATUS")
    time.sleep(1.0)  # both have said they are there
    sim, js = realtime(ctx, "both", duration=6.0)
    rc = ctx.procs.wait(sim, 60, "rectify-sim")
    check(rc == 0, "rectify-sim exited %d: %s" % (rc, ctx.procs.output(sim)))
    time.sleep(1.5)  # the robot gone: both say so, the one standing by too (it used to stay "standing by")
    for p in (a, b):
        check(p.poll() is None, "a controller exited: %s" % ctx.procs.output(p))
        ctx.procs.stop(p)
    log = rec.finish()
    errs = [ctx.procs.output(p) for p in (a, b)]
    end_tick = H.load_json(js)["ticks"] - 1
    said = [["robot lost: no joint state for 500 ms after tick %d" % end_tick in e,
             "robot lost while standing by: no joint state for 500 ms after tick %d" % end_tick in e] for e in errs]
    check(sorted(said) == [[False, True], [True, False]],
          "when the sim ended (tick %d), not one controller reported the robot lost and the other the robot lost"
          " while standing by:\n%s\n----\n%s" % ((end_tick,) + tuple(errs)))
    took = [[int(ln.split("took the robot over at tick ")[1].split()[0]) for ln in e.splitlines()
             if "took the robot over at tick " in ln] for e in errs]
    check(all("standing by" in e for e in errs), "not both stood back:\n%s\n----\n%s" % tuple(errs))
    check(any(took), "neither took the robot over:\n%s\n----\n%s" % tuple(errs))
    last = max(t for ts in took for t in ts)
    by_tick = commands_by_tick(log)
    two = sorted(k for k, v in by_tick.items() if len(v) > 1)
    check(two and max(two) <= 250, "ticks with two commands: %s (expected a few, before tick 250)" % two[:20])
    summary = H.load_json(js)
    check(summary["conflicting_commands"] >= 1, "the sim did not name the conflicting commands: %s" % summary)
    expect_tool_bounded(log, "two controllers at once")
    k = expect_tracking_after(log, last, "two controllers at once")
    print("two controllers at once: %d ticks with two commands (the sim counted %d conflicting), the robot taken "
          "over at ticks %s, tracking at tick %d" % (len(two), summary["conflicting_commands"], took, k))



def t_stalling_controller(ctx):
    """Real time: a controller commands the robot in bursts, as one that stalls on a loaded machine does
    (tests/mp/stalling_controller.py: of every 8 states it answers the first 4 late, with the 5th: 20 ms
    without a command). A rectify-controller is started beside it 6 times, one after another. Before, one
    that locked onto the robot (its second state) within such a silence commanded it before the late
    answers came (under load, 2 of 2 sanitized runs of mp_safety_second_controller: the robot's command
    jumped 0.18 mm, from the other controller's to where the robot was). Expected: it listens for other
    controllers for 40 ms of robot ticks before taking the robot over from its measured joints, so each
    of the 6 hears the stalling one, names it and stands by, and none sends a command. (The robot holds
    still while the program runs on: after ~6 s a newcomer would be refused the take-over and send
    nothing anyway, so all must stand by before tick 1000.)"""
    rec = H.Recorder(ctx.lc, ctx.path("stalling.lcmlog"))
    script = os.path.join(os.path.dirname(os.path.abspath(__file__)), "stalling_controller.py")
    stalling = ctx.procs.start("stalling", [sys.executable, script, "--url", ctx.url, "--python-dir",
                                            ctx.args.python_dir, "--period", "8", "--hold", "4"])
    sim, js = realtime(ctx, "stalling", duration=30.0)
    wait_tick(ctx, 50)
    errs = []
    for i in range(6):
        c = ctx.procs.start("controller%d" % i, [ctx.args.controller, "-s", M.SCENARIO, "--lcm-url", ctx.url])
        standby = H.wait_for_message(ctx.lc, "RECTIFY_STATUS", 20, lambda m: m.robot_link == ROBOT_STANDBY)
        check(standby is not None, "controller %d did not stand by:\n%s" % (i, ctx.procs.output(c)))
        check(c.poll() is None, "controller %d exited: %s" % (i, ctx.procs.output(c)))
        ctx.procs.stop(c)
        errs.append(ctx.procs.output(c))
    check(stalling.poll() is None, "the stalling controller exited: %s" % ctx.procs.output(stalling))
    ctx.procs.stop(stalling)
    ctx.procs.stop(sim)
    log = rec.finish()
    cmds = M.msgs(log, "RECTIFY_JOINT_COMMAND")
    ours = [(c.tick, c.seq) for c in cmds if c.seq < STALLING_SEQ0]
    check(len(cmds) > len(ours), "no command of the stalling controller in the log")
    check(not ours, "a rectify-controller commanded the robot beside the stalling one (tick, seq): %s" % ours[:10])
    for i, e in enumerate(errs):
        check("another controller commands this robot" in e and "standing by" in e and "joined at tick" not in e,
              "controller %d did not stand by without taking the robot over:\n%s" % (i, e))
    heard = [int(e.split("at tick ")[1].split(";")[0].split()[0]) for e in errs]
    check(max(heard) < 1000, "the last stood by at tick %d: too late to tell (ticks %s)" % (max(heard), heard))
    print("stalling controller beside: %d rectify-controllers, none commanded, each stood by (at ticks %s)"
          % (len(errs), heard))


def t_refused_states(ctx):
    """Real time: in the sim's last ticks something starts sending JOINT_STATEs the controller refuses (3
    joints, non-finite joints: a faulty bridge or a forger) at 20 Hz, and goes on for 1.6 s after the sim
    has ended, then also the sim's last state again (a bridge re-sending what it last had). Before, each
    of these counted as a sign of the robot: the robot was never reported lost while they came, and a
    locked controller sent no STATUS at all, so consumers kept its last one, LOCKED and tracking.
    Expected: while locked, a STATUS every ~100 ms (the last tick's, the refusals counted in it); the robot
    reported lost (ROBOT_LOST, robot_timeouts, "no new joint state accepted for 500 ms (N refused, M the
    last one again)") while they still come; the controller runs on."""
    T = H.types()
    ctl = start_controller(ctx)
    sim, js = realtime(ctx, "refused", duration=3.0)
    first = wait_tick(ctx, 740)  # of 750
    statuses = []

    def on_status(ch, data):
        statuses.append((time.monotonic(), T["RECTIFY_STATUS"].decode(data)))

    latest = [first]

    def on_state(ch, data):
        m = T["RECTIFY_JOINT_STATE"].decode(data)
        if m.seq != M.INJECTED_SEQ:
            latest[0] = m

    sub = ctx.lc.subscribe("RECTIFY_STATUS", on_status)
    sub_state = ctx.lc.subscribe("RECTIFY_JOINT_STATE", on_state)
    sent, t0 = 0, time.monotonic()
    while time.monotonic() - t0 < 2.0:
        m = T["RECTIFY_JOINT_STATE"]()
        m.utime, m.tick, m.seq = first.utime, first.tick, M.INJECTED_SEQ
        if sent % 3 == 2 and latest[0].tick >= 749:  # the sim has ended: its last state again, as it was
            m = latest[0]
        elif sent % 2:
            m.n, m.names, m.position, m.velocity = 3, list(first.names[:3]), [0.0] * 3, [0.0] * 3
        else:
            m.n, m.names, m.velocity = first.n, list(first.names), [0.0] * first.n
            m.position = [float("nan")] * first.n
        ctx.lc.publish("RECTIFY_JOINT_STATE", m.encode())
        sent += 1
        give_up = time.monotonic() + 0.05
        while time.monotonic() < give_up:
            ctx.lc.handle_timeout(5)
    injecting_until = time.monotonic()
    ctx.lc.unsubscribe(sub)
    ctx.lc.unsubscribe(sub_state)
    rc = ctx.procs.wait(sim, 30, "rectify-sim")
    check(rc == 0, "rectify-sim exited %d: %s" % (rc, ctx.procs.output(sim)))
    check(ctl.poll() is None, "the controller exited: %s" % ctx.procs.output(ctl))
    ctx.procs.stop(ctl)
    err = ctx.procs.output(ctl)
    end_tick = H.load_json(js)["ticks"] - 1
    refused = lambda s: s.rejected_wrong_length + s.rejected_nonfinite  # noqa: E731
    # Locked after the sim's last state: the same tick's STATUS again, the refusals counted.
    last_answered = [s for _, s in statuses if s.tick == end_tick and s.robot_link == ROBOT_LOCKED]
    check(len(last_answered) >= 2 and refused(last_answered[-1]) > refused(last_answered[0]),
          "locked, no STATUS counted the refused states after the last tick (%d statuses of tick %d)"
          % (len(last_answered), end_tick))
    lost = [(t, s) for t, s in statuses if s.robot_link == ROBOT_LOST]
    check(lost and lost[0][0] < injecting_until - 0.3 and lost[0][1].robot_timeouts >= 1,
          "the robot was not reported lost while refused states came (%d ROBOT_LOST statuses)" % len(lost))
    said = "robot lost: no new joint state accepted for 500 ms ("
    check(said in err and " refused, " in err and " the last one again) after tick %d" % end_tick in err and
          said in lost[0][1].last_error,
          "the controller did not say the robot was lost with only refused states:\n%s\nlast_error: %s"
          % (err[-1500:], lost[0][1].last_error))
    gaps = [b[0] - a[0] for a, b in zip(statuses, statuses[1:]) if a[1].tick == end_tick]
    print("%d states refused or repeated (3 joints, non-finite, the sim's last again) from tick %d: locked, %d STATUS of the last tick (largest "
          "gap %.0f ms); ROBOT_LOST %.2f s before they stopped: %s"
          % (sent, first.tick, len(last_answered), 1e3 * max(gaps or [0.0]), injecting_until - lost[0][0],
             lost[0][1].last_error))



def t_path_distance_jumps(ctx):
    """Bridge mode with the seam model, the sensor 35 mm ahead (short_look_ahead.toml): the robot's path
    distance in ROBOT_STATE jumps, once 1 km ahead for 10 ticks (a glitch a seam sample falls in), once 50
    mm back from then on (a robot that resets it, a second pass). Before, the seam model placed the sample
    taken in the glitch at 1 km and from then on took every later one for stale (all unplaced), or after
    the reset evaluated the old points, while it still said TRACKING: the true error rose to a max of
    0.25 mm (glitch) and 0.21 mm (reset), against 0.034 mm in the clean run, unsaid. Expected: each jump
    named (stderr, STATUS last_error: "path distance went from ... a new path for the seam model, taken
    over afresh"), the robot taken over again from the command in effect, tracking again, the true error
    below 0.1 mm, and no commanded step (from the last command, take-overs included) or actual tool step
    above the bound."""
    scenario = os.path.join(M.HERE, "short_look_ahead.toml")
    r = subprocess.run([ctx.args.controller, "-s", scenario, "--print-config"], capture_output=True, text=True,
                       timeout=30)
    check(r.returncode == 0, "--print-config exited %d: %s" % (r.returncode, r.stderr))
    cfg, cfg_off = ctx.path("controller.toml"), ctx.path("controller-watchdog-off.toml")
    with open(cfg, "w") as f:
        f.write(r.stdout)
    check("max_following_error_m = -1\n" in r.stdout, "--print-config has no max_following_error_m = -1")
    with open(cfg_off, "w") as f:  # the following watchdog off: no following bound to judge the robot by
        f.write(r.stdout.replace("max_following_error_m = -1\n", "max_following_error_m = 0\n"))
    for label, jump_m, at_s, ticks, config in (("glitch", 1000.0, 1.5, 10, cfg), ("reset", -0.05, 1.5, 0, cfg),
                                               ("glitch-watchdog-off", 1000.0, 1.5, 10, cfg_off)):
        run = M.lockstep_logged(ctx, label, scenario=scenario, ctl_mode=["--config", config, "--exit-when-idle-s", "1"],
                                sim_args=["--fault-path-distance-m", str(jump_m), "--fault-path-distance-at-s",
                                          str(at_s), "--fault-path-distance-ticks", str(ticks)])
        err = ctx.procs.output(run.ctl)
        check("path distance went from" in err and "a new path for the seam model, taken over afresh" in err,
              "%s: the controller did not name the path distance's jump:\n%s" % (label, err[-1500:]))
        errors = [s.last_error for s in M.msgs(run.log, "RECTIFY_STATUS") if "path distance went from" in s.last_error]
        check(errors, "%s: no STATUS names the jump" % label)
        last = M.msgs(run.log, "RECTIFY_STATUS")[-1]
        check(last.path_jumps >= 1 and last.seam_points > 100, "%s: STATUS path_jumps %d, seam_points %d"
              % (label, last.path_jumps, last.seam_points))
        jump_tick = int(at_s * 250)
        k = expect_tracking_after(run.log, jump_tick + 250 * (ticks > 0), "path distance " + label)
        # The robot follows throughout: a take-over afresh resumes from the command in effect (before, from
        # the measured joints, which lag it: 0.19 mm back in one step).
        expect_tool_bounded(run.log, "path distance " + label, from_last=True)
        check(run.summary["max_true_mm"] < 0.1, "path distance %s: the true error reached %.4f mm (the clean run: "
              "0.034 mm)" % (label, run.summary["max_true_mm"]))
        print("path distance %s (%+g m at %.1f s, %s): named, taken over afresh, tracking again at tick %d; true "
              "RMS %.4f mm, max %.4f mm; %s" % (label, jump_m, at_s, "%d tick(s)" % ticks if ticks else "from then on",
                                               k, run.summary["rms_true_mm"], run.summary["max_true_mm"], errors[0]))


def t_tick_rate(ctx):
    """Lockstep: the cell's clock runs at half the simulated time (--fault-clock-rate 0.5), so the robot's
    states come 2 ms apart on its clock, as from a robot ticking at 500 Hz where servo_rate_hz says 250.
    RobotLink allows each state's time stamp 2 ms of jitter, so every state passed; librectify and the
    program count configured periods. Before, nothing named it: TRACKING throughout. Expected: the
    period measured over ~1 s of ticks named ("the robot ticks every 2.000 ms ... not every 4.000 ms"),
    on stderr and in STATUS last_error; the correction faded out (enabled 0, within the per-step bound);
    the controller answering every state to the end. In a second run the clock is wrong only until 4 s,
    and PARAMS enable=1 comes at tick 500: applied, but rectification stays off until the rate is right,
    then resumes and tracks again. A clock 3 % fast (within the 5 % tolerance) is not named."""
    T = H.types()
    P = T["RECTIFY_PARAMS"]

    def enable_at_tick_500(ctx, run):
        """PARAMS enable=1 (the scenario's gains) while the rate is off: applied, rectification stays off."""
        lc, sent = ctx.lc, []

        def on_state(ch, data):
            js = T["RECTIFY_JOINT_STATE"].decode(data)
            if js.tick >= 500 and not sent:
                m = P()
                m.utime, m.seq, m.enable, m.mode = js.utime, 1, True, P.MODE_PI
                m.kp, m.ki = [0.0] * 6, [0.1 * 25.0] * 6
                lc.publish("RECTIFY_PARAMS", m.encode())
                sent.append(js.tick)

        sub = lc.subscribe("RECTIFY_JOINT_STATE", on_state)
        try:
            while run.sim.poll() is None and not sent:
                lc.handle_timeout(20)
        finally:
            lc.unsubscribe(sub)

    results = []
    for label, rate, until_s in (("half", 0.5, None), ("half-until-4s", 0.5, 4.0), ("drift3pct", 1.03, None)):
        sim_args = ["--fault-clock-rate", str(rate)] + (["--fault-clock-rate-until-s", str(until_s)] if until_s else [])
        # In the first run a second sensor's samples come too, each refused: they must not hide the tick rate.
        during = enable_at_tick_500 if until_s else (
            _second_sensor(T, [], 100, lambda last: [0.0] * 6, own_seq=10 ** 6) if rate == 0.5 else None)
        run = M.lockstep_logged(ctx, label, sim_args=sim_args, during=during)
        M.expect_clean_lockstep(run)
        err = ctx.procs.output(run.ctl)
        out = ctx.procs.output(run.ctl, "out")
        statuses = M.tick_statuses(run.log)
        named = [s for s in statuses if "the robot ticks every" in s.last_error]
        expect_tool_bounded(run.log, "clock rate %g" % rate)
        if rate == 1.03:
            check("the robot ticks every" not in err and not named and all(s.enabled for s in statuses),
                  "a clock 3 %% fast was taken for another tick rate:\n%s" % err[-1500:])
            check(" 0 judged off (more than 5 %" in out, "the summary does not say every window was right:\n" + out)
            check(statuses[-1].tick_rate_off == 0 and abs(statuses[-1].robot_period_us - 4000 * 1.03) < 1,
                  "3 %% fast: STATUS robot_period_us %g, tick_rate_off %d" % (statuses[-1].robot_period_us,
                                                                            statuses[-1].tick_rate_off))
            results.append("3 %% fast: not named, enabled throughout, true RMS %.4f mm" % run.summary["rms_true_mm"])
            continue
        check("the robot ticks every 2.000 ms" in err and "not every 4.000 ms (servo_rate_hz 250)" in err,
              "%s: the controller did not name the robot's tick rate:\n%s" % (label, err[-1500:]))
        check(named, "%s: no STATUS names the tick rate" % label)
        first = named[0].tick
        check(first <= 260, "%s: named only at tick %d (a window is 250 ticks)" % (label, first))
        check(not named[0].enabled, "%s: rectification not disabled once named (tick %d)" % (label, first))
        check(named[0].robot_period_us == 2000.0 and named[0].tick_rate_off >= 1,
              "%s: STATUS robot_period_us %g, tick_rate_off %d" % (label, named[0].robot_period_us,
                                                                    named[0].tick_rate_off))
        ticks = {s.tick for s in statuses}
        check(max(ticks) >= 2490, "%s: the controller stopped answering at tick %d" % (label, max(ticks)))
        if until_s is None:
            check(all(not s.enabled for s in statuses if s.tick >= first), "%s: enabled again while the rate "
                  "is still off" % label)
            check(any(M.STATE.get(s.state) == "DISABLED" for s in statuses if s.tick > first + 300),
                  "%s: the correction did not fade out: states %s" % (label, sorted({M.STATE.get(s.state)
                                                                                    for s in statuses})))
            # The 50 ticks after each window's naming take far less than the 2 s an error of its own is
            # shown for (lockstep: ~0.25 ms a tick; 40 ms a tick would still do).
            named_ticks = sorted({s.tick for s in named})
            after = [s for s in statuses if any(0 <= s.tick - t < 50 for t in named_ticks if t % 250 == 0)]
            shown = sum("the robot ticks every" in s.last_error for s in after)
            check(statuses[-1].rejected_other_sensor > 100 and after and shown == len(after),
                  "%s: another sensor's refusals (%d) hid the tick rate: named in %d of %d STATUS of the 50 ticks"
                  " after each window" % (label, statuses[-1].rejected_other_sensor, shown, len(after)))
            results.append("2 ms a tick: named at tick %d, faded out (%s); still named in %d of %d STATUS beside %d "
                           "refused samples of another sensor" % (first, named[0].last_error, shown, len(after),
                                                                  statuses[-1].rejected_other_sensor))
        else:
            check("ticks every 4.000 ms again (servo_rate_hz 250): rectification resumes" in err,
                  "%s: resuming not named:\n%s" % (label, err[-1500:]))
            check("params seq 1 applied (enable 1" in err and "rectification stays off while the robot ticks at "
                  "another rate" in err, "%s: PARAMS enable=1 while off not applied as such:\n%s" % (label, err[-1500:]))
            check(not any(s.enabled for s in statuses if first <= s.tick < int(until_s * 250)),
                  "%s: enabled again while the rate was still off (PARAMS enable=1 at tick 500)" % label)
            k = expect_tracking_after(run.log, int(until_s * 250) + 250, label)
            check(statuses[-1].enabled and statuses[-1].robot_period_us == 4000.0,
                  "%s: at the end enabled %d, robot_period_us %g" % (label, statuses[-1].enabled,
                                                                   statuses[-1].robot_period_us))
            results.append("2 ms a tick until 4 s: named at tick %d, tracking again at tick %d" % (first, k))
    print("; ".join(results))


CLOCK_STEP_ATTEMPTS = 4
VM_STALL_US = 20000  # a tick started this late: the machine, not the processes, stood still (5 servo periods)


def t_clock_step(ctx):
    """Real time: the cell's clock steps (an NTP step) by +1 s, then in a second run by -1 s, at 3 s
    (tick 750): every time stamp of the robot's states and the sensor's samples after it is off by that
    much. The controller refuses the first state (its time stamp disagrees with its tick) and takes the
    re-timed stream as new. Before, it resumed from the measured joints, which lag the command in effect
    while the arm moves: its first command was 0.17 mm back from the last, and only the sim's guard held
    the tool (followed at the robot's limits). Expected: it resumes from its last command (the robot
    follows it); every command within the bound of the last; the sim never has to limit a command (judged
    on a run the machine did not stall, if one of CLOCK_STEP_ATTEMPTS was); tracking again."""
    for step_ms in (1000, -1000):
        for attempt in range(1, CLOCK_STEP_ATTEMPTS + 1):
            label = "clock%+d-%d" % (step_ms, attempt)
            rec = H.Recorder(ctx.lc, ctx.path(label + ".lcmlog"))
            ctl = start_controller(ctx)
            sim, js = realtime(ctx, label, extra_sim=["--fault-clock-step-ms", str(step_ms),
                                                      "--fault-clock-step-at-s", "3"], duration=6.0)
            log = finish_realtime(ctx, sim, ctl, rec)
            err = ctx.procs.output(ctl)
            check("refused: time stamp disagrees with the tick" in err and "resuming from its last command" in err,
                  "clock %+d ms: the controller did not take the re-timed stream over from its last command:\n%s"
                  % (step_ms, err))
            summary = H.load_json(js)
            # This VM stops now and then for up to tens of ms: commands that came too late for their ticks
            # (missed deadlines; the first tick's is always one) leave the sim on the last one in time, and
            # the next one it takes is that many ticks' motion from it (0.02 mm each here): beyond the bound
            # after five. Such a run says nothing of the clock.
            stalled = (summary["missed_deadlines"] > 1 or summary["stalls"] > 0
                       or summary["tick_lateness_max_us"] > VM_STALL_US)
            if summary["limited_commands"] == 0 or not stalled or attempt == CLOCK_STEP_ATTEMPTS:
                break
            print("NOTE: clock %+d ms, attempt %d: the machine stalled (missed deadlines %d, stalls %d, a tick up to"
                  " %d us late, load average %s) and the sim limited %d commands: once more"
                  % (step_ms, attempt, summary["missed_deadlines"], summary["stalls"],
                     summary["tick_lateness_max_us"], M._loadavg(), summary["limited_commands"]))
        if summary["limited_commands"] and stalled:
            # Every attempt stalled: the sim's limits are the late commands' (see above). What the clock could
            # break is still judged, on the controller's own stream: each command within the bound of its
            # last one, the first after the re-timed stream included (below, from_last).
            print("NOTE: clock %+d ms: all %d attempts stalled; the sim's %d limited commands are not judged"
                  % (step_ms, CLOCK_STEP_ATTEMPTS, summary["limited_commands"]))
        else:
            check(summary["limited_commands"] == 0, "clock %+d ms: the sim had to limit %d commands: %s"
                  % (step_ms, summary["limited_commands"], ctx.procs.output(sim)))
        # One controller, a robot that follows it throughout: every command, the first after the re-timed
        # stream too, is measured from the last one (a resume from the lagging measured joints would not be).
        expect_tool_bounded(log, "clock stepped %+d ms" % step_ms, from_last=True)
        k = expect_tracking_after(log, 760, "clock stepped %+d ms" % step_ms)
        print("clock stepped %+d ms at tick 750: re-timed stream taken over from the last command, %s, tracking at "
              "tick %d" % (step_ms, "the sim's limits not judged (stalled)" if summary["limited_commands"]
                           else "no command limited by the sim", k))


def _second_sensor(T, sent, start_tick, offset_of, own_seq=None, stop_tick=None):
    """A `during` for lockstep(): a second seam sensor (sensor_id INJECTED_SENSOR_ID) on the sim's
    channel, from `start_tick` to `stop_tick`, a sample at every 10th state, captured 40 ms before it,
    each appended to `sent` as (tick, seq). Its seq is one past the sim's latest (so librectify's ordering
    would take it), or its own from `own_seq` on. offset_of(the sim's latest sample or None) gives its
    offset; None: send nothing."""
    last_seam = [None]
    follow = own_seq is None
    own_seq = [own_seq or 0]

    def on_seam(ch, data):
        m = T["RECTIFY_SEAM_OFFSET"].decode(data)
        if m.sensor_id != M.INJECTED_SENSOR_ID:
            last_seam[0] = m

    def on_state(ch, data):
        js = T["RECTIFY_JOINT_STATE"].decode(data)
        if js.tick < start_tick or js.tick % 10 != 5 or (stop_tick is not None and js.tick >= stop_tick):
            return
        offset = offset_of(last_seam[0])
        if offset is None:
            return
        m = T["RECTIFY_SEAM_OFFSET"]()
        m.utime = js.utime - 40000
        m.seq = last_seam[0].seq + 1 if follow else own_seq[0]
        own_seq[0] += 1
        m.offset = offset
        m.valid_mask = m.AXIS_Y | m.AXIS_Z
        m.quality = 0.9
        m.sensor_id = M.INJECTED_SENSOR_ID
        lc[0].publish("RECTIFY_SEAM_OFFSET", m.encode())
        sent.append((js.tick, m.seq))

    lc = [None]

    def during(ctx, run):
        lc[0] = ctx.lc
        subs = [ctx.lc.subscribe("RECTIFY_SEAM_OFFSET", on_seam), ctx.lc.subscribe("RECTIFY_JOINT_STATE", on_state)]
        try:
            while run.sim.poll() is None:
                ctx.lc.handle_timeout(20)
        finally:
            for sub in subs:
                ctx.lc.unsubscribe(sub)

    return during


def t_second_sensor(ctx):
    """A second seam sensor on the sim's channel, from tick 600 to 2500 (of 2752): a plausible sample (the sim's
    latest lateral error + 1 mm) half-way between the sim's, its seq one past the sim's latest, so that
    librectify's ordering (seq and capture time only) would take it and the sim's next one would look like
    a duplicate. Before, the correction followed a mix of both. Expected: the controller follows the sensor
    of the first accepted sample ('rectify-sim laser', named on stderr), refuses every sample of the other
    and counts it (STATUS rejected_other_sensor = all sent, no other rejection), and every command is
    bit-identical to the clean run's; summary and CSV identical to rectify-run's. Then one that speaks
    before the sim's sensor (from tick 5, its own seq), with the controller told the sim sensor's name
    (--seam-sensor-id): refused from the start, the same results."""
    ref, ref_csv = M.inprocess(ctx, "inprocess")
    clean = M.lockstep_logged(ctx, "clean")
    T = H.types()
    sent = []

    def plus_1mm(last):
        return None if last is None else [0.0, last.offset[1] + 0.001, last.offset[2], 0, 0, 0]

    # It stops 250 ticks before the end, so that every sample it sent has reached the controller.
    during = _second_sensor(T, sent, 600, plus_1mm, stop_tick=2500)

    run = M.lockstep_logged(ctx, "second_sensor", during=during)
    check(len(sent) > 100, "the second sensor sent only %d samples" % len(sent))
    last = last_status(run.log)
    check(last.rejected_other_sensor == len(sent),
          "rejected_other_sensor = %d, the second sensor sent %d" % (last.rejected_other_sensor, len(sent)))
    others = {k: getattr(last, k) for k in ("rejected_nonfinite", "rejected_implausible", "rejected_duplicate",
                                            "rejected_out_of_order", "rejected_future", "rejected_mask",
                                            "rejected_seq_jump", "rejected_jump")}
    check(not any(others.values()), "other rejections: %s (last_error %r)" % (others, last.last_error))
    check("sensor 'mp-test injection'" in last.last_error and "following sensor 'rectify-sim laser'"
          in last.last_error, "last_error %r does not name both sensors" % last.last_error)
    out = ctx.procs.output(run.ctl, "out")
    err = ctx.procs.output(run.ctl)
    check("following seam sensor 'rectify-sim laser'" in err, "stderr does not name the sensor followed:\n%s" % err)
    check("samples of other sensors refused %d; sensor changes 0" % last.rejected_other_sensor in out,
          "summary line:\n%s" % out)
    a, b = M.msgs(clean.log, "RECTIFY_JOINT_COMMAND"), M.msgs(run.log, "RECTIFY_JOINT_COMMAND")
    check([(c.tick, list(c.commanded)) for c in a] == [(c.tick, list(c.commanded)) for c in b],
          "the commands differ from the clean run's: the second sensor had an effect")
    M.expect_identical_to(run, ref, ref_csv, "lockstep with a second sensor")
    print("second sensor: %d samples sent, %d refused as another sensor's, commands bit-identical to the clean run"
          % (len(sent), last.rejected_other_sensor))

    # One that speaks first (from tick 5, its own seq, 1 mm off) would take the lock; with the sensor's
    # name given (--seam-sensor-id) it is refused from the start.
    early = []
    first = _second_sensor(T, early, 0, lambda last: [0.0, 0.001, 0, 0, 0, 0], own_seq=0, stop_tick=2500)

    pinned = M.lockstep_logged(ctx, "pinned", during=first, ctl_args=["--seam-sensor-id", "rectify-sim laser"])
    check(early and early[0][0] < 30, "the early sensor did not speak before the sim's first sample: %s"
          % early[:3])
    last = last_status(pinned.log)
    check(last.rejected_other_sensor == len(early), "pinned: rejected_other_sensor = %d, the early sensor sent %d"
          % (last.rejected_other_sensor, len(early)))
    check("following seam sensor 'rectify-sim laser' only (as configured)" in ctx.procs.output(pinned.ctl),
          "stderr does not say the sensor is pinned:\n%s" % ctx.procs.output(pinned.ctl))
    b = M.msgs(pinned.log, "RECTIFY_JOINT_COMMAND")
    check([(c.tick, list(c.commanded)) for c in a] == [(c.tick, list(c.commanded)) for c in b],
          "pinned: the commands differ from the clean run's: the early sensor had an effect")
    M.expect_identical_to(pinned, ref, ref_csv, "lockstep with an early sensor, the sensor pinned")
    print("early sensor (from tick %d), sensor pinned: %d samples refused, commands bit-identical to the clean run"
          % (early[0][0], last.rejected_other_sensor))


def t_sensor_replaced(ctx):
    """The sim's sensor stops at 3 s (--fault-sensor-stop-s 3); another one ('mp-test injection', lateral
    error 0, its own seq) reports from tick 100 on. Expected: its samples are refused while the sim's
    sensor is live and while the correction it drove fades out, and none once the sim's sensor has had no
    sample accepted for the ramp-out span (ramp-out after 1 s + ramp 1 s = 500 servo steps) and is LOST;
    from then on the controller tracks on the new sensor (TRACKING again), says so on stderr, and every
    step stays within the per-tick bound."""
    stop_s = 3.0
    T = H.types()
    sent = []
    during = _second_sensor(T, sent, 100, lambda last: [0.0] * 6, own_seq=10 ** 6)

    run = M.lockstep_logged(ctx, "sensor_replaced", sim_args=["--fault-sensor-stop-s", str(stop_s)], during=during)
    st = M.tick_statuses(run.log)
    seam = [m for m in M.msgs(run.log, "RECTIFY_SEAM_OFFSET") if m.sensor_id != M.INJECTED_SENSOR_ID]
    last_cap = seam[-1].utime
    # Which sample each step had last: its capture time, from the sensor age.
    cap = [s.utime - s.sensor_age_us if s.sensor_age_us >= 0 else None for s in st]
    k_last = next((k for k, c in enumerate(cap) if c == last_cap), None)
    check(k_last is not None, "the sim's last sample (captured %d) was never the controller's latest" % last_cap)
    first_new = next((k for k in range(k_last, len(st)) if cap[k] != last_cap), None)
    check(first_new is not None, "no sample of the new sensor was ever accepted (last_error %r)" % st[-1].last_error)
    gap = st[first_new].tick - st[k_last].tick
    # Let in after 500 steps, taken with its second sample after that (its first sets librectify's re-sync
    # of the new seq); the upper bound only says "soon", a few samples later.
    check(500 <= gap <= 700, "the new sensor was taken %d servo steps after the old one's last accepted sample"
          " (tick %d -> %d); expected 500 and a few samples more" % (gap, st[k_last].tick, st[first_new].tick))
    check(M.STATE[st[first_new - 1].state] == "LOST", "state before the new sensor %s, expected LOST"
          % M.STATE[st[first_new - 1].state])
    # Refused while the sim's sensor was live and its correction faded, none from 500 steps after its last.
    open_from = st[k_last].tick + 500
    at_open = next(s.rejected_other_sensor for s in st if s.tick >= open_from)
    check(at_open > 100, "only %d samples of the new sensor refused before the lock opened" % at_open)
    later = sorted({s.rejected_other_sensor for s in st if s.tick >= open_from})
    check(later == [at_open], "samples of the new sensor refused after the lock opened at tick %d: %s"
          % (open_from, later))
    check("TRACKING" in [M.STATE[s.state] for s in st[first_new:]], "no TRACKING on the new sensor")
    err = ctx.procs.output(run.ctl)
    check("seam sensor 'rectify-sim laser' had no sample with a measured axis for %d servo steps, its correction"
          " faded out: following sensor 'mp-test injection'" % gap in err,
          "stderr does not name the change of sensor (after %d steps):\n%s" % (gap, err))
    expect_tool_bounded(run.log, "sensor replaced")
    print("sim's sensor stopped (last capture %.3f s); the new one taken %d steps after its last accepted sample,"
          " %d of its samples refused before" % (last_cap * 1e-6, gap, at_open))


TESTS = {
    "mp_safety_stray_first_state": t_stray_first_state,
    "mp_safety_duplicated_states": t_duplicated_states,
    "mp_safety_forged_states": t_forged_states_and_samples,
    "mp_safety_params": t_params,
    "mp_safety_malformed": t_malformed,
    "mp_safety_flood": t_flood,
    "mp_safety_controller_pause": t_controller_pause,
    "mp_safety_sim_restart": t_sim_restart,
    "mp_safety_sim_guard": t_sim_guard,
    "mp_safety_realtime_flags": t_realtime_flags,
    "mp_safety_link_down": t_link_down,
    "mp_safety_commands_lost": t_commands_lost,
    "mp_safety_params_survive_takeover": t_params_survive_takeover,
    "mp_safety_second_controller": t_second_controller,
    "mp_safety_two_controllers_at_once": t_two_controllers_at_once,
    "mp_safety_stalling_controller": t_stalling_controller,
    "mp_safety_clock_step": t_clock_step,
    "mp_safety_second_sensor": t_second_sensor,
    "mp_safety_sensor_replaced": t_sensor_replaced,
    "mp_safety_refused_states": t_refused_states,
    "mp_safety_path_distance_jumps": t_path_distance_jumps,
    "mp_safety_tick_rate": t_tick_rate,
}

if __name__ == "__main__":
    M.TESTS.clear()
    M.TESTS.update(TESTS)
    sys.exit(M.main())
