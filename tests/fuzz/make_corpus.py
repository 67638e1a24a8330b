"""Writes the seed corpora of tests/fuzz (checked in; rerun after a message
type changes):

  corpus/fuzz_lcm_wire/    valid messages of every type, encoded by lcm-gen's
                           (Python) code: the pinned test vectors, default and
                           typical instances, the largest valid joint state
  corpus/fuzz_log_reader/  45 ticks of a real log (every channel), the same
                           with malformed JOINT_STATEs, a damaged header and a
                           truncated tail, and a log of default messages
  corpus/fuzz_scenario/    the repository's scenarios

Regression inputs (crashes a fuzzer found) live in the same directories,
named regression-*, and are kept.

    PYTHONPATH=<build>/python make_corpus.py [LOG]    (LOG: an lcm-logger log of a run,
                                                       e.g. <build>/tests/report/work/run.lcm)
"""
import glob
import os
import re
import shutil
import struct
import sys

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
         rectify.rectify_status_t, rectify.rectify_params_t, rectify.sim_truth_t)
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
    src = open(os.path.join(ROOT, "sim", "src", "scenario.cpp")).read()
    keys = sorted(set(re.findall(r'"(robot|seam|sensor|program|controller|run)\.([a-z_0-9]+)"', src)))
    scen = ["# Generated by make_corpus.py from sim/src/scenario.cpp: sections, keys, values."]
    scen += ["section_%s=%s" % (s, dict_entry(("[%s]" % s).encode())) for s in
             ("robot", "seam", "sensor", "program", "controller", "run")]
    scen += ["key_%s_%s=%s" % (sec, k, dict_entry((k + " = ").encode())) for sec, k in keys]
    values = ('"line"', '"polyline"', '"arc"', '"seam"', '"chord"', '"pi"', '"predictive"', '"hold"', '"pulse"',
              '["y", "z"]', '"rx"', "true", "false", "nan", "inf", "-inf", "-0.0", "1e308", "1e-320",
              "18446744073709551615", "-9223372036854775808", "[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]", "0x7fffffff")
    scen += ["value_%d=%s" % (i, dict_entry(v.encode())) for i, v in enumerate(values)]
    open(os.path.join(HERE, "fuzz_scenario.dict"), "w").write("\n".join(scen) + "\n")


def main():
    write_dicts()
    d = out_dir("fuzz_lcm_wire")
    for name, data in messages():
        write(d, name, data)

    d = out_dir("fuzz_log_reader")
    if len(sys.argv) > 1:
        # The hello statuses, then ticks from the 200th on (the program moves
        # there), enough for two seam samples.
        evs = read_events(sys.argv[1], 100000)
        states = [i for i, e in enumerate(evs) if b"RECTIFY_JOINT_STATE" in e[:28 + 64]]
        first_state = states[min(200, len(states) - 1)]
        seams = [i for i, e in enumerate(evs) if i > first_state and b"RECTIFY_SEAM_OFFSET" in e[:28 + 64]]
        short = evs[:4] + evs[first_state:seams[1] + 6]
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
