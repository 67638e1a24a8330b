#!/usr/bin/env python3
"""Cross-language LCM test vectors, Python side (generated Python bindings).

    lcm_vectors.py decode <indir>
        Decode <indir>/<type>.hex (written by the C encoder, or the checked-in
        tests/lcm/vectors), check every field against the fixed instance
        restated here and that re-encoding gives the same bytes.
    lcm_vectors.py encode <outdir> [--golden <dir>]
        Encode the fixed instance of every type to <outdir>/<type>.hex (for the
        C decoder) and decode it back; with --golden, also compare with the
        vectors in <dir>.
    lcm_vectors.py fingerprints <fingerprints.txt>
        Check the generated Python fingerprints against the checked-in file.
    lcm_vectors.py memq
        Publish every type over memq:// (in-process, no network) with the lcm
        module and check what arrives.

The fixed values are restated independently in vectors_c.c, vectors_cpp.cpp
and LcmVectors.java; keep the four in step. Every field of every type must
appear here: a field added to a .lcm file fails this test until it is given
a value in all four languages.
"""
import argparse
import io
import os
import struct
import sys

import rectify

OFFSET = [0.00125, -0.0008, 3.5e-05, 0.0021, -0.0174533, -1e-12]
POSITION = [0.5, -1.5707963267948966, 1.2, -0.35, 3.141592653589793, -2.75,
            0.001, -0.001, 6.25, -6.25, 1e-09, -123.456]
VELOCITY = [0.5, -0.5, 0.25, -0.25, 0.125, -0.125, 1.0, -1.0, 2.0, -2.0, 1e-06, -3.75]
CORRECTION = [0.0001, -0.0002, 0.0003, -0.0004, 0.0005, -0.0006,
              0.0007, -0.0008, 0.0009, -0.001, 0.0011, -0.0012]
TOOL_POSITION = [0.85, -0.125, 0.42]
MEASURED = [0.25, -1.0471975511965976, 1.5707963267948966, -0.0625, 2.356194490192345, -3.0]
PROGRAMMED = [0.2505, -1.047, 1.5705, -0.063, 2.3565, -2.9995]

S = rectify.rectify_status_t

EXPECTED = {
    rectify.seam_offset_t: dict(
        utime=1700000000123456,
        seq=4294967301,
        offset=OFFSET,
        valid_mask=43,
        quality=0.875,
        sensor_id="sim-laser0 (look-ahead 30 mm)",
    ),
    rectify.joint_state_t: dict(
        utime=1700000000004000,
        tick=123456789,
        n=12,
        names=["joint_%d" % (i + 1) for i in range(12)],
        position=POSITION,
        velocity=VELOCITY,
        seq=9876543210,
    ),
    rectify.joint_command_t: dict(
        utime=1700000000008000,
        tick=123456790,
        n=12,
        commanded=[p + c for p, c in zip(POSITION, CORRECTION)],
        programmed=POSITION,
        correction=CORRECTION,
        seq=42,
    ),
    rectify.robot_state_t: dict(
        utime=1700000000016000,
        tick=123456792,
        n=6,
        measured=MEASURED,
        programmed=PROGRAMMED,
        path_distance=0.6180339887498949,
        has_path_distance=True,
        seq=5000000001,
    ),
    rectify.rectify_params_t: dict(
        utime=1700000000500000,
        seq=7,
        enable=True,
        mode=rectify.rectify_params_t.MODE_PREDICTIVE,
        kp=[0.5, 0.5, 0.25, 0.125, -0.5, 0.75],
        ki=[2.5, 2.5, 1.25, 0.625, 0.3125, 5.0],
    ),
    rectify.sim_truth_t: dict(
        utime=1700000000012000,
        seq=3000000000,
        tick=123456791,
        true_error=[-0.0011, 0.00045, -2.5e-05, 0.0012, -0.0007, 1e-06],
        path_distance=0.3375,
        tool_position=TOOL_POSITION,
    ),
    rectify.rectify_status_t: dict(
        utime=1700000000008000,
        seq=2**63 - 1,
        tick=123456790,
        state=S.STATE_KINEMATICS_FAULT,
        enabled=False,
        mode=rectify.rectify_params_t.MODE_PREDICTIVE,
        x_error=OFFSET,
        task_correction=[0.000625, -0.0004, 1.75e-05, 0.00105, -0.00872665, -5e-13],
        integral=[-1e-05, 2e-05, -3e-05, 4e-05, -5e-05, 6e-05],
        limits=(S.LIMIT_TASK_ENVELOPE | S.LIMIT_JOINT_BOUND | S.LIMIT_JOINT_RATE
                | S.LIMIT_JOINT_POSITION | S.LIMIT_DAMPING),
        task_limited_axes=33,
        position_limited_joints=2049,
        manipulability=0.0123,
        damping=0.045,
        tool_position=TOOL_POSITION,
        sensor_age_us=-1,
        measurements_accepted=1001,
        measurements_empty=3,
        rejected_nonfinite=1,
        rejected_implausible=2,
        rejected_duplicate=4,
        rejected_out_of_order=5,
        rejected_future=6,
        rejected_mask=7,
        rejected_wrong_length=8,
        rejected_stale=9,
        steps=10000000000,
        step_errors=11,
        kinematics_faults=12,
        last_error="measurement rejected: out of order (seq 17 < 18)",
        last_error_utime=-2**63,
        rejected_malformed=2**40,
        rejected_jump=14,
        rejected_params=15,
        rejected_seq_jump=16,
        servo_gaps=17,
        command_step_limited=18,
        robot_link=S.ROBOT_REFUSED,
        deadline_misses=19,
        worst_lateness_us=20000,
        robot_timeouts=21,
        foreign_commands=22,
        rejected_other_sensor=23,
        seam_flags=0x21,
        seam_points=24,
        seam_overflows=25,
        seam_unplaced=26,
        path_jumps=27,
        robot_period_us=4000.25,
        tick_rate_off=28,
    ),
}

# Every generated type must have test values (a new .lcm file needs them too).
GENERATED = sorted((getattr(rectify, n) for n in dir(rectify)
                    if isinstance(getattr(rectify, n), type) and hasattr(getattr(rectify, n), "_get_packed_fingerprint")),
                   key=lambda t: t.__name__)

failures = []


def fail(type_name, what):
    failures.append("FAIL %s: %s" % (type_name, what))
    print(failures[-1], file=sys.stderr)


def check_coverage():
    missing_types = [t.__name__ for t in GENERATED if t not in EXPECTED]
    if missing_types:
        fail(",".join(missing_types), "generated type without test values in lcm_vectors.py")
    for t, values in EXPECTED.items():
        slots, given = list(t.__slots__), set(values)
        if set(slots) != given:
            fail(t.__name__, "test values cover %s but the type has fields %s (missing %s, unknown %s)"
                 % (sorted(given), slots, sorted(set(slots) - given), sorted(given - set(slots))))


def build(t):
    m = t()
    for k, v in EXPECTED[t].items():
        setattr(m, k, list(v) if isinstance(v, list) else v)
    return m


def same(a, b):
    """Equal, with doubles compared bit for bit (so -0.0 != 0.0)."""
    if isinstance(a, (list, tuple)) or isinstance(b, (list, tuple)):
        return (isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)) and len(a) == len(b)
                and all(same(x, y) for x, y in zip(a, b)))
    if isinstance(a, float) or isinstance(b, float):
        return (isinstance(a, float) and isinstance(b, float)
                and struct.pack(">d", a) == struct.pack(">d", b))
    return type(a) is type(b) and a == b


def compare(got, t, origin):
    for k in t.__slots__:
        want = EXPECTED[t].get(k)
        if not same(getattr(got, k), want):
            fail(t.__name__, "%s: %s = %r, expected %r" % (origin, k, getattr(got, k), want))


def read_hex(path):
    with open(path) as f:
        return bytes.fromhex("".join(f.read().split()))


def stem(t):
    return t.__name__


def cmd_decode(indir):
    for t in EXPECTED:
        path = os.path.join(indir, stem(t) + ".hex")
        try:
            data = read_hex(path)
        except (OSError, ValueError) as e:
            fail(t.__name__, "cannot read %s: %s" % (path, e))
            continue
        buf = io.BytesIO(data)
        try:
            got = t.decode(buf)
        except Exception as e:  # wrong fingerprint, truncated
            fail(t.__name__, "decode of %s failed: %r" % (path, e))
            continue
        if buf.tell() != len(data):
            fail(t.__name__, "decode of %s used %d of %d bytes" % (path, buf.tell(), len(data)))
        compare(got, t, path)
        if got.encode() != data:
            fail(t.__name__, "re-encoding the decoded %s gives different bytes" % path)
        if not failures:
            print("%-18s %5d bytes from %s: every field as expected, re-encodes identically"
                  % (t.__name__, len(data), path))


def cmd_encode(outdir, golden):
    os.makedirs(outdir, exist_ok=True)
    for t in EXPECTED:
        data = build(t).encode()
        path = os.path.join(outdir, stem(t) + ".hex")
        if os.path.exists(path):
            os.remove(path)
        with open(path, "w") as f:
            f.write(data.hex() + "\n")
        # Round trip in Python as well.
        compare(t.decode(data), t, "python self-round-trip")
        if golden:
            gpath = os.path.join(golden, stem(t) + ".hex")
            if read_hex(gpath) != data:
                fail(t.__name__, "Python encoding differs from the checked-in %s" % gpath)
        print("%-18s %5d bytes -> %s" % (t.__name__, len(data), path))


def cmd_fingerprints(path):
    listed = {}
    with open(path) as f:
        for line in f:
            line = line.strip()
            if not line or line.startswith("#"):
                continue
            name, fp = line.split()
            listed[name] = int(fp, 16)
    for t in GENERATED:
        name = "rectify." + t.__name__
        fp = struct.unpack(">Q", t._get_packed_fingerprint())[0]
        if name not in listed:
            fail(name, "missing from %s (add: %s 0x%016x)" % (path, name, fp))
        elif listed[name] != fp:
            fail(name, "fingerprint 0x%016x but %s says 0x%016x: the wire format changed. If that is "
                 "deliberate, update %s (lcm_vectors_c print-fingerprints) and every consumer."
                 % (fp, path, listed[name], path))
        # The fingerprint heads every encoded message.
        if t().encode()[:8] != t._get_packed_fingerprint():
            fail(name, "encoded message does not start with the fingerprint")
    for name in sorted(set(listed) - {"rectify." + t.__name__ for t in GENERATED}):
        fail(name, "listed in %s but not generated" % path)
    if not failures:
        print("all %d Python fingerprints match %s" % (len(GENERATED), path))


def cmd_memq():
    import lcm
    lc = lcm.LCM("memq://")
    received = []
    lc.subscribe("RECTIFY_.*", lambda ch, data: received.append((ch, data)))
    for t in EXPECTED:
        lc.publish("RECTIFY_" + t.__name__.upper(), build(t).encode())
    while len(received) < len(EXPECTED):
        if lc.handle_timeout(1000) <= 0:
            break
    if len(received) != len(EXPECTED):
        fail("memq", "received %d of %d messages" % (len(received), len(EXPECTED)))
    for (ch, data), t in zip(received, EXPECTED):
        if ch != "RECTIFY_" + t.__name__.upper():
            fail(t.__name__, "arrived on %s" % ch)
        compare(t.decode(data), t, "memq")
    if not failures:
        print("all %d types published and received over memq://" % len(EXPECTED))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    sub.add_parser("decode").add_argument("indir")
    e = sub.add_parser("encode")
    e.add_argument("outdir")
    e.add_argument("--golden")
    sub.add_parser("fingerprints").add_argument("file")
    sub.add_parser("memq")
    args = ap.parse_args()
    check_coverage()
    if args.cmd == "decode":
        cmd_decode(args.indir)
    elif args.cmd == "encode":
        cmd_encode(args.outdir, args.golden)
    elif args.cmd == "fingerprints":
        cmd_fingerprints(args.file)
    else:
        cmd_memq()
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
