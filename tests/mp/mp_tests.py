#!/usr/bin/env python3
"""Multi-process tests of rectify-sim + rectify-controller over LCM (issue 4).

Each test runs the real processes inside network namespaces it makes itself
(see mp_harness.py) and checks one stated behaviour; `--list` shows them,
the docstrings below say what each asserts and why its bounds are what they
are. mp_logger_records_everything records with lcm-logger; the fault tests
record with the harness's own Recorder (same log format, no queue limit),
and first check that it holds every message rectify-sim says it published.
Outputs, logs and the command lines used are kept in the work directory.
Exit status: 0 pass, 1 fail, 77 skip (namespaces not permitted).

    mp_tests.py --build <build dir> <test name> [--workdir DIR]
"""

import argparse
import math
import os
import re
import shutil
import signal
import subprocess
import sys
import time
import traceback

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
sys.dont_write_bytecode = True
import mp_harness as H  # noqa: E402
from mp_harness import check  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
SCENARIO = os.path.join(HERE, "short.toml")
SEED = 11           # sensor noise and invalid frames of every run here
SERVO_DT_S = 0.004  # 250 Hz (short.toml)

# librectify settings in effect (ControllerSettings defaults, not overridden by short.toml).
STALE_US, RAMP_AFTER_US, RAMP_DURATION_US = 300000, 1000000, 1000000
JOINT_RATE_RAD_S = 0.5

STATE = {0: "WAITING", 1: "TRACKING", 2: "STALE", 3: "RAMP_OUT", 4: "LOST", 5: "DISABLED", 6: "KINEMATICS_FAULT",
         7: "SERVO_GAP"}


class Ctx:
    def __init__(self, args):
        self.args = args
        self.workdir = args.workdir
        self.procs = H.Procs(self.workdir)
        self._lc = None
        self.url = H.url(0)

    @property
    def lc(self):
        if self._lc is None:  # the harness's LCM: probes, injection, Recorder (hence the big buffer)
            self._lc = H.lcm_module().LCM(H.recv_buf_url(self.url))
        return self._lc

    def path(self, name):
        return os.path.join(self.workdir, name)


# ------------------------------------------------------------------ runs

def inprocess(ctx, label, seed=SEED, scenario=SCENARIO):
    """rectify-run: the same scenario in one process, no LCM. Returns (summary, csv path)."""
    js, csv = ctx.path(label + ".json"), ctx.path(label + ".csv")
    p = ctx.procs.start(label, [ctx.args.run, "-q", "-s", scenario, "--seed", str(seed), "--summary-json", js,
                                "--csv", csv])
    rc = ctx.procs.wait(p, 60, "rectify-run")
    check(rc == 0, "rectify-run exited %d: %s" % (rc, ctx.procs.output(p)))
    return H.load_json(js), csv


class Run:
    pass


def lockstep(ctx, label, seed=SEED, sim_args=(), ctl_args=(), log=None, during=None, ctl_prefix=(), url=None,
             sim_timeout=60, before_sim=None, ctl_mode=None, ctl_env=None, scenario=SCENARIO):
    """A lockstep run: rectify-controller --exit-at-end, then rectify-sim --mode lockstep, optionally
    recorded (log="lcm-logger": the lcm-logger executable; log="recorder": the harness's Recorder),
    `before_sim(ctx, run)` called once the controller is up and before the sim starts, and
    `during(ctx, run)` called while the sim runs. `ctl_mode`: the controller's mode arguments instead of
    scenario mode (`-s <scenario> --exit-at-end`), e.g. bridge mode's `--config FILE --exit-when-idle-s 1`.
    `ctl_env`: the controller's environment (default: ours)."""
    url = url or ctx.url
    r = Run()
    r.json, r.csv = ctx.path(label + ".sim.json"), ctx.path(label + ".sim.csv")
    logger = None
    if log == "lcm-logger":
        logger = H.Logger(ctx.procs, ctx.lc, ctx.path(label + ".lcmlog"), url, ctx.args.logger)
    elif log == "recorder":
        logger = H.Recorder(ctx.lc, ctx.path(label + ".lcmlog"))
    elif log:
        raise ValueError(log)
    r.ctl = ctx.procs.start(label + ".controller", list(ctl_prefix) + [
        ctx.args.controller] + (list(ctl_mode) if ctl_mode else ["-s", scenario, "--exit-at-end"]) +
        ["--lcm-url", url] + list(ctl_args), env=ctl_env)
    if before_sim:
        check(H.wait_for_message(ctx.lc, "RECTIFY_STATUS", 20) is not None, "the controller sent no status")
        before_sim(ctx, r)
    r.sim = ctx.procs.start(label + ".sim", [
        ctx.args.sim, "-s", scenario, "--lcm-url", url, "--mode", "lockstep", "--seed", str(seed),
        "--summary-json", r.json, "--csv", r.csv] + list(sim_args))
    if during:
        during(ctx, r)
    rc = ctx.procs.wait(r.sim, sim_timeout, "rectify-sim")
    check(rc == 0, "rectify-sim exited %d:\n%s" % (rc, ctx.procs.output(r.sim)))
    rc = ctx.procs.wait(r.ctl, 20, "rectify-controller --exit-at-end")
    check(rc == 0, "rectify-controller exited %d:\n%s" % (rc, ctx.procs.output(r.ctl)))
    r.summary = H.load_json(r.json)
    r.log = (logger.stop() if log == "lcm-logger" else logger.finish()) if logger else None
    return r


def lockstep_logged(ctx, label, **kw):
    """lockstep(log="recorder"), and the record must be complete (see log_incomplete)."""
    r = lockstep(ctx, label, log="recorder", **kw)
    expect_complete_log(r)
    return r


def msgs(log, channel):
    """The decoded messages of a channel (malformed ones a test injected, kept as bytes, left out)."""
    return [m for _, m in log.get(channel, []) if not isinstance(m, (bytes, bytearray))]


def tick_statuses(log):
    """The controller's per-tick statuses (not the hello ones sent before the first joint state)."""
    return [s for s in msgs(log, "RECTIFY_STATUS") if s.steps > 0]


def expect_identical_to(run, ref_summary, ref_csv, what):
    d = H.compare_summaries(run.summary, ref_summary, what, "rectify-run (one process)")
    check(not d, d)
    d = H.compare_csv(run.csv, ref_csv, what, "rectify-run")
    check(not d, d)


def expect_clean_lockstep(run):
    s = run.summary
    check(s["missed_deadlines"] == 0 and s["command_timeouts"] == 0 and s["rejected_commands"] == 0,
          "lockstep run had missed deadlines / timeouts / rejected commands: %s" % s)


# ----------------------------------------------------------------- tests

def t_lockstep_matches_in_process(ctx):
    """A lockstep run over LCM (two processes, loopback multicast in a private namespace) gives exactly the
    numbers of rectify-run (one process) with the same scenario and seed: every summary value equal as a
    double (the JSON has 17 significant digits, so it round-trips), and every row of the per-tick CSV equal
    on the columns both fill. Noise, quantisation, latency and invalid frames are on, so this is not
    trivially true: it holds because LCM carries doubles bit-exactly and the sim/controller pair makes the
    same calls in the same order as the in-process loop."""
    ref, ref_csv = inprocess(ctx, "inprocess")
    check(ref["samples_measured"] > 200 and ref["samples_invalid"] > 0 and ref["rms_measured_mm"] > 0.03,
          "the reference run is not the noisy run this test needs: %s" % ref)
    run = lockstep(ctx, "lockstep")
    expect_clean_lockstep(run)
    expect_identical_to(run, ref, ref_csv, "rectify-sim+rectify-controller (lockstep)")
    print("identical: rms_measured %.17g mm, max_measured %.17g mm, rms_true %.17g mm, max_true %.17g mm, "
          "%d measured + %d invalid samples, %d ticks" % (ref["rms_measured_mm"], ref["max_measured_mm"],
                                                         ref["rms_true_mm"], ref["max_true_mm"],
                                                         ref["samples_measured"], ref["samples_invalid"], ref["ticks"]))


def t_bridge_matches_in_process(ctx):
    """Bridge mode: rectify-sim plays the robot's program and streams ROBOT_STATE (measured and programmed
    joints); rectify-controller runs from a controller configuration alone (robot, sensor, gains:
    `rectify-controller -s short.toml --print-config`, which holds no seam, speed or taught path) and
    answers it. Expected: the same numbers as the in-process run, bit for bit (summary and per-tick CSV),
    as the scenario-mode lockstep run gives: the controller needs nothing of the seam."""
    ref, ref_csv = inprocess(ctx, "inprocess")
    cfg = ctx.path("controller.toml")
    r = subprocess.run([ctx.args.controller, "-s", SCENARIO, "--print-config"], capture_output=True, text=True,
                       timeout=30)
    check(r.returncode == 0, "--print-config exited %d: %s" % (r.returncode, r.stderr))
    for word in ("[seam]", "[program]", "speed", "d1_m", "d2_m"):
        check(word not in r.stdout, "the controller configuration mentions %r:\n%s" % (word, r.stdout))
    with open(cfg, "w") as f:
        f.write(r.stdout)
    run = lockstep(ctx, "bridge", ctl_mode=["--config", cfg, "--exit-when-idle-s", "1"])
    expect_clean_lockstep(run)
    check(run.summary["robot_state_published"] >= run.summary["ticks"], "the sim published no ROBOT_STATE")
    expect_identical_to(run, ref, ref_csv, "bridge-mode lockstep")
    err = ctx.procs.output(run.ctl)
    check("following seam sensor 'rectify-sim laser' only (as configured)" in err,
          "the bridge-mode controller does not follow the simulated laser only:\n%s" % err[-1500:])
    print("bridge mode: %d ticks, summary and per-tick CSV identical to rectify-run (true RMS %.4f mm); the "
          "controller's configuration has no seam or program and pins the simulated laser"
          % (run.summary["ticks"], run.summary["rms_true_mm"]))


def t_bridge_seam_model_matches_in_process(ctx):
    """Bridge mode with the seam model and the sensor 35 mm ahead (short_look_ahead.toml): the robot streams
    its path distance in ROBOT_STATE, the in-process run takes it from program playback; the controller
    configuration carries the look-ahead and the seam model's settings and nothing of the seam. Expected:
    bit for bit the in-process run (summary and per-tick CSV), and that run tracks the whole seam."""
    scenario = os.path.join(HERE, "short_look_ahead.toml")
    ref, ref_csv = inprocess(ctx, "inprocess", scenario=scenario)
    check(ref["max_true_mm"] < 0.15, "the in-process seam-model run does not track: %s" % ref)
    cfg = ctx.path("controller.toml")
    r = subprocess.run([ctx.args.controller, "-s", scenario, "--print-config"], capture_output=True, text=True,
                       timeout=30)
    check(r.returncode == 0, "--print-config exited %d: %s" % (r.returncode, r.stderr))
    for word in ("[seam]", "[program]", "d1_m"):
        check(word not in r.stdout, "the controller configuration mentions %r:\n%s" % (word, r.stdout))
    for word in ("mode = 'seam'", "look_ahead_m = 0.035", "seam_fit_length_m"):
        check(word in r.stdout, "the controller configuration lacks %r:\n%s" % (word, r.stdout))
    with open(cfg, "w") as f:
        f.write(r.stdout)
    run = lockstep(ctx, "bridge", ctl_mode=["--config", cfg, "--exit-when-idle-s", "1"], scenario=scenario)
    expect_clean_lockstep(run)
    expect_identical_to(run, ref, ref_csv, "bridge-mode lockstep, seam model")
    print("bridge mode, seam model 35 mm ahead: %d ticks identical to rectify-run (true RMS %.4f mm, max %.4f mm)"
          % (run.summary["ticks"], run.summary["rms_true_mm"], run.summary["max_true_mm"]))


def t_two_hosts(ctx):
    """Two hosts: rectify-sim in the test's namespace, rectify-controller in a second one, joined only by a
    veth pair (10.213.76.1/30 <-> .2/30, inside these namespaces); multicast routed over the veth on both
    sides, ttl=1, the controller's loopback down. Asserts: (1) with ttl=0 nothing crosses (the sim sees no
    controller and gives up: exit 3), so the two really are separate hosts; (2) with ttl=1 a full lockstep
    run completes with results identical to rectify-run (as mp_lockstep_matches_in_process); (3) the
    traffic went over the veth: at least one packet per tick each way."""
    peer = H.PeerHost(ctx.procs)
    # (1) ttl=0: nothing leaves a host.
    ctl0 = ctx.procs.start("ttl0.controller", peer.prefix() + [ctx.args.controller, "-q", "-s", SCENARIO,
                                                               "--lcm-url", H.url(0)])
    sim0 = ctx.procs.start("ttl0.sim", [ctx.args.sim, "-q", "-s", SCENARIO, "--lcm-url", H.url(0), "--mode",
                                        "lockstep", "--wait-controller-s", "1.5"])
    rc = ctx.procs.wait(sim0, 30, "rectify-sim, ttl=0 across hosts")
    ctx.procs.stop(ctl0)
    check(rc == 3 and "no controller status" in ctx.procs.output(sim0),
          "with ttl=0 the sim must not see the controller in the other namespace (expected exit 3, got %d): %s"
          % (rc, ctx.procs.output(sim0)))
    # (2) ttl=1: the run.
    ref, ref_csv = inprocess(ctx, "inprocess")
    rx0, tx0 = H.iface_stats(peer.local_if)
    prx0, ptx0 = H.iface_stats(peer.peer_if, peer.pid)
    run = lockstep(ctx, "two_hosts", ctl_prefix=peer.prefix(), url=H.url(1))
    expect_clean_lockstep(run)
    expect_identical_to(run, ref, ref_csv, "sim | veth | controller (lockstep, ttl=1)")
    # (3) over the link.
    rx1, tx1 = H.iface_stats(peer.local_if)
    prx1, ptx1 = H.iface_stats(peer.peer_if, peer.pid)
    ticks = run.summary["ticks"]
    check(tx1 - tx0 >= 2 * ticks and prx1 - prx0 >= 2 * ticks,
          "sim side sent %d packets, controller side received %d over the veth; expected >= %d (state + truth "
          "per tick)" % (tx1 - tx0, prx1 - prx0, 2 * ticks))
    check(ptx1 - ptx0 >= 2 * ticks and rx1 - rx0 >= 2 * ticks,
          "controller side sent %d packets, sim side received %d over the veth; expected >= %d (command + "
          "status per tick)" % (ptx1 - ptx0, rx1 - rx0, 2 * ticks))
    print("two hosts: identical to rectify-run; veth sim->controller %d packets, controller->sim %d packets"
          % (prx1 - prx0, rx1 - rx0))


def _contiguous(seqs):
    return seqs == list(range(len(seqs)))


INJECTED_SENSOR_ID = "mp-test injection"
INJECTED_SEQ = 10 ** 9
# A forged sample under the sim's own sensor_id (one the controller follows) is known by its quality:
# negative, "not reported", which the sim never sends.
INJECTED_QUALITY = -0.125


def injected_by_test(m):
    """Messages a test put on the bus itself."""
    return (getattr(m, "sensor_id", None) == INJECTED_SENSOR_ID or getattr(m, "seq", None) == INJECTED_SEQ
            or getattr(m, "quality", None) == INJECTED_QUALITY)


def log_incomplete(run):
    """'' if the log holds every message rectify-sim says it published (seq contiguous from 0 on the
    sim's channels and on the commands, counts equal to its JSON), else what is missing."""
    s, log = run.summary, run.log
    for name, key in (("RECTIFY_SEAM_OFFSET", "seam_published"), ("RECTIFY_JOINT_STATE", "state_published"),
                      ("RECTIFY_SIM_TRUTH", "truth_published")):
        ms = [m for m in msgs(log, name) if not injected_by_test(m)]
        if len(ms) != s[key]:
            return "%s: %d messages in the log, rectify-sim published %d (%s)" % (name, len(ms), s[key], key)
    for name in ("RECTIFY_JOINT_STATE", "RECTIFY_SIM_TRUTH", "RECTIFY_JOINT_COMMAND", "RECTIFY_STATUS"):
        seqs = [m.seq for m in msgs(log, name) if not injected_by_test(m)]
        if not seqs or not _contiguous(seqs):
            gaps = [(a, b) for a, b in zip(seqs, seqs[1:]) if b != a + 1][:5]
            return "%s: seq not contiguous from 0 (%d messages, first breaks %s)" % (name, len(seqs), gaps)
    return ""


def udp_note():
    u = H.udp_counters()
    return ("UDP counters of this namespace: InDatagrams %d, InErrors %d, RcvbufErrors %d (socket receive "
            "buffer overflows)" % (u["InDatagrams"], u["InErrors"], u["RcvbufErrors"]))


def expect_complete_log(run):
    d = log_incomplete(run)
    check(not d, "the recorded messages are not what rectify-sim says it published: %s; %s" % (d, udp_note()))


# The lockstep pace of each attempt of t_logger_records_everything: flat out
# first, then as rectify-sim's --help advises while lcm-logger records.
LOGGER_ATTEMPT_MAX_RTF = (None, 5, 2, 1)
LOGGER_ATTEMPTS = len(LOGGER_ATTEMPT_MAX_RTF)


def _loadavg():
    with open("/proc/loadavg") as f:
        return " ".join(f.read().split()[:3])


def _only_losses(run):
    """True if the log differs from what was published only by missing messages."""
    published = {"RECTIFY_SEAM_OFFSET": run.summary["seam_published"],
                 "RECTIFY_JOINT_STATE": run.summary["state_published"],
                 "RECTIFY_SIM_TRUTH": run.summary["truth_published"]}
    for name in ("RECTIFY_SEAM_OFFSET", "RECTIFY_JOINT_STATE", "RECTIFY_SIM_TRUTH", "RECTIFY_JOINT_COMMAND",
                 "RECTIFY_STATUS"):
        seqs = [m.seq for m in msgs(run.log, name)]
        if any(b <= a for a, b in zip(seqs, seqs[1:])) or (seqs and seqs[0] < 0):
            return False
        if name in published and (len(seqs) > published[name] or (seqs and seqs[-1] >= published[name])):
            return False
    return True


def t_logger_records_everything(ctx):
    """lcm-logger records a lockstep run completely: on each channel (SEAM_OFFSET, JOINT_STATE, SIM_TRUTH,
    JOINT_COMMAND, STATUS) the seq numbers in the log are 0, 1, 2, ... in order, with no gap and no
    repeat; the counts equal what rectify-sim says it published (seam_published, state_published,
    truth_published in its JSON); the only re-published state is the first (the controller trusts a robot
    only once a second state confirms it); there is exactly one JOINT_COMMAND per tick, ticks 0..ticks-1 in order;
    the per-tick STATUS messages are one per tick too, and the controller's counters add up (nothing
    rejected; samples accepted + empty frames = samples received).

    lcm-logger (LCM 1.5.3) silently drops messages when its dispatch falls 30 messages behind (see
    mp_harness.Logger), which a lockstep run at ~17x real time provokes when other jobs load the CPUs.
    If a log shows exactly that pattern and nothing else (only messages missing; every recorded seq
    valid, in order, none repeated), the run is repeated, up to LOGGER_ATTEMPTS runs in all, paced by
    rectify-sim --max-rtf (LOGGER_ATTEMPT_MAX_RTF) as a user recording a run would; any other defect
    fails at once. If the last attempt, at real time, still shows only that pattern, a run recorded by
    the harness's own recorder (no queue limit) must be complete, and the test is skipped (exit 77):
    rectify published everything, but that lcm-logger keeps up could not be shown on this machine."""
    for attempt in range(1, LOGGER_ATTEMPTS + 1):
        max_rtf = LOGGER_ATTEMPT_MAX_RTF[attempt - 1]
        run = lockstep(ctx, "logged-%d" % attempt, log="lcm-logger",
                       sim_args=() if max_rtf is None else ("--max-rtf", str(max_rtf)))
        expect_clean_lockstep(run)
        d = log_incomplete(run)
        if not d or not _only_losses(run) or attempt == LOGGER_ATTEMPTS:
            break
        print("NOTE: attempt %d: lcm-logger lost messages (%s; %s; load average %s): the pattern of LCM's "
              "subscription queue overflowing in the logger; running again at --max-rtf %s"
              % (attempt, d, udp_note(), _loadavg(), LOGGER_ATTEMPT_MAX_RTF[attempt]))
    if d and _only_losses(run):
        # lcm-logger fell behind in every attempt, at real time too (a VM whose vCPUs the host takes away
        # for tens of ms). Whether rectify published everything is still shown, by a run recorded with
        # the harness's own recorder (no queue limit); whether lcm-logger keeps up cannot be, here, now.
        missed = d
        again = lockstep_logged(ctx, "recorded")
        raise H.TestSkipped("lcm-logger lost messages in all %d attempts (the last: %s; %s; load average %s), "
                            "the pattern of LCM's 30-message subscription queue overflowing in it; a run recorded "
                            "by the harness's own recorder has every message rectify-sim published (%d states, "
                            "%d samples): rectify is complete, lcm-logger could not keep up on this machine now"
                            % (LOGGER_ATTEMPTS, missed, udp_note(), _loadavg(), again.summary["state_published"],
                               again.summary["seam_published"]))
    s, log = run.summary, run.log
    seam, state, truth = (msgs(log, c) for c in ("RECTIFY_SEAM_OFFSET", "RECTIFY_JOINT_STATE", "RECTIFY_SIM_TRUTH"))
    cmd, status = msgs(log, "RECTIFY_JOINT_COMMAND"), msgs(log, "RECTIFY_STATUS")
    for name, ms in (("SEAM_OFFSET", seam), ("JOINT_STATE", state), ("SIM_TRUTH", truth),
                     ("JOINT_COMMAND", cmd), ("STATUS", status)):
        seqs = [m.seq for m in ms]
        check(len(seqs) > 0, "no %s messages in the log" % name)
        if not _contiguous(seqs):
            gaps = [(a, b) for a, b in zip(seqs, seqs[1:]) if b != a + 1][:5]
            hint = ""
            if _only_losses(run):
                hint = (" -- only messages are missing, in every attempt: lcm-logger fell behind (LCM's 30-message "
                        "subscription queue; %s; load average %s), not necessarily a rectify fault"
                        % (udp_note(), _loadavg()))
            raise H.TestFailure("%s: seq not contiguous from 0 (first %s, %d messages, first breaks %s)%s"
                                % (name, seqs[0], len(seqs), gaps, hint))
    for name, ms, key in (("SEAM_OFFSET", seam, "seam_published"), ("JOINT_STATE", state, "state_published"),
                          ("SIM_TRUTH", truth, "truth_published")):
        check(len(ms) == s[key], "%s: %d in the log, rectify-sim published %d (%s)" % (name, len(ms), s[key], key))
    ticks = s["ticks"]
    # The one re-publish: the first state, which the controller must hear twice before it trusts a robot.
    check(s["state_published"] == ticks + 1, "a clean lockstep run should re-publish only its first state: %d "
          "states for %d ticks" % (s["state_published"], ticks))
    state = state[1:] if len(state) > 1 and state[0].tick == state[1].tick == 0 else state
    check([m.tick for m in cmd] == list(range(ticks)),
          "JOINT_COMMAND: %d commands (ticks %s..%s), expected exactly one per tick for %d ticks"
          % (len(cmd), cmd[0].tick, cmd[-1].tick, ticks))
    check([m.tick for m in truth] == list(range(ticks)) and [m.tick for m in state] == list(range(ticks)),
          "SIM_TRUTH / JOINT_STATE ticks are not 0..%d" % (ticks - 1))
    per_tick = tick_statuses(log)
    check([m.tick for m in per_tick] == list(range(ticks)) and [m.steps for m in per_tick] == list(range(1, ticks + 1)),
          "STATUS: expected one per tick with steps 1..%d, got %d" % (ticks, len(per_tick)))
    last = per_tick[-1]
    rejected = sum(getattr(last, k) for k in ("rejected_nonfinite", "rejected_implausible", "rejected_duplicate",
                                               "rejected_out_of_order", "rejected_future", "rejected_mask"))
    check(rejected == 0, "a clean run rejected %d seam samples: %s" % (rejected, last.last_error))
    # measurements_accepted does not include the empty (invalid) frames, which are counted apart
    # (librectify's stats; rectify_status_t.lcm's comment says "including empty ones": see the report).
    check(last.measurements_accepted + last.measurements_empty == len(seam),
          "controller accepted %d seam samples + %d empty ones, %d were sent"
          % (last.measurements_accepted, last.measurements_empty, len(seam)))
    print("log: %d seam, %d state, %d truth, %d command, %d status messages; all seq contiguous; counts match"
          % (len(seam), len(state), len(truth), len(cmd), len(status)))


def t_fault_sensor_stop(ctx):
    """The seam stream stops at t = 4 s (--fault-sensor-stop-s 4). The controller's status must go
    TRACKING -> STALE -> RAMP_OUT -> LOST and stay LOST, each at the age of the last sample the
    controller had (stale after 300 ms, ramp-out after 1 s, lost 1 s later: the scenario defaults);
    the controller names each change on stderr (an operator sees tracking end);
    in STALE and RAMP_OUT the integral is frozen (exactly the value of the last TRACKING tick; in LOST
    it is 0, as librectify starts afresh once faded out); in STALE the
    task correction is held exactly; in RAMP_OUT it fades monotonically to 0 with no step larger than
    0.6 % of the held correction per tick (the C1 smoothstep fade over 1 s = 250 ticks has a largest
    slope of 1.5 / 250 = 0.6 % per tick; a jump would be 100 %); in LOST it is exactly 0 and the command
    is the programmed path."""
    stop_s = 4.0
    run = lockstep_logged(ctx, "sensor_stop", sim_args=["--fault-sensor-stop-s", str(stop_s)])
    expect_clean_lockstep(run)
    seam = msgs(run.log, "RECTIFY_SEAM_OFFSET")
    last_cap = seam[-1].utime
    check(stop_s * 1e6 - 2 * 40000 <= last_cap < stop_s * 1e6,
          "last seam sample captured at %.3f s; the stream should stop just before %.1f s" % (last_cap * 1e-6, stop_s))
    st = tick_statuses(run.log)
    states = [STATE[s.state] for s in st]
    runs = [states[0]] + [b for a, b in zip(states, states[1:]) if b != a]
    first_tracking = runs.index("TRACKING") if "TRACKING" in runs else -1
    check(runs[first_tracking:] == ["TRACKING", "STALE", "RAMP_OUT", "LOST"],
          "state sequence (collapsed) %s; expected ... TRACKING, STALE, RAMP_OUT, LOST" % runs)
    k_stale = states.index("STALE")
    k_ramp, k_lost = states.index("RAMP_OUT"), states.index("LOST")
    err = ctx.procs.output(run.ctl)
    for a, b, k in (("TRACKING", "STALE", k_stale), ("STALE", "RAMP_OUT", k_ramp), ("RAMP_OUT", "LOST", k_lost)):
        line = "tracking state %s -> %s at tick %d" % (a, b, st[k].tick)
        check(line in err, "the controller's stderr lacks %r:\n%s" % (line, err))
    k_last_tracking = k_stale - 1
    for k in range(k_last_tracking, len(st)):
        age = st[k].sensor_age_us
        check(age == st[k].utime - last_cap,
              "tick %d: sensor age %d us, expected utime - last capture = %d us" % (st[k].tick, age,
                                                                                  st[k].utime - last_cap))
        expect = "TRACKING" if age <= STALE_US else "STALE" if age <= RAMP_AFTER_US else \
            "RAMP_OUT" if age < RAMP_AFTER_US + RAMP_DURATION_US else "LOST"
        check(states[k] == expect, "tick %d: state %s at sensor age %d us, expected %s" % (st[k].tick, states[k],
                                                                                       age, expect))
    held_i, held_c = list(st[k_last_tracking].integral), list(st[k_last_tracking].task_correction)
    check(abs(held_c[1]) > 50e-6, "held lateral correction %.4f mm is too small for this test to mean anything"
          % (held_c[1] * 1e3))
    # The status of the first LOST tick still shows the integral the step started with; the
    # reset to 0 happens at the end of that step.
    for s in st[k_stale:k_lost + 1]:
        check(list(s.integral) == held_i, "tick %d (%s): integral %s changed from the frozen %s"
              % (s.tick, STATE[s.state], list(s.integral), held_i))
    for s in st[k_lost + 1:]:  # faded out: librectify starts afresh (bumpless when data returns)
        check(all(v == 0.0 for v in s.integral), "tick %d (LOST): integral %s, expected reset to 0"
              % (s.tick, list(s.integral)))
    for s in st[k_stale:k_ramp]:
        check(list(s.task_correction) == held_c, "tick %d (STALE): correction %s, expected held %s"
              % (s.tick, list(s.task_correction), held_c))
    max_frac = 1.5 * SERVO_DT_S * 1e6 / RAMP_DURATION_US
    worst = 0.0
    for axis in (1, 2):
        c0 = held_c[axis]
        if c0 == 0.0:
            continue
        prev = c0
        for s in st[k_ramp:k_lost + 1]:
            c = s.task_correction[axis]
            step = abs(c - prev) / abs(c0)
            worst = max(worst, step)
            check(step <= max_frac * (1 + 1e-6),
                  "tick %d: axis %d correction stepped %.3f %% of the held value (bound %.2f %%)"
                  % (s.tick, axis, 100 * step, 100 * max_frac))
            check(abs(c) <= abs(prev) and c * c0 >= 0, "tick %d: axis %d correction %.6g not fading monotonically "
                  "to 0 from %.6g" % (s.tick, axis, c, prev))
            prev = c
    for s in st[k_lost:]:
        check(all(v == 0.0 for v in s.task_correction), "tick %d (LOST): correction %s, expected 0"
              % (s.tick, list(s.task_correction)))
    cmd = msgs(run.log, "RECTIFY_JOINT_COMMAND")
    check(list(cmd[-1].commanded) == list(cmd[-1].programmed) and all(v == 0.0 for v in cmd[-1].correction),
          "final command (LOST) is not the programmed path: correction %s" % list(cmd[-1].correction))
    # The joint correction fades the same way (it is J+ times the task correction).
    dq0 = max(abs(v) for v in cmd[st[k_last_tracking].tick].correction)
    jstep = max(max(abs(a - b) for a, b in zip(c1.correction, c2.correction))
                for c1, c2 in zip(cmd[st[k_ramp].tick - 1:], cmd[st[k_ramp].tick:st[k_lost].tick + 1]))
    check(jstep <= 1.05 * max_frac * dq0, "joint correction stepped %.3g rad in one tick during the ramp-out "
          "(held %.3g rad; bound %.2f %% x 1.05)" % (jstep, dq0, 100 * max_frac))
    print("sensor stop: last capture %.3f s; STALE at %.3f s, RAMP_OUT at %.3f s, LOST at %.3f s; integral "
          "frozen; held correction %.4f mm; largest fade step %.3f %% of it per tick (bound %.2f %%); joint "
          "correction step %.3g rad (held %.3g rad)"
          % (last_cap * 1e-6, st[k_stale].utime * 1e-6, st[k_ramp].utime * 1e-6, st[k_lost].utime * 1e-6,
             held_c[1] * 1e3, 100 * worst, 100 * max_frac, jstep, dq0))


def _true_y(csv_path):
    rows = H.read_csv(csv_path)
    return [float(r["true_y_m"]) for r in rows if r["moving"] == "1"]


# Bounds for the random seam drops (20 %), against the same run without drops; see t_fault_drop_seam.
DROP_RMS_MEASURED_REL = 0.15
DROP_RMS_TRUE_MAX_RATIO = 1.5
DROP_TAIL_MAX_TRUE_MM = 0.12


def t_fault_drop_seam(ctx):
    """20 % of the seam messages are dropped at random (--fault-drop-seam 0.2, fixed fault seed). Expected:
    the controller never rejects anything (seq gaps are legal), the injected drop fraction is what was
    asked for (missing seqs in the log within 4 binomial sigma of 20 %), and the run still converges with
    nearly the same error. Bounds, and why: the integral runs over the real interval between accepted
    samples, so a drop lowers the sample rate (25 -> 20 Hz on average, an 80 ms gap at worst now and then)
    without changing the loop's continuous gain; the steady error r/ki is unchanged, and the per-interval
    gain ki*dt (0.2 on an 80 ms gap) stays far from the latency-limited stability edge (0.445 for a
    3-period delay, docs/method.md section 5). The measured error is dominated by the 0.05 mm sensor noise
    over ~200 samples (RMS estimate spread ~1/sqrt(2N) = 5 %), so: measured RMS within 15 % of the clean
    run (3 sigma; seen 0.8-6.5 % over eight fault seeds); true RMS at most 1.5x the clean run's (it moves
    more: fewer corrections; seen 0.99-1.22x); it converges: over the second half of the traverse
    |true error| < 0.12 mm (the steady ramp error r/ki is 0.032 mm, the seam waviness 0.03 mm; the clean
    run reaches 0.063 mm, the eight fault seeds 0.050-0.078 mm)."""
    ref, ref_csv = inprocess(ctx, "inprocess")
    run = lockstep_logged(ctx, "drop", sim_args=["--fault-drop-seam", "0.2", "--fault-seed", "5"])
    expect_clean_lockstep(run)
    seam = msgs(run.log, "RECTIFY_SEAM_OFFSET")
    seqs = [m.seq for m in seam]
    check(seqs == sorted(set(seqs)), "drops must not reorder or duplicate")
    n_total = seqs[-1] + 1
    dropped = n_total - len(seqs)
    sigma = math.sqrt(n_total * 0.2 * 0.8)
    check(abs(dropped - 0.2 * n_total) <= 4 * sigma, "dropped %d of %d seam samples; expected about 20 %% "
          "(+-%.0f)" % (dropped, n_total, 4 * sigma))
    last = tick_statuses(run.log)[-1]
    check(last.measurements_accepted + last.measurements_empty == len(seam),
          "controller accepted %d (+ %d empty) of the %d samples that arrived (%s)"
          % (last.measurements_accepted, last.measurements_empty, len(seam), last.last_error))
    s = run.summary
    rel = abs(s["rms_measured_mm"] / ref["rms_measured_mm"] - 1)
    ratio_true = s["rms_true_mm"] / ref["rms_true_mm"]
    ty = _true_y(run.csv)
    tail = max(abs(v) for v in ty[len(ty) // 2:]) * 1e3
    print("drop 20 %%: %d of %d samples dropped; measured RMS %.4f mm vs %.4f mm clean (%.1f %%, bound %.0f %%); "
          "true RMS %.4f vs %.4f mm (x%.2f, bound x%.2f); second-half max |true| %.4f mm (bound %.2f)"
          % (dropped, n_total, s["rms_measured_mm"], ref["rms_measured_mm"], 100 * rel, 100 * DROP_RMS_MEASURED_REL,
             s["rms_true_mm"], ref["rms_true_mm"], ratio_true, DROP_RMS_TRUE_MAX_RATIO, tail, DROP_TAIL_MAX_TRUE_MM))
    check(rel <= DROP_RMS_MEASURED_REL, "measured RMS %.4f mm is %.1f %% off the clean run's %.4f mm (bound %.0f %%)"
          % (s["rms_measured_mm"], 100 * rel, ref["rms_measured_mm"], 100 * DROP_RMS_MEASURED_REL))
    check(ratio_true <= DROP_RMS_TRUE_MAX_RATIO, "true RMS %.4f mm is x%.2f the clean run's (bound x%.2f)"
          % (s["rms_true_mm"], ratio_true, DROP_RMS_TRUE_MAX_RATIO))
    check(tail <= DROP_TAIL_MAX_TRUE_MM, "not converged: |true error| up to %.4f mm over the second half "
          "(bound %.2f mm)" % (tail, DROP_TAIL_MAX_TRUE_MM))


def _replay_acceptance(seam):
    """What librectify must do with these seam messages, in arrival order, judged by seq
    (seq and capture time rise together here): (accepted, duplicates, out of order)."""
    last = None
    acc = dup = ooo = 0
    for m in seam:
        if last is not None and m.seq == last:
            dup += 1
        elif last is not None and m.seq < last:
            ooo += 1
        else:
            acc += 1
            last = m.seq
    return acc, dup, ooo


def t_fault_duplicate_reorder(ctx):
    """Duplicated and reordered seam messages. (1) --fault-duplicate-seam 0.3: the controller counts every
    extra copy as rejected_duplicate (equal to the number of extra copies rectify-sim published, > 0),
    and since a rejected sample leaves the state untouched, the run is identical to the clean in-process
    run: every summary value and every CSV row. (2) duplicate 0.2 + --fault-reorder-seam 0.2: the counts
    equal what the arrival order in the log implies (a copy of the last accepted seq is a duplicate, an
    older seq is out of order), both > 0; the run is close to the clean one (a held-back sample arrives
    after its successor, so it is simply lost: the same bounds as for random drops)."""
    ref, ref_csv = inprocess(ctx, "inprocess")
    # (1) duplicates only
    dup = lockstep_logged(ctx, "dup", sim_args=["--fault-duplicate-seam", "0.3", "--fault-seed", "3"])
    expect_clean_lockstep(dup)
    seam = msgs(dup.log, "RECTIFY_SEAM_OFFSET")
    distinct = len(set(m.seq for m in seam))
    extra = len(seam) - distinct
    last = tick_statuses(dup.log)[-1]
    check(extra > 0, "no duplicates were injected")
    check(last.rejected_duplicate == extra and last.rejected_out_of_order == 0,
          "controller counted %d duplicates, %d out of order; %d extra copies were sent"
          % (last.rejected_duplicate, last.rejected_out_of_order, extra))
    check(dup.summary["seam_published"] == len(seam), "log has %d seam messages, sim published %d"
          % (len(seam), dup.summary["seam_published"]))
    expect_identical_to(dup, ref, ref_csv, "lockstep with 30 % duplicated seam messages")
    # (2) duplicates and reordering
    mix = lockstep_logged(ctx, "dup_reorder", sim_args=["--fault-duplicate-seam", "0.2", "--fault-reorder-seam",
                                                        "0.2", "--fault-seed", "4"])
    expect_clean_lockstep(mix)
    seam = msgs(mix.log, "RECTIFY_SEAM_OFFSET")
    acc, n_dup, n_ooo = _replay_acceptance(seam)
    last = tick_statuses(mix.log)[-1]
    check(n_dup > 0 and n_ooo > 0, "the fault injection produced %d duplicates, %d out-of-order arrivals"
          % (n_dup, n_ooo))
    got = (last.rejected_duplicate, last.rejected_out_of_order, last.measurements_accepted + last.measurements_empty)
    check(got == (n_dup, n_ooo, acc),
          "controller: %d duplicate, %d out of order, %d accepted (with empty frames); the arrival order implies "
          "%d, %d, %d" % (got + (n_dup, n_ooo, acc)))
    s = mix.summary
    rel = abs(s["rms_measured_mm"] / ref["rms_measured_mm"] - 1)
    ratio_true = s["rms_true_mm"] / ref["rms_true_mm"]
    print("duplicates only: %d extra copies, all counted, run identical to the clean one; duplicates+reorder: "
          "%d duplicate, %d out of order (as the log implies); measured RMS %.1f %% off clean, true RMS x%.2f"
          % (extra, n_dup, n_ooo, 100 * rel, ratio_true))
    check(rel <= DROP_RMS_MEASURED_REL and ratio_true <= DROP_RMS_TRUE_MAX_RATIO,
          "with reordering: measured RMS %.1f %% off the clean run (bound %.0f %%), true RMS x%.2f (bound x%.2f)"
          % (100 * rel, 100 * DROP_RMS_MEASURED_REL, ratio_true, DROP_RMS_TRUE_MAX_RATIO))


def t_fault_inject_invalid(ctx):
    """The test itself publishes bad messages into the running lockstep cell: at tick >= 1000 (mid-seam) a
    seam_offset_t with NaN on the lateral axis (marked valid, seq one past the last real sample, capture
    time 60 ms ago: a sample that would be accepted if it were finite), and at tick >= 1500 a
    joint_state_t with n = 5 for the next tick. Expected: both rejected and counted
    (rejected_nonfinite == 1, rejected_wrong_length == 1, last_error says why), and no effect on the
    command: every JOINT_COMMAND of the run is bit-identical to a clean lockstep run's, and the summary
    and per-tick CSV are identical to rectify-run's."""
    ref, ref_csv = inprocess(ctx, "inprocess")
    clean = lockstep_logged(ctx, "clean")
    T = H.types()
    injected = {}

    def inject(ctx, run):
        lc = ctx.lc
        last_seam = [None]

        def on_seam(ch, data):
            m = T["RECTIFY_SEAM_OFFSET"].decode(data)
            if not injected_by_test(m):
                last_seam[0] = m

        def on_state(ch, data):
            js = T["RECTIFY_JOINT_STATE"].decode(data)
            if "nan" not in injected and js.tick >= 1000 and last_seam[0] is not None:
                m = T["RECTIFY_SEAM_OFFSET"]()
                m.utime = js.utime - 60000
                m.seq = last_seam[0].seq + 1
                m.offset = [0.0, float("nan"), 0.0, 0.0, 0.0, 0.0]
                m.valid_mask = m.AXIS_Y | m.AXIS_Z
                m.quality = INJECTED_QUALITY
                m.sensor_id = last_seam[0].sensor_id  # the sensor the controller follows: librectify must refuse it
                lc.publish("RECTIFY_SEAM_OFFSET", m.encode())
                injected["nan"] = js.tick
            elif "n5" not in injected and js.tick >= 1500 and js.n != 5:
                bad = T["RECTIFY_JOINT_STATE"]()
                bad.utime = js.utime + 4000
                bad.tick = js.tick + 1
                bad.n = 5
                bad.names = list(js.names[:5])
                bad.position = list(js.position[:5])
                bad.velocity = [0.0] * 5
                bad.seq = INJECTED_SEQ
                lc.publish("RECTIFY_JOINT_STATE", bad.encode())
                injected["n5"] = js.tick

        subs = [lc.subscribe("RECTIFY_SEAM_OFFSET", on_seam), lc.subscribe("RECTIFY_JOINT_STATE", on_state)]
        try:
            while run.sim.poll() is None and len(injected) < 2:
                lc.handle_timeout(20)
        finally:
            for s in subs:
                lc.unsubscribe(s)

    run = lockstep_logged(ctx, "injected", during=inject)
    check(len(injected) == 2, "the test could not inject both messages (injected %s)" % injected)
    st = tick_statuses(run.log)
    last = st[-1]
    check(last.rejected_nonfinite == 1,
          "rejected_nonfinite = %d, expected 1 (the NaN sample)" % last.rejected_nonfinite)
    check(last.rejected_wrong_length == 1, "rejected_wrong_length = %d, expected 1 (the n = 5 joint state)"
          % last.rejected_wrong_length)
    other = {k: getattr(last, k) for k in ("rejected_implausible", "rejected_duplicate", "rejected_out_of_order",
                                            "rejected_future", "rejected_mask", "rejected_stale")}
    check(not any(other.values()), "unexpected other rejections: %s (last_error %r)" % (other, last.last_error))
    errors = []
    for s in st:
        if s.last_error and (not errors or errors[-1] != s.last_error):
            errors.append(s.last_error)
    check(len(errors) == 2 and "NaN" in errors[0] and "5 joints" in errors[1],
          "last_error history %s: expected the non-finite sample, then the 5-joint state" % errors)
    a, b = msgs(clean.log, "RECTIFY_JOINT_COMMAND"), msgs(run.log, "RECTIFY_JOINT_COMMAND")
    check(len(a) == len(b), "%d commands in the clean run, %d with the injection" % (len(a), len(b)))
    for ca, cb in zip(a, b):
        if (ca.tick, list(ca.commanded), list(ca.correction)) != (cb.tick, list(cb.commanded), list(cb.correction)):
            raise H.TestFailure("command of tick %d differs from the clean run's: the injection had an effect "
                                "(%s vs %s)" % (cb.tick, list(cb.commanded), list(ca.commanded)))
    expect_identical_to(run, ref, ref_csv, "lockstep with injected NaN / n = 5 messages")
    print("injected NaN seam sample at tick %d and n = 5 joint state at tick %d: both rejected and counted (%s); "
          "all %d commands bit-identical to the clean run" % (injected["nan"], injected["n5"], errors, len(b)))


# Real-time restart test timings (simulated = wall time in real-time mode).
KILL_TICK = 750        # 3 s: well into the seam
RESTART_AFTER = 375    # 1.5 s of holding
RT_DURATION_S = 8.0
SETTLE_TICKS = 50      # 200 ms for the servo to settle on the held command (40 ms lag)
HELD_TOL_RAD = 1e-4


def t_fault_controller_restart(ctx, extra=()):
    """Real-time mode (250 Hz paced by the wall clock, 8 s). The controller is SIGKILLed at tick ~750.
    Expected: rectify-sim reports "command timeout ... holding the last command" and holds: over the hold,
    after 50 ticks (200 ms) to settle, every joint state is within 1e-4 rad of the killed controller's
    last command and the joints stop (their spread over the hold is below 1e-4 rad, while the program
    moved far more in the same time). Then a new controller is started: the sim reports "commands
    resumed", the new controller reports that it joined mid-run and resumed from the measured joints, and
    no consecutive pair of JOINT_COMMANDs, across the restart included, differs by more than the joint
    correction rate limit x dt (0.5 rad/s x 4 ms = 2 mrad) plus the programmed motion per tick (times the
    tick gap between two commands of one controller; across the restart the robot held, so one tick) plus
    the settling tolerance. The test also checks that this bound has teeth: a restart without the resume
    (command = programmed path) would have jumped by more than twice the bound."""
    lc = ctx.lc
    recorder = H.Recorder(lc, ctx.path("restart.lcmlog"))
    ctl_argv = [ctx.args.controller, "-s", SCENARIO, "--lcm-url", ctx.url] + list(extra)
    a = ctx.procs.start("controller-A", ctl_argv)
    check(H.wait_for_message(lc, "RECTIFY_STATUS", 20) is not None, "controller A sent no status")
    sim_json = ctx.path("restart.sim.json")
    sim = ctx.procs.start("sim", [ctx.args.sim, "-s", SCENARIO, "--lcm-url", ctx.url, "--mode", "realtime",
                                  "--seed", str(SEED), "--duration-s", str(RT_DURATION_S), "--summary-json", sim_json]
                      + list(extra))
    js = H.wait_for_message(lc, "RECTIFY_JOINT_STATE", 30, lambda m: m.tick >= KILL_TICK)
    check(js is not None, "no joint state for tick %d" % KILL_TICK)
    a.send_signal(signal.SIGKILL)
    a.wait()
    js = H.wait_for_message(lc, "RECTIFY_JOINT_STATE", 30, lambda m: m.tick >= KILL_TICK + RESTART_AFTER)
    check(js is not None, "no joint state for tick %d" % (KILL_TICK + RESTART_AFTER))
    b = ctx.procs.start("controller-B", ctl_argv)
    rc = ctx.procs.wait(sim, 60, "rectify-sim (real time)")
    check(rc == 0, "rectify-sim exited %d: %s" % (rc, ctx.procs.output(sim)))
    ctx.procs.stop(b, signal.SIGTERM)
    log = recorder.finish()
    sim_err, b_err = ctx.procs.output(sim), ctx.procs.output(b)
    summary = H.load_json(sim_json)

    check(re.search(r"command timeout: .* holding the last command", sim_err),
          "rectify-sim did not report the command timeout:\n" + sim_err)
    timeout_tick = H.parse_int(r"command timeout: .* at tick (\d+)", sim_err)
    resumed_tick = H.parse_int(r"commands resumed at tick (\d+)", sim_err)
    check(resumed_tick is not None, "rectify-sim did not report that commands resumed:\n" + sim_err)
    check("joined at tick" in b_err and "resuming from the measured joints" in b_err,
          "controller B did not report joining mid-run / resuming:\n" + b_err)
    check(summary["command_timeouts"] >= 1, "summary counts no command timeout: %s" % summary)
    if extra:  # --loop-socket: A's connection ended with it, B's was taken
        loop = summary.get("loop_socket", {})
        check(loop.get("connections") == 2 and loop.get("disconnects") == 1 and "peer gone" in sim_err,
              "the sim did not see controller A's socket close and B connect: %s\n%s" % (loop, sim_err))

    cmds = msgs(log, "RECTIFY_JOINT_COMMAND")
    split = next((i for i in range(1, len(cmds)) if cmds[i].seq == 0), None)
    check(split is not None, "no second controller's commands (seq restarting at 0) in the log")
    ca, cb = cmds[:split], cmds[split:]
    check(all(x.seq == i for i, x in enumerate(ca)) and all(x.seq == i for i, x in enumerate(cb)),
          "command seqs of each controller are not contiguous")
    ka, kb = ca[-1].tick, cb[0].tick
    check(timeout_tick is not None and ka < timeout_tick < kb, "timeout reported at tick %s, A's last command is "
          "for tick %d, B's first for %d" % (timeout_tick, ka, kb))
    check(kb <= resumed_tick, "sim says commands resumed at tick %d, B's first command is for tick %d"
          % (resumed_tick, kb))
    check(kb - ka >= RESTART_AFTER, "hold only %d ticks" % (kb - ka))
    held = list(ca[-1].commanded)

    # Holding: joint states over the hold window track the held command and stop moving.
    states = {m.tick: m for m in msgs(log, "RECTIFY_JOINT_STATE")}
    window = [states[k] for k in range(ka + 1 + SETTLE_TICKS, kb + 1) if k in states]
    check(len(window) >= 0.9 * (kb - ka - SETTLE_TICKS), "joint states missing from the log in the hold window")
    dev = max(max(abs(p - h) for p, h in zip(s.position, held)) for s in window)
    spread = max(max(s.position[j] for s in window) - min(s.position[j] for s in window) for j in range(len(held)))
    # Programmed motion per tick: the largest per-joint change of `programmed` between consecutive
    # commands of either controller (per tick of gap).
    prog_step = max(max(abs(x - y) for x, y in zip(c1.programmed, c2.programmed)) / max(1, c2.tick - c1.tick)
                    for g in (ca, cb) for c1, c2 in zip(g, g[1:]))
    prog_over_hold = prog_step * (kb - ka)
    print("restart: A killed after its command for tick %d; sim timeout at tick %d; B's first command tick %d; "
          "hold: joints within %.2e rad of the held command, spread %.2e rad (program would have moved ~%.2e rad)"
          % (ka, timeout_tick, kb, dev, spread, prog_over_hold))
    check(dev <= HELD_TOL_RAD, "while holding, joints are %.3g rad from the last command (tolerance %.0e rad)"
          % (dev, HELD_TOL_RAD))
    check(spread <= HELD_TOL_RAD and prog_over_hold > 10 * HELD_TOL_RAD,
          "joints did not stop while holding: spread %.3g rad (tolerance %.0e; the program moved %.3g rad)"
          % (spread, HELD_TOL_RAD, prog_over_hold))

    # No jump: consecutive commands, across the restart included.
    rate_step = JOINT_RATE_RAD_S * SERVO_DT_S
    worst, worst_at = 0.0, None
    for group in (ca, cb):
        for c1, c2 in zip(group, group[1:]):
            gap = c2.tick - c1.tick
            d = max(abs(x - y) for x, y in zip(c1.commanded, c2.commanded))
            bound = gap * (rate_step + prog_step) * (1 + 1e-9)
            check(d <= bound, "command jumped %.6g rad between ticks %d and %d (bound %.6g rad)"
                  % (d, c1.tick, c2.tick, bound))
    across = max(abs(x - y) for x, y in zip(held, cb[0].commanded))
    bound = rate_step + prog_step + HELD_TOL_RAD
    naive = max(abs(x - y) for x, y in zip(held, cb[0].programmed))
    for c1, c2 in zip(cb, cb[1:]):
        d = max(abs(x - y) for x, y in zip(c1.commanded, c2.commanded))
        if d > worst:
            worst, worst_at = d, c2.tick
    print("restart: command change across the restart %.3g rad (bound %.3g = %.3g rate x dt + %.3g program/tick "
          "+ %.0e settling); without the resume it would have been %.3g rad; largest step of B %.3g rad at "
          "tick %s" % (across, bound, rate_step, prog_step, HELD_TOL_RAD, naive, worst, worst_at))
    print("restart: rectify-sim reports latency p50 %.0f us, p99 %.0f us, max %.0f us, %d missed deadlines "
          "(informational)" % (summary["latency_p50_us"], summary["latency_p99_us"], summary["latency_max_us"],
                               summary["missed_deadlines"]))
    check(across <= bound, "the command jumped %.3g rad across the controller restart (bound %.3g rad)"
          % (across, bound))
    check(naive > 2 * bound, "test has no teeth: a restart without resume would only change the command by %.3g "
          "rad (bound %.3g rad); make the hold longer" % (naive, bound))


def t_loop_socket_matches_in_process(ctx):
    """A lockstep run with --loop-socket (the servo loop over a Unix socket, everything also on LCM) gives
    exactly rectify-run's numbers, as t_lockstep_matches_in_process does over LCM alone; an LCM recorder
    still receives every message of the run (the complete-log check), and the socket carried the loop:
    in the sim's summary one JOINT_STATE frame out and one JOINT_COMMAND and STATUS frame in per tick, none
    refused or lost."""
    ref, ref_csv = inprocess(ctx, "inprocess")
    sock = ctx.path("loop.sock")
    run = lockstep_logged(ctx, "loop", sim_args=["--loop-socket", sock], ctl_args=["--loop-socket", sock])
    expect_clean_lockstep(run)
    expect_identical_to(run, ref, ref_csv, "lockstep with --loop-socket")
    loop = run.summary.get("loop_socket")
    check(loop is not None, "the sim's summary has no loop_socket: %s" % run.summary)
    ticks = run.summary["ticks"]
    print("loop socket: %s over %d ticks" % (loop, ticks))
    check(loop["frames_received"] >= 2 * ticks and loop["frames_sent"] >= ticks,
          "the socket did not carry the loop: %s for %d ticks" % (loop, ticks))
    check(loop["refused_frames"] == 0 and loop["lost_frames"] == 0 and loop["connections"] == 1,
          "loop socket trouble: %s" % loop)
    check(not os.path.exists(sock), "rectify-sim left its socket file behind")


def t_loop_socket_controller_restart(ctx):
    """t_fault_controller_restart with --loop-socket on all three processes: the sim sees the killed
    controller's socket close, holds as over LCM, and takes the restarted controller's connection; the same
    bounds on the hold and across the restart, checked on what LCM carried."""
    t_fault_controller_restart(ctx, extra=["--loop-socket", ctx.path("loop.sock")])


TESTS = {
    "mp_lockstep_matches_in_process": t_lockstep_matches_in_process,
    "mp_bridge_matches_in_process": t_bridge_matches_in_process,
    "mp_bridge_seam_model_matches_in_process": t_bridge_seam_model_matches_in_process,
    "mp_two_hosts": t_two_hosts,
    "mp_logger_records_everything": t_logger_records_everything,
    "mp_fault_sensor_stop": t_fault_sensor_stop,
    "mp_fault_drop_seam": t_fault_drop_seam,
    "mp_fault_duplicate_reorder": t_fault_duplicate_reorder,
    "mp_fault_inject_invalid": t_fault_inject_invalid,
    "mp_fault_controller_restart": t_fault_controller_restart,
    "mp_loop_socket_matches_in_process": t_loop_socket_matches_in_process,
    "mp_loop_socket_controller_restart": t_loop_socket_controller_restart,
}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("test", nargs="?", help="test name (see --list)")
    ap.add_argument("--list", action="store_true", help="list the tests with what each asserts")
    ap.add_argument("--build", help="build directory (defaults for the paths below)")
    ap.add_argument("--sim"), ap.add_argument("--controller"), ap.add_argument("--run")
    ap.add_argument("--logger", help="lcm-logger executable (default: the one of the lcm wheel)")
    ap.add_argument("--python-dir", help="generated Python types (default: <build>/python)")
    ap.add_argument("--workdir", help="where logs and outputs go (default: <build>/tests/mp/<test>)")
    args = ap.parse_args()
    if args.list:
        for n, f in TESTS.items():
            print("%s\n    %s\n" % (n, " ".join(f.__doc__.split())))
        return 0
    if args.test not in TESTS:
        ap.error("unknown test %r (one of: %s)" % (args.test, ", ".join(TESTS)))
    b = args.build
    args.sim = args.sim or (b and os.path.join(b, "apps/sim/rectify-sim"))
    args.controller = args.controller or (b and os.path.join(b, "apps/controller/rectify-controller"))
    args.run = args.run or (b and os.path.join(b, "apps/run/rectify-run"))
    args.python_dir = args.python_dir or (b and os.path.join(b, "python"))
    args.workdir = args.workdir or (b and os.path.join(b, "tests/mp", args.test))
    for k in ("sim", "controller", "run", "workdir"):
        if not getattr(args, k):
            ap.error("--%s (or --build) is required" % k)
    if args.python_dir:
        sys.path.insert(0, args.python_dir)

    H.enter_private_netns(sys.argv)  # re-executes this script in a new network namespace

    for exe in (args.sim, args.controller, args.run):
        if not os.access(exe, os.X_OK):
            print("FAIL: %s is not built" % exe)
            return 1
    shutil.rmtree(args.workdir, ignore_errors=True)
    os.makedirs(args.workdir)
    ctx = Ctx(args)
    t0 = time.monotonic()
    try:
        TESTS[args.test](ctx)
    except H.TestSkipped as e:
        print("SKIP: %s: %s" % (args.test, e))
        print("(outputs and logs in %s)" % args.workdir)
        return H.SKIP_RETURN_CODE
    except H.TestFailure as e:
        print("FAIL: %s: %s" % (args.test, e))
        print(ctx.procs.tails())
        print("(outputs and logs in %s)" % args.workdir)
        print("FAIL: %s: %s" % (args.test, e))  # again last: a log's tail shows why
        return 1
    except Exception:
        traceback.print_exc()
        print(ctx.procs.tails())
        print("FAIL: %s: harness error (outputs in %s)" % (args.test, args.workdir))
        return 1
    finally:
        ctx.procs.stop_all()
    print("PASS: %s (%.1f s)" % (args.test, time.monotonic() - t0))
    return 0


if __name__ == "__main__":
    sys.exit(main())
