"""Writes the seed corpora of tests/fuzz (checked in; rerun after a message
type changes):

  corpus/fuzz_lcm_wire/    valid messages of every type, encoded by lcm-gen's
                           (Python) code: the pinned test vectors, default and
                           typical instances, the largest valid joint state
  corpus/fuzz_log_reader/  45 ticks of a real log (every channel), the same
                           with malformed JOINT_STATEs, a damaged header and a
                           truncated tail, and a log of default messages
  corpus/fuzz_scenario/    the repository's scenarios
  corpus/fuzz_controller_node/, corpus/fuzz_sim_node/
                           message programs for the node fuzzers (the record
                           format of fuzz_controller_node.cpp / fuzz_sim_node.cpp):
                           valid streams of joint states, seam samples and
                           commands, and a few of the cases around them;
                           `make_corpus.py --nodes` writes only these two
  corpus/fuzz_loop_socket/ frames a controller sends on the loop socket (the
                           record format of fuzz_loop_socket.cpp), from the
                           pinned test vectors; written with --nodes too

Regression inputs (crashes a fuzzer found) live in the same directories,
named regression-*, and are kept.

    PYTHONPATH=<build>/python make_corpus.py [LOG]    (LOG: an lcm-logger log of a run,
                                                       e.g. <build>/tests/report/work/run.lcm)
    python3 make_corpus.py --nodes                     (the node fuzzers' seeds only; no lcm needed)
"""
import glob
import os
import re
import shutil
import struct
import sys

if __name__ == "__main__" and sys.argv[1:] == ["--nodes"]:
    rectify = None  # the node seeds are plain bytes
else:
    import rectify

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
SYNC = 0xEDA1DA01


def out_dir(name):
    d = os.path.join(HERE, "corpus", name)
    os.makedirs(d, exist_ok=True)
    for f in os.listdir(d):
        if not f.startswith("regression-"):
            os.remove(os.path.join(d, f))
    return d


def write(d, name, data):
    with open(os.path.join(d, name), "wb") as f:
        f.write(data)


def messages():
    """(name, encoded bytes) of valid messages of every type."""
    out = []
    for path in sorted(glob.glob(os.path.join(ROOT, "tests", "lcm", "vectors", "*.hex"))):
        stem = os.path.splitext(os.path.basename(path))[0]
        out.append((stem + ".vector", bytes.fromhex("".join(open(path).read().split()))))
    for cls in (rectify.seam_offset_t, rectify.joint_state_t, rectify.joint_command_t, rectify.robot_state_t,
                rectify.rectify_status_t, rectify.rectify_params_t, rectify.sim_truth_t):
        out.append((cls.__name__ + ".default", cls().encode()))
    js = rectify.joint_state_t()
    js.utime, js.tick, js.n, js.seq = 1700000000004000, 250, 6, 250
    js.names = ["joint_%d" % (i + 1) for i in range(6)]
    js.position = [0.1, -0.5, 0.3, 0.0, 1.2, -0.2]
    js.velocity = [0.01] * 6
    out.append(("joint_state_t.six", js.encode()))
    big = rectify.joint_state_t()
    big.n = 12
    big.names = ["j" * 255] * 12
    big.position, big.velocity = [1.0] * 12, [2.0] * 12
    out.append(("joint_state_t.largest", big.encode()))
    jc = rectify.joint_command_t()
    jc.utime, jc.tick, jc.n, jc.seq = 1700000000004000, 250, 6, 250
    jc.commanded = jc.programmed = js.position
    jc.correction = [0.0] * 6
    out.append(("joint_command_t.six", jc.encode()))
    rs = rectify.robot_state_t()
    rs.utime, rs.tick, rs.n, rs.seq = 1700000000004000, 250, 6, 250
    rs.measured = [0.1001, -0.4998, 0.3002, 0.0, 1.1999, -0.2001]
    rs.programmed = js.position
    rs.path_distance, rs.has_path_distance = 0.125, True
    out.append(("robot_state_t.six", rs.encode()))
    so = rectify.seam_offset_t()
    so.utime, so.seq, so.valid_mask, so.quality, so.sensor_id = 1700000000000000, 10, 6, 0.9, "sim-laser0"
    so.offset = [0.0, 0.0003, -0.0001, 0.0, 0.0, 0.0]
    out.append(("seam_offset_t.sample", so.encode()))
    st = rectify.rectify_status_t()
    st.last_error, st.robot_link = "measurement rejected: out of order (seq 17 < 18)", st.ROBOT_LOCKED
    out.append(("rectify_status_t.error", st.encode()))
    return out


def read_events(path, limit):
    events = []
    with open(path, "rb") as f:
        data = f.read()
    pos = 0
    while pos + 28 <= len(data) and len(events) < limit:
        sync, num, ts, chlen, dlen = struct.unpack_from(">IqqII", data, pos)
        if sync != SYNC:
            raise SystemExit("%s: not an LCM log at byte %d" % (path, pos))
        end = pos + 28 + chlen + dlen
        events.append(data[pos:end])
        pos = end
    return events


def event(num, channel, payload):
    ch = channel.encode()
    return struct.pack(">IqqII", SYNC, num, 1700000000000000 + num, len(ch), len(payload)) + ch + payload


def dict_entry(data):
    return '"' + "".join("\\x%02x" % b if b < 0x20 or b >= 0x7f or b in b'"\\' else chr(b) for b in data) + '"'


TYPES = (rectify.seam_offset_t, rectify.joint_state_t, rectify.joint_command_t, rectify.robot_state_t,
         rectify.rectify_status_t, rectify.rectify_params_t, rectify.sim_truth_t) if rectify else ()
CHANNELS = ("RECTIFY_SEAM_OFFSET", "RECTIFY_JOINT_STATE", "RECTIFY_JOINT_COMMAND", "RECTIFY_ROBOT_STATE",
            "RECTIFY_STATUS", "RECTIFY_PARAMS", "RECTIFY_SIM_TRUTH")
# int32 length fields at and around their bounds (joint count 12, string 256 with the NUL).
LENGTHS = (0, 1, 6, 12, 13, 255, 256, 257, 2**31 - 1, -1, -2**31, 50000000)


def write_dicts():
    """libFuzzer dictionaries: fingerprints, length-field values, sync word and
    channels; the scenario keys as scenario.cpp names them, and their values."""
    wire = ["# Generated by make_corpus.py: fingerprints and length-field values."]
    wire += ["fp_%s=%s" % (t.__name__, dict_entry(t._get_packed_fingerprint())) for t in TYPES]
    wire += ["len_%d=%s" % (i, dict_entry(struct.pack(">i", v))) for i, v in enumerate(LENGTHS)]
    open(os.path.join(HERE, "fuzz_lcm_wire.dict"), "w").write("\n".join(wire) + "\n")
    log = wire[1:] + ["sync=%s" % dict_entry(struct.pack(">I", SYNC))]
    log += ["channel_%d=%s" % (i, dict_entry(struct.pack(">i", len(c)) + c.encode())) for i, c in enumerate(CHANNELS)]
    log += ["name_%d=%s" % (i, dict_entry(c.encode())) for i, c in enumerate(CHANNELS)]
    open(os.path.join(HERE, "fuzz_log_reader.dict"), "w").write(
        "# Generated by make_corpus.py: fingerprints, lengths, the sync word, channels.\n" + "\n".join(log) + "\n")
    src = "".join(open(os.path.join(ROOT, "scenario", "src", f)).read() for f in ("scenario.cpp", "toml_keys.hpp"))
    keys = sorted(set(re.findall(r'"(robot|seam|sensor|program|controller|run)\.([a-z_0-9]+)"', src)))
    scen = ["# Generated by make_corpus.py from scenario/src/{scenario.cpp,toml_keys.hpp}: sections, keys, values."]
    scen += ["section_%s=%s" % (s, dict_entry(("[%s]" % s).encode())) for s in
             ("robot", "seam", "sensor", "program", "controller", "run")]
    scen += ["key_%s_%s=%s" % (sec, k, dict_entry((k + " = ").encode())) for sec, k in keys]
    values = ('"line"', '"polyline"', '"arc"', '"seam"', '"chord"', '"pi"', '"predictive"', '"hold"', '"pulse"',
              '["y", "z"]', '"rx"', "true", "false", "nan", "inf", "-inf", "-0.0", "1e308", "1e-320",
              "18446744073709551615", "-9223372036854775808", "[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]", "0x7fffffff")
    scen += ["value_%d=%s" % (i, dict_entry(v.encode())) for i, v in enumerate(values)]
    open(os.path.join(HERE, "fuzz_scenario.dict"), "w").write("\n".join(scen) + "\n")


# ---- the node fuzzers' message programs (little-endian fields; see node_fuzz.hpp) ----

def u16(v):
    return struct.pack("<H", v)


def i32(v):
    return struct.pack("<i", v)


def i64(v):
    return struct.pack("<q", v)


# Reader::value() kinds: 0 nominal, 2 NaN, 3 inf, >= 8 a multiple of the scale from -1 to +1.
NAN_VALUE, INF_VALUE, PLUS_SCALE, SMALL = b"\x02", b"\x03", b"\xff", b"\x90"


def controller_programs():
    # A run record advances the robot 1..100 ticks; an input at most 1000.
    run = lambda ticks: b"".join(b"\x00" + bytes([min(100, ticks - done) - 1])
                                 for done in range(0, ticks, 100))
    restart = lambda tick: b"\x07" + u16(tick) + i32(0)
    state = lambda flags, fields=b"": b"\x01" + bytes([flags]) + fields
    seam = lambda flags, fields=b"": b"\x02" + bytes([flags]) + fields
    params = lambda flags, fields=b"": b"\x03" + bytes([flags]) + fields
    return {
        # The start of short.toml's program (lead-in, the seam's first millimetres), a seam
        # sample every 10th tick; and its end, the robot taken over near the last tick.
        "program-start": run(1000),
        "program-end": restart(2600) + run(300),
        "short-run": run(120),
        # New gains mid-run (one value on every axis), then the operator disables and re-enables.
        "params-mid-run": run(200) + params(32, b"\x90\xc0") + run(100) + params(2, b"\x00") + run(100) +
                          params(0) + run(100),
        # Forged states between the robot's: joints off, a tick from elsewhere, a time that disagrees.
        "forged-states": run(100) + state(16, PLUS_SCALE * 6) + run(5) + state(2, i64(999999)) + run(5) +
                         state(4, i32(50000)) + run(50),
        # The robot restarts in the middle of the program, and later at its start.
        "restart": run(300) + b"\x07" + u16(1200) + i32(5000) + run(100) + restart(0) + run(100),
        # Seam samples: NaN, a duplicate, one out of order, a bad mask, a long sensor id.
        "seam-faults": run(100) + seam(16, NAN_VALUE * 6) + run(20) + b"\x09" + run(20) + seam(4, b"\xfe") +
                       run(20) + seam(32, i32(1 << 7)) + run(20) + seam(64, b"\x90" + u16(300) + b"x" * 300) + run(40),
        # Lost states (a gap), a re-published state, and the sensor going silent.
        "gaps": run(100) + b"\x06\x1d" + run(20) + b"\x08\x08" + run(20) + b"\x06\xff" + run(200),
        # Malformed: raw bytes and valid messages corrupted, on each channel.
        "malformed": run(50) + b"\x04\x00" + u16(24) + bytes(range(24)) + b"\x05\x00\x01" + u16(20) + b"\x7f\x00" +
                     b"\x05\x01\x00" + u16(8) + b"\x01\x01" + u16(30) + b"\x05\x02\x02" + u16(3) + b"\xff" + u16(9) +
                     b"\x40\x00" + run(50),
        # Another controller's command for the robot's tick (one bit of its first joint flipped): the node
        # stands by, then takes the robot over once no other command has come for its wait.
        "another-controller": run(100) + b"\x05\x03\x00" + u16(35) + b"\x01\x00" + run(150) + run(150),
    }


def sim_programs():
    command = lambda flags, fields=b"": b"\x00" + bytes([flags]) + fields
    steps = lambda k, step: b"\x06" + bytes([k - 1]) + step
    return {
        # A controller tracking: small steps, one command after the other.
        "tracking": steps(32, SMALL) + steps(32, SMALL) + steps(32, b"\x00"),
        # Commands beyond the joint speeds and the per-tick bound at the tool.
        "jumps": command(4, PLUS_SCALE * 6) + command(8, b"\x88" * 6) + steps(8, b"\x07" + struct.pack("<h", 30000)),
        # The wrong joint count, NaN and infinite joints, ticks from elsewhere.
        "refused": command(16, b"\x05") + command(4, NAN_VALUE + b"\x00" * 5) + command(4, INF_VALUE * 6) +
                   command(1, b"\x05") + command(2, i64(-1)) + steps(4, SMALL),
        # STATUS messages (the controller is there), one with a long error text.
        "status": b"\x01\x00" + b"\x01\x10" + u16(200) + b"e" * 200 + b"\x01\x07" + i64(5) + b"\x03\x01" + steps(4, SMALL),
        # Malformed: raw bytes, corrupted commands and statuses, a message on a channel the sim ignores.
        "malformed": b"\x02\x00" + u16(32) + bytes(range(32)) + b"\x03\x00\x01" + u16(28) + b"\x80\x00" +
                     b"\x03\x01\x00" + u16(40) + b"\x55\x01" + u16(30) + b"\x03\x02\x00" + u16(1) + b"\x01\x00" +
                     steps(4, SMALL),
        # The pose in effect moves elsewhere, then commands go on from there.
        "moved-pose": b"\x05" + SMALL * 6 + steps(16, SMALL),
    }


def write_node_seeds():
    for name, programs in (("fuzz_controller_node", controller_programs()), ("fuzz_sim_node", sim_programs())):
        d = out_dir(name)
        for stem, data in programs.items():
            write(d, stem, data)
        print("%-20s %2d files" % (name, len(os.listdir(d))))
    # Dictionaries: the record fields' extremes (ticks, times and sequence numbers are int64 from
    # the network; libFuzzer rarely reaches 2^63 - 1 by mutation alone), little-endian as read.
    ints = [("i64_max", i64(2**63 - 1)), ("i64_max_m30", i64(2**63 - 31)), ("i64_min", i64(-2**63)),
            ("i64_m1", i64(-1)), ("i64_program_end", i64(2750)), ("i32_max", i32(2**31 - 1)),
            ("i32_min", i32(-2**31)), ("u16_program_end", u16(2740)), ("nan", struct.pack("<d", float("nan"))),
            ("inf", struct.pack("<d", float("inf"))), ("huge", struct.pack("<d", 1e308))]
    for name in ("fuzz_controller_node", "fuzz_sim_node"):
        lines = ["# Generated by make_corpus.py --nodes: field extremes, little-endian as the records read them."]
        lines += ["%s=%s" % (k, dict_entry(v)) for k, v in ints]
        open(os.path.join(HERE, name + ".dict"), "w").write("\n".join(lines) + "\n")


def write_loop_socket_seeds():
    """Frames as rectify-controller sends them: its subscriptions, then commands and statuses."""
    def vector(stem):
        return bytes.fromhex("".join(open(os.path.join(ROOT, "tests", "lcm", "vectors", stem + ".hex")).read().split()))

    def frame(channel, payload):
        f = bytes([len(channel)]) + channel.encode() + payload
        return u16(len(f)) + f
    hello = frame("#subscribe", b"RECTIFY_JOINT_STATE\0RECTIFY_SEAM_OFFSET")
    cmd, status = vector("joint_command_t"), vector("rectify_status_t")
    d = out_dir("fuzz_loop_socket")
    write(d, "controller-ticks", hello + b"".join(frame("RECTIFY_JOINT_COMMAND", cmd) +
                                                   frame("RECTIFY_STATUS", status) for _ in range(3)))
    write(d, "status-only", frame("RECTIFY_STATUS", status))
    write(d, "other-channels", hello + frame("RECTIFY_PARAMS", vector("rectify_params_t")) +
          frame("RECTIFY_JOINT_STATE", vector("joint_state_t")) + frame("RECTIFY_JOINT_COMMAND", status))
    print("%-20s %2d files" % ("fuzz_loop_socket", len(os.listdir(d))))


def main():
    if sys.argv[1:] == ["--nodes"]:
        write_loop_socket_seeds()
        return write_node_seeds()
    write_loop_socket_seeds()
    write_node_seeds()
    write_dicts()
    d = out_dir("fuzz_lcm_wire")
    for name, data in messages():
        write(d, name, data)

    d = out_dir("fuzz_log_reader")
    if len(sys.argv) > 1:
        # The hello statuses, then ticks from the 200th on (the program moves
        # there), enough for three seam samples.
        evs = read_events(sys.argv[1], 100000)
        states = [i for i, e in enumerate(evs) if b"RECTIFY_JOINT_STATE" in e[:28 + 64]]
        first_state = states[min(200, len(states) - 1)]
        seams = [i for i, e in enumerate(evs) if i > first_state and b"RECTIFY_SEAM_OFFSET" in e[:28 + 64]]
        short = evs[:4] + evs[first_state:seams[2] + 6]
        write(d, "run-start.lcm", b"".join(short))
        damaged = list(short)
        fp = rectify.joint_state_t._get_packed_fingerprint()
        damaged.insert(6, event(9000, "RECTIFY_JOINT_STATE", fp + struct.pack(">qqi", 1, 7, 50000000)))
        damaged.insert(9, event(9001, "RECTIFY_JOINT_STATE", fp + struct.pack(">qqi", 1, 7, 1) +
                                struct.pack(">i", 0) + bytes(24)))
        broken = bytearray(damaged[12])
        broken[0] ^= 0xFF
        damaged[12] = bytes(broken)
        blob = b"".join(damaged)
        write(d, "run-malformed-damaged-truncated.lcm", blob[:-7])
    else:
        print("no LOG given: corpus/fuzz_log_reader keeps only its regression inputs", file=sys.stderr)
    tiny = b"".join(event(i, "RECTIFY_" + name.split("_t.")[0].upper().replace("RECTIFY_", ""), data)
                    for i, (name, data) in enumerate(messages()) if name.endswith(".default"))
    write(d, "defaults.lcm", tiny)

    d = out_dir("fuzz_scenario")
    for path in sorted(glob.glob(os.path.join(ROOT, "scenarios", "*.toml")) +
                       glob.glob(os.path.join(ROOT, "tests", "mp", "*.toml"))):
        shutil.copy(path, os.path.join(d, os.path.relpath(path, ROOT).replace("/", "-")))
    for d in ("fuzz_lcm_wire", "fuzz_log_reader", "fuzz_scenario"):
        files = os.listdir(os.path.join(HERE, "corpus", d))
        print("%-16s %2d files, %6d bytes" % (d, len(files),
                                              sum(os.path.getsize(os.path.join(HERE, "corpus", d, f)) for f in files)))


if __name__ == "__main__":
    main()
