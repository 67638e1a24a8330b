"""Harness of the multi-process tests (tests/mp): private network namespaces,
the real processes, lcm-logger logs decoded with the generated types.

Network rules (DEVELOPERS): LCM multicast is used only inside network
namespaces that the test itself makes. `enter_private_netns()` re-executes
the test inside `unshare -n` (a fresh namespace holding nothing but a
loopback interface), brings `lo` up and routes 224.0.0.0/4 to it; processes
use `ttl=0`. `PeerHost` adds a second namespace joined to the first by a veth
pair (addresses from a private range, inside those two namespaces only,
`ttl=1` across the link). Nothing here touches the host's namespace: when the
test exits (normally, by failure or killed by CTest), its namespaces go away
with their processes, veth pair included.
"""

import ctypes
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time

SKIP_RETURN_CODE = 77
NETNS_ENV = "RECTIFY_MP_PRIVATE_NETNS"
GROUP = "239.255.76.67"
PORT = 7667


def url(ttl=0):
    return "udpm://%s:%d?ttl=%d" % (GROUP, PORT, ttl)


class TestFailure(Exception):
    """A checked expectation did not hold (the message says which and why)."""


class TestSkipped(Exception):
    """What the test names could not be shown on this machine now (the message says why); exit
    SKIP_RETURN_CODE."""


def check(cond, msg):
    if not cond:
        raise TestFailure(msg)


# ---------------------------------------------------------------- namespaces

def _try(argv):
    try:
        return subprocess.run(argv, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                              stderr=subprocess.PIPE, timeout=20).returncode == 0
    except (OSError, subprocess.TimeoutExpired):
        return False


def _sh(argv, what=None):
    r = subprocess.run(argv, stdin=subprocess.DEVNULL, capture_output=True, text=True, timeout=20)
    if r.returncode != 0:
        raise TestFailure("setup failed: %s: `%s` exited %d: %s" % (what or "command", " ".join(argv),
                                                                      r.returncode, r.stderr.strip()))
    return r.stdout


def interfaces(pid="self"):
    """Interface names of the network namespace of process `pid` (from /proc, not /sys)."""
    with open("/proc/%s/net/dev" % pid) as f:
        lines = f.read().splitlines()[2:]
    return [ln.split(":", 1)[0].strip() for ln in lines]


def iface_stats(name, pid="self"):
    """(rx_packets, tx_packets) of an interface in the namespace of `pid`."""
    with open("/proc/%s/net/dev" % pid) as f:
        for ln in f.read().splitlines()[2:]:
            n, rest = ln.split(":", 1)
            if n.strip() == name:
                v = rest.split()
                return int(v[1]), int(v[9])
    raise TestFailure("no interface %s in the namespace of pid %s" % (name, pid))


def udp_counters(pid="self"):
    """The UDP counters (InDatagrams, InErrors, RcvbufErrors, ...) of the namespace of `pid`."""
    with open("/proc/%s/net/snmp" % pid) as f:
        rows = [ln.split() for ln in f if ln.startswith("Udp:")]
    return dict(zip(rows[0][1:], map(int, rows[1][1:])))


def enter_private_netns(argv):
    """Re-exec argv (this script and its arguments) in a new network
    namespace, or return if already there (then set up loopback
    multicast). Exits with SKIP_RETURN_CODE if namespaces are not allowed."""
    if os.environ.get(NETNS_ENV) != "exec":
        # Plain `unshare -n` (root, as in CI); else a user namespace as well
        # (unprivileged users where the kernel allows it).
        for prefix in (["unshare", "--net"], ["unshare", "--user", "--map-root-user", "--net"]):
            if shutil.which(prefix[0]) and _try(prefix + ["true"]):
                env = dict(os.environ)
                env[NETNS_ENV] = "exec"
                sys.stdout.flush()
                os.execvpe(prefix[0], prefix + [sys.executable, os.path.abspath(argv[0])] + argv[1:], env)
        print("SKIP: network namespaces are not permitted here (`unshare --net true` and "
              "`unshare --user --map-root-user --net true` both failed); the multi-process tests run LCM "
              "multicast only inside a private network namespace, so they cannot run on this machine.")
        sys.exit(SKIP_RETURN_CODE)
    os.environ.pop(NETNS_ENV, None)
    names = interfaces()
    check(names == ["lo"], "refusing to run: expected a fresh network namespace with only `lo`, found %s" % names)
    _sh(["ip", "link", "set", "lo", "up"], "loopback up")
    _sh(["ip", "route", "add", "224.0.0.0/4", "dev", "lo"], "multicast route to lo")


def _pdeathsig():
    # Children die with the harness (e.g. when CTest kills it on a timeout).
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except OSError:
        pass


def _preexec(nice):
    def f():
        _pdeathsig()
        try:
            os.nice(nice)  # lowering needs privilege (root); raising never does
        except OSError:
            pass
    return f


class PeerHost:
    """A second network namespace ("host") joined to the test's namespace by
    a veth pair. Multicast is routed over the veth on both sides; the peer's
    loopback stays down, so everything it sends or receives crosses the link."""

    def __init__(self, procs, local_if="mp-sim0", peer_if="mp-ctl0",
                 local_addr="10.213.76.1/30", peer_addr="10.213.76.2/30"):
        self.local_if, self.peer_if = local_if, peer_if
        # A process that holds the peer namespace; it dies with the test.
        self.holder = procs.start("peer-netns-holder", ["unshare", "--net", "sleep", "3600"])
        me = os.readlink("/proc/self/ns/net")
        for _ in range(200):
            try:
                if os.readlink("/proc/%d/ns/net" % self.holder.pid) != me and \
                        os.path.basename(os.readlink("/proc/%d/exe" % self.holder.pid)) == "sleep":
                    break
            except OSError:
                pass
            time.sleep(0.01)
        else:
            raise TestFailure("setup failed: the peer namespace holder did not start")
        self.pid = self.holder.pid
        _sh(["ip", "link", "add", local_if, "type", "veth", "peer", "name", peer_if, "netns", str(self.pid)], "veth")
        _sh(["ip", "addr", "add", local_addr, "dev", local_if])
        _sh(["ip", "link", "set", local_if, "up"])
        # Multicast to the peer over the veth (replaces the loopback route).
        _sh(["ip", "route", "replace", "224.0.0.0/4", "dev", local_if])
        self.run(["ip", "addr", "add", peer_addr, "dev", peer_if])
        self.run(["ip", "link", "set", peer_if, "up"])
        self.run(["ip", "route", "add", "224.0.0.0/4", "dev", peer_if])
        check(sorted(interfaces(self.pid)) == sorted(["lo", peer_if]),
              "peer namespace has unexpected interfaces: %s" % interfaces(self.pid))

    def prefix(self):
        return ["nsenter", "--target", str(self.pid), "--net"]

    def run(self, argv):
        return _sh(self.prefix() + argv, "in the peer namespace")


# ----------------------------------------------------------------- processes

class Procs:
    """Processes started by one test; each output goes to <workdir>/<label>.out/.err.
    stop_all() ends every one still running, by its own pid."""

    def __init__(self, workdir):
        self.workdir = workdir
        self.procs = []

    def start(self, label, argv, env=None, nice=0):
        out = open(os.path.join(self.workdir, label + ".out"), "w")
        err = open(os.path.join(self.workdir, label + ".err"), "w")
        with open(os.path.join(self.workdir, "commands.txt"), "a") as f:
            f.write("%s: %s\n" % (label, " ".join(argv)))
        p = subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=out, stderr=err, env=env,
                             preexec_fn=_preexec(nice) if nice else _pdeathsig)
        out.close()
        err.close()
        p.label = label
        self.procs.append(p)
        return p

    def wait(self, p, timeout, what=None):
        try:
            return p.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            raise TestFailure("%s (%s) did not exit within %.0f s" % (p.label, what or "process", timeout))

    def output(self, p, stream="err"):
        with open(os.path.join(self.workdir, "%s.%s" % (p.label, stream)), errors="replace") as f:
            return f.read()

    def stop(self, p, sig=signal.SIGTERM, timeout=10):
        if p.poll() is None:
            p.send_signal(sig)
            try:
                p.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        return p.returncode

    def stop_all(self):
        for p in reversed(self.procs):
            if p.poll() is None:
                p.kill()
                p.wait()

    def tails(self, n=15):
        s = []
        for p in self.procs:
            for stream in ("out", "err"):
                t = self.output(p, stream).strip().splitlines()
                if t:
                    s.append("---- %s.%s (last %d lines) ----\n%s" % (p.label, stream, n, "\n".join(t[-n:])))
        return "\n".join(s)


# ----------------------------------------------------------------- LCM, logs

def lcm_module():
    import lcm  # noqa: the venv's lcm wheel
    return lcm


def types():
    from rectify import (joint_command_t, joint_state_t, rectify_params_t, rectify_status_t, seam_offset_t,
                         sim_truth_t)
    return {
        "RECTIFY_SEAM_OFFSET": seam_offset_t,
        "RECTIFY_JOINT_STATE": joint_state_t,
        "RECTIFY_JOINT_COMMAND": joint_command_t,
        "RECTIFY_STATUS": rectify_status_t,
        "RECTIFY_PARAMS": rectify_params_t,
        "RECTIFY_SIM_TRUTH": sim_truth_t,
    }


def logger_binary(explicit=None):
    """The lcm-logger executable itself: the venv's bin/lcm-logger is a Python
    wrapper that runs it as a child and does not pass signals on, so stopping
    the wrapper would leave the logger running and its log unflushed."""
    if explicit:
        return explicit
    lcm = lcm_module()
    cand = os.path.join(lcm.LCM_BIN_DIR, "lcm-logger")
    return os.path.realpath(cand) if os.path.exists(cand) else shutil.which("lcm-logger")


PROBE = "RECTIFY_MP_PROBE"


def read_log(path, decode=True, allow_truncated=False):
    """{channel: [(log timestamp, decoded message or raw bytes), ...]} in log order."""
    lcm = lcm_module()
    t = types()
    out = {}
    log = lcm.EventLog(path, "r")
    try:
        while True:
            try:
                ev = log.read_next_event()
            except Exception:
                if allow_truncated:
                    break
                raise
            if ev is None:
                break
            msg = ev.data
            if decode and ev.channel in t:
                try:
                    msg = t[ev.channel].decode(ev.data)
                except Exception:  # a malformed message a test injected: kept as raw bytes
                    msg = bytes(ev.data)
            out.setdefault(ev.channel, []).append((ev.timestamp, msg))
    finally:
        log.close()
    return out


# A lockstep run is paced by the controller, not by the logger, and runs at
# ~17x real time (~17000 messages/s). lcm-logger (LCM 1.5.3) subscribes with
# LCM's default queue capacity of 30 messages per subscription and never
# raises it, so whenever its dispatch thread falls ~30 messages (~2 ms)
# behind its receive thread, LCM drops the newest messages for it, silently:
# the kernel counts no UDP error and the logger prints nothing (its "Can't
# write to log fast enough" covers only its writer queue). Seen with two
# tests in parallel on 2 cores, and with other jobs loading the cores. Tried
# against it: SCHED_FIFO or nice -10 for the logger (each helps a little;
# nice -10 is kept, where permitted), nice +10/+19 for the sim and controller
# (worse), pinning the logger to a CPU of its own (much worse). The tests
# that only use a log as an instrument use Recorder instead of lcm-logger.
LOGGER_RECV_BUF = 4 * 1024 * 1024
LOGGER_NICE = -10


def recv_buf_url(url):
    """url with the largest receive buffer LCM may ask for here (capped by net.core.rmem_max)."""
    try:
        with open("/proc/sys/net/core/rmem_max") as f:
            buf = min(LOGGER_RECV_BUF, int(f.read()))
    except (OSError, ValueError):
        buf = LOGGER_RECV_BUF
    return url + ("&" if "?" in url else "?") + "recv_buf_size=%d" % buf


class Logger:
    """lcm-logger on all channels. start() returns once a probe published by
    the harness is in the file (the logger is subscribed); stop() publishes
    an end probe, waits until it is recorded (everything before it is too),
    then stops the logger with SIGINT so it closes the file."""

    def __init__(self, procs, lc, path, lcm_url, binary=None):
        self.procs, self.lc, self.path = procs, lc, path
        self.url = recv_buf_url(lcm_url)
        self.p = procs.start("lcm-logger", [logger_binary(binary), "--lcm-url", self.url, "--force",
                                            "--flush-interval", "20", path], nice=LOGGER_NICE)
        self._await_probe(b"start")

    def _await_probe(self, token, timeout=15.0):
        give_up = time.monotonic() + timeout
        while time.monotonic() < give_up:
            check(self.p.poll() is None, "lcm-logger exited early (rc %s): %s" % (self.p.returncode,
                                                                                 self.procs.output(self.p)))
            self.lc.publish(PROBE, token)
            time.sleep(0.05)
            if os.path.exists(self.path):
                try:
                    got = read_log(self.path, decode=False, allow_truncated=True).get(PROBE, [])
                except Exception:
                    got = []
                if any(m == token for _, m in got):
                    return
        raise TestFailure("lcm-logger did not record the probe %r within %.0f s" % (token, timeout))

    def stop(self):
        self._await_probe(b"end")
        rc = self.procs.stop(self.p, signal.SIGINT)
        check(rc == 0, "lcm-logger exited with %s: %s" % (rc, self.procs.output(self.p)))
        return read_log(self.path)


class Recorder:
    """The harness's own recorder of every channel, for the tests that judge a run from its messages
    (lcm-logger itself is tested by mp_logger_records_everything). Its subscription has no queue
    limit (LCM's queue capacity 0), so LCM keeps every datagram for it however long the harness
    takes to dispatch: the receive thread copies each into a growing ring buffer. finish() drains
    it, writes the messages to an LCM log file (for lcm-logplayer / lcm-spy) and returns them
    decoded, as read_log() does."""

    def __init__(self, lc, path):
        self.lc, self.path, self.events = lc, path, []
        self.sub = lc.subscribe(".*", self._on)
        self.sub.set_queue_capacity(0)
        lc.handle_timeout(1)  # receive socket set up and joined before anything runs

    def _on(self, channel, data):
        self.events.append((int(time.time() * 1e6), channel, bytes(data)))

    def finish(self, quiet_ms=300):
        while self.lc.handle_timeout(quiet_ms) > 0:
            pass
        self.lc.unsubscribe(self.sub)
        lcm = lcm_module()
        log = lcm.EventLog(self.path, "w", overwrite=True)
        for t, ch, data in self.events:
            log.write_event(t, ch, data)
        log.close()
        return read_log(self.path)


def wait_for_message(lc, channel, timeout, predicate=lambda m: True, msg_type=None):
    """Handle LCM until a message on `channel` satisfies predicate; returns it (decoded)."""
    msg_type = msg_type or types()[channel]
    found = []

    def on(ch, data):
        m = msg_type.decode(data)
        if not found and predicate(m):
            found.append(m)

    sub = lc.subscribe(channel, on)
    try:
        give_up = time.monotonic() + timeout
        while not found and time.monotonic() < give_up:
            lc.handle_timeout(50)
    finally:
        lc.unsubscribe(sub)
    return found[0] if found else None


# ------------------------------------------------------------------- summaries

# The numbers of a run that must be equal, bit for bit, between equivalent runs.
SUMMARY_KEYS = ["rms_measured_mm", "max_measured_mm", "rms_true_mm", "max_true_mm", "rms_true_z_mm",
                "samples_measured", "samples_invalid", "ticks_moving", "ticks", "simulated_s"]

# CSV columns that rectify-run and rectify-sim both fill (the sim does not
# know the controller's correction, state or limits).
CSV_COLUMNS = ["tick", "t_s", "path_distance_m", "moving", "measured", "measured_valid", "measured_y_m",
               "measured_z_m", "true_y_m", "true_z_m"]


def load_json(path):
    with open(path) as f:
        return json.load(f)


def ulps(a, b):
    import math
    if a == b:
        return 0
    return abs(a - b) / math.ulp(max(abs(a), abs(b)))


def compare_summaries(a, b, what_a, what_b, keys=SUMMARY_KEYS):
    """'' if equal on every key (exact equality), else a report."""
    bad = []
    for k in keys:
        va, vb = a.get(k), b.get(k)
        if va != vb:
            extra = ""
            if isinstance(va, float) and isinstance(vb, float):
                extra = " (%.3g ulp apart)" % ulps(va, vb)
            bad.append("  %s: %s %r, %s %r%s" % (k, what_a, va, what_b, vb, extra))
    return "" if not bad else "summaries differ:\n" + "\n".join(bad)


def read_csv(path):
    import csv
    with open(path) as f:
        return list(csv.DictReader(f))


def compare_csv(path_a, path_b, what_a, what_b, columns=CSV_COLUMNS):
    """'' if the per-tick CSVs agree on every shared column (as text), else the first difference."""
    a, b = read_csv(path_a), read_csv(path_b)
    if len(a) != len(b):
        return "per-tick CSVs differ in length: %s %d rows, %s %d rows" % (what_a, len(a), what_b, len(b))
    for ra, rb in zip(a, b):
        for c in columns:
            if ra[c] != rb[c]:
                return ("per-tick CSVs first differ at tick %s, column %s: %s %s, %s %s" %
                        (ra["tick"], c, what_a, ra[c], what_b, rb[c]))
    return ""


def parse_int(pattern, text):
    m = re.search(pattern, text)
    return int(m.group(1)) if m else None
