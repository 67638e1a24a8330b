#!/usr/bin/env python3
"""Command-line checks of one rectify binary (CTest label `cli`).

  cli_checks.py --version VERSION --source DIR --work DIR NAME EXE

NAME is the program (rectify-run, rectify-sim, ...), EXE its path. Every
binary: `--help` and `--version` exit 0 (the help with the exit codes in its
footer, the version as `NAME VERSION`), an unknown flag exits 2. Then the
bad inputs of that binary: each must exit 2 within a few seconds, before any
run starts, with stderr naming the flag or key and the bad value; an output
that fails only when written (/dev/full) must exit 1. No full simulation
runs: where a run is needed, the scenario is a 2 mm seam.
"""
import argparse
import os
import subprocess
import sys
import time

FAILURES = []


def fail(msg):
    FAILURES.append(msg)
    print("FAIL: " + msg)


def run(exe, args, timeout=20):
    t0 = time.monotonic()
    p = subprocess.run([exe, *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, timeout=timeout)
    return p, time.monotonic() - t0


def expect(exe, args, code, names=(), within_s=5.0, banner=None):
    """EXE ARGS exits with `code`, stderr naming every one of `names`; `banner` must not be on stdout
    (the run did not start)."""
    label = " ".join(args)
    try:
        p, wall = run(exe, args, timeout=max(20.0, 4 * within_s))
    except subprocess.TimeoutExpired:
        fail(f"{label}: still running after the timeout")
        return
    if p.returncode != code:
        fail(f"{label}: exit {p.returncode}, expected {code}\n  stdout: {p.stdout.strip()[:400]}\n"
             f"  stderr: {p.stderr.strip()[:400]}")
        return
    for name in names:
        if name not in p.stderr:
            fail(f"{label}: stderr does not name {name!r}: {p.stderr.strip()[:400]}")
    if banner and banner in p.stdout:
        fail(f"{label}: the run started before the error (stdout: {p.stdout.strip()[:200]})")
    if wall > within_s:
        fail(f"{label}: took {wall:.1f} s (at most {within_s} s: the error must come before any run)")
    print(f"ok   exit {code} in {wall:.2f} s: {label}" + (f"  -> {p.stderr.strip().splitlines()[0]}" if p.stderr.strip() else ""))


def write(path, text):
    with open(path, "w") as f:
        f.write(text)
    return path


def common(name, exe, version):
    p, _ = run(exe, ["--help"])
    if p.returncode != 0:
        fail(f"--help: exit {p.returncode}")
    if "Exit codes:" not in p.stdout or "2 usage or" not in p.stdout:
        fail(f"--help does not show the exit codes:\n{p.stdout[-400:]}")
    p, _ = run(exe, ["--version"])
    if p.returncode != 0 or p.stdout.strip() != f"{name} {version}":
        fail(f"--version: exit {p.returncode}, printed {p.stdout.strip()!r}, expected {name} {version!r}")
    else:
        print(f"ok   --help and --version ({p.stdout.strip()})")
    # CLI11's own parse errors (its codes 105-115) are usage errors.
    expect(exe, ["--no-such-flag"], 2, ["--no-such-flag"])


def scenarios(work, source):
    """Scenario files with one bad value each, a tiny valid one and a URDF with a NaN mass."""
    tiny = write(os.path.join(work, "tiny.toml"),
                 "[seam]\nlength_m = 0.002\n[program]\nlead_in_s = 0\nlead_out_s = 0\nspeed_m_s = 0.01\n")
    with open(os.path.join(source, "urdf", "er10l_c10.urdf")) as f:
        urdf = f.read()
    at = urdf.index('<mass value="54.5"/>')
    bad_urdf = write(os.path.join(work, "nan_mass.urdf"), urdf[:at] + '<mass value="nan"/>' + urdf[at + 20:])
    zigzag = ", ".join(f"[1.0, {-0.25 + (0.5 if i % 2 else 0.0)}, 0.25]" for i in range(200))
    bad = {
        "rays": ("[sensor]\nrays = 4294967457\n", ["sensor.rays", "4294967457"]),
        "start": ("[seam]\nstart = [nan, -0.25, 0.25]\n", ["seam.start[0]", "nan"]),
        "wavelength": ("[seam]\nwaviness_wavelength_m = inf\n", ["seam.waviness_wavelength_m", "inf"]),
        "arc": ("[seam]\nshape = \"arc\"\narc_radius_m = inf\n", ["seam.arc_radius_m", "inf"]),
        "stale": ("[controller]\nstale_timeout_s = 1e-9\n", ["controller.stale_timeout_s", "1e-09"]),
        "speed": ("[program]\nspeed_m_s = 1e-9\n", ["program.speed_m_s", "1e-09"]),
        "overlap": (f"[seam]\nshape = \"polyline\"\npoints = [{zigzag}]\n", ["seam.points"]),
        "urdf": (f"[robot]\nurdf = \"{bad_urdf}\"\n", [bad_urdf, "link_1", "mass"]),
    }
    files = {k: (write(os.path.join(work, f"bad_{k}.toml"), text), names) for k, (text, names) in bad.items()}
    return tiny, files


def check_scenario_flag(exe, files, work, extra=()):
    for path, names in files.values():
        expect(exe, ["-s", path, *extra], 2, names)
    expect(exe, ["-s", work, *extra], 2, ["--scenario", work])
    expect(exe, ["-s", os.path.join(work, "missing.toml"), *extra], 2, ["--scenario", "missing.toml"])


def check_rectify_run(exe, work, source):
    tiny, files = scenarios(work, source)
    banner = "rectify-run: L ="
    for flag, value in [("--kp", "nan"), ("--kp", "inf"), ("--length-mm", "nan"), ("--ki", "-inf"),
                        ("--d1-mm", "nan"), ("--noise-mm", "nan"), ("--latency-ms", "inf"),
                        ("--speed-mm-s", "1e-9"), ("--kp", "-1"), ("--ki", "3"), ("--seam-fit-length-mm", "0.5"),
                        ("--seam-fit-length-mm", "nan")]:
        expect(exe, ["-s", tiny, flag, value], 2, [flag, value], banner=banner)
    expect(exe, ["-s", tiny, "--seed", "-5"], 2, ["--seed", "-5"], banner=banner)
    expect(exe, ["-s", tiny, "--plate-tilt-deg", "0", "30"], 2, ["--plate-tilt-deg", "30"], banner=banner)
    expect(exe, ["-s", tiny, "--plate-tilt-deg", "0", "nan"], 2, ["--plate-tilt-deg", "nan"], banner=banner)
    expect(exe, ["-s", tiny, "--plate-tilt-deg", "2"], 2, ["--plate-tilt-deg"], banner=banner)
    expect(exe, ["-s", tiny, "--axes", "y,q"], 2, ["--axes", "q"], banner=banner)
    # In its range the flag is taken (the scenario check: seam_point_spacing_m < it).
    expect(exe, ["-s", tiny, "--seam-fit-length-mm", "10", "--mode", "seam"], 0)
    check_scenario_flag(exe, files, work)
    missing_dir = os.path.join(work, "no-such-dir", "out.csv")
    for flag in ("--csv", "--summary-json"):
        expect(exe, ["-s", tiny, flag, missing_dir], 2, [flag, missing_dir], within_s=2.0, banner=banner)
        expect(exe, ["-s", tiny, flag, work], 2, [flag, work], within_s=2.0, banner=banner)
    # The scenario's own run.csv is an output path too.
    csv_in_scenario = write(os.path.join(work, "csv.toml"), f"[run]\ncsv = \"{missing_dir}\"\n")
    expect(exe, ["-s", csv_in_scenario], 2, ["run.csv", missing_dir], within_s=2.0, banner=banner)
    # A write that fails only at the end (a full disk) is an error, not exit 0.
    if os.path.exists("/dev/full"):
        expect(exe, ["-s", tiny, "-q", "--summary-json", "/dev/full"], 1, ["--summary-json", "/dev/full"])
        expect(exe, ["-s", tiny, "-q", "--csv", "/dev/full"], 1, ["/dev/full"])
    expect(exe, ["-s", tiny, "-q", "--summary-json", os.path.join(work, "ok.json")], 0)


def check_rectify_sim(exe, work, source):
    tiny, files = scenarios(work, source)
    memq = ["--lcm-url", "memq://", "-q"]
    for flag, value in [("--duration-s", "1e18"), ("--duration-s", "nan"), ("--duration-s", "0"),
                        ("--max-rtf", "nan"), ("--wait-controller-s", "nan"), ("--command-timeout-ms", "inf"),
                        ("--fault-drop-seam", "nan"), ("--fault-sensor-stop-s", "-inf"), ("--rt-priority", "0"),
                        ("--rt-priority", "100"), ("--cpu", "-1"), ("--cpu", "x"),
                        ("--fault-clock-step-ms", "4e6"), ("--fault-clock-step-ms", "nan"),
                        ("--fault-clock-step-at-s", "-1"), ("--fault-path-distance-m", "nan"),
                        ("--fault-path-distance-m", "2e6"), ("--fault-path-distance-ticks", "-1")]:
        expect(exe, ["-s", tiny, flag, value, *memq], 2, [flag, value])
    for flag in ("--seed", "--fault-seed"):
        expect(exe, ["-s", tiny, flag, "-5", *memq], 2, [flag, "-5"])
    check_scenario_flag(exe, files, work, memq)
    check_loop_socket_flag(exe, tiny, work, memq)
    check_channel_flags(exe, tiny, memq)
    not_a_socket = write(os.path.join(work, "not-a-socket"), "keep")
    expect(exe, ["-s", tiny, "--loop-socket", not_a_socket, *memq], 1, [not_a_socket, "is not a socket"])
    missing_dir = os.path.join(work, "no-such-dir", "out.json")
    for flag in ("--csv", "--summary-json"):
        expect(exe, ["-s", tiny, flag, missing_dir, *memq], 2, [flag, missing_dir], within_s=2.0)
        expect(exe, ["-s", tiny, flag, work, *memq], 2, [flag, work], within_s=2.0)
    # Lockstep with no controller: 3, after the wait.
    expect(exe, ["-s", tiny, "--mode", "lockstep", "--wait-controller-s", "0.2", *memq], 3, ["no controller"])
    if os.path.exists("/dev/full"):
        rt = ["-s", tiny, "--mode", "realtime", *memq]
        expect(exe, [*rt, "--summary-json", "/dev/full"], 1, ["--summary-json", "/dev/full"])
        expect(exe, [*rt, "--csv", "/dev/full"], 1, ["/dev/full"])


def check_rectify_controller(exe, work, source):
    tiny, files = scenarios(work, source)
    memq = ["--lcm-url", "memq://", "-q"]
    for flag, value in [("--kp", "nan"), ("--kp", "-1"), ("--ki", "inf"), ("--ki", "2.5"), ("--rt-priority", "0"),
                        ("--rt-priority", "100"), ("--cpu", "-1"), ("--response-budget-us", "0"),
                        ("--response-budget-us", "nan"), ("--max-following-error-m", "2"),
                        ("--max-following-error-m", "-0.5"), ("--max-following-error-m", "1e-5"),
                        ("--max-following-error-m", "nan")]:
        expect(exe, ["-s", tiny, flag, value, *memq], 2, [flag, value])
    for value, said in (("", "got 0"), ("laser\t0", "byte 9"), ("x" * 256, "got 256")):
        expect(exe, ["-s", tiny, "--seam-sensor-id", value, *memq], 2, ["--seam-sensor-id", said])
    # The flag overrides the file's key: --print-config shows what the controller would run with.
    for value, shown in (("0.002", "0.002"), ("0", "0"), ("-1", "-1")):
        p, _ = run(exe, ["-s", tiny, "--max-following-error-m", value, "--print-config"])
        if p.returncode != 0 or ("max_following_error_m = " + shown) not in p.stdout:
            fail(f"--max-following-error-m {value} --print-config: exit {p.returncode}, no "
                 f"'max_following_error_m = {shown}' in:\n{p.stdout[-600:]}")
        else:
            print(f"ok   --max-following-error-m {value}: max_following_error_m = {shown} in --print-config")
    # Bridge mode: the file's sensor.id, refused when it could never match a sample, and the flag over it.
    # A simulated cell's configuration pins the simulated laser (rectify-sim's sensor_id).
    p, _ = run(exe, ["-s", tiny, "--print-config"])
    sim_id = "\nid = 'rectify-sim laser'"
    if sim_id not in p.stdout:
        fail("--print-config does not pin the simulated laser (" + sim_id.strip() + "):\n" + p.stdout[:600])
    for value, said in (('"laser\\t0"', "byte 9"), ('"' + "x" * 256 + '"', "got 256")):
        bad = write(os.path.join(work, "bad_sensor_id.toml"), p.stdout.replace(sim_id, "\nid = " + value))
        expect(exe, ["--config", bad, *memq], 2, ["sensor.id", said])
    named = write(os.path.join(work, "sensor_id.toml"), p.stdout.replace(sim_id, "\nid = 'laser-0'"))
    for key, value, said in (("status", "CELL[1_STATUS", "byte 91"), ("prefix", "CELL.A_", "byte 46"),
                             ("params", "P" * 64, "1 to 63 characters")):
        line = next(ln for ln in p.stdout.splitlines() if ln.startswith(key + " = "))
        bad = write(os.path.join(work, "bad_channel.toml"), p.stdout.replace(line, f"{key} = '{value}'"))
        expect(exe, ["--config", bad, *memq], 2, [said])
    for args, name in (([], "laser-0"), (["--seam-sensor-id", "laser-1"], "laser-1")):
        try:
            run(exe, ["--config", named, *args, *memq], timeout=1.5)
            fail(f"--config {named} {' '.join(args)}: exited without a robot")
        except subprocess.TimeoutExpired as e:
            err = e.stderr.decode() if isinstance(e.stderr, bytes) else (e.stderr or "")
            if f"following seam sensor '{name}' only (as configured)" not in err:
                fail(f"--config sensor.id = 'laser-0' {' '.join(args)}: stderr does not name '{name}':\n{err[:600]}")
            else:
                print(f"ok   --config sensor.id = 'laser-0' {' '.join(args)}: follows '{name}' only")
    check_scenario_flag(exe, files, work, memq)
    check_loop_socket_flag(exe, tiny, work, memq)
    check_channel_flags(exe, tiny, memq)


def check_channel_flags(exe, tiny, memq):
    """LCM reads a subscription as a regular expression and takes at most 63 characters: a name it would
    misread (another cell's channels taken, or none) is refused at start, naming the channel."""
    for args, said in ((["--ch-status", "CELL[1_STATUS"], ["status channel", "byte 91"]),
                       (["--ch-joint-state", "CELL.A_JOINT_STATE"], ["joint state channel", "byte 46"]),
                       (["--ch-seam-offset", "S" * 64], ["seam offset channel", "got 64"]),
                       (["--prefix", "CELL A_"], ["channel 'CELL A_", "byte 32"]),
                       (["--prefix", "P" * 52], ["joint command channel", "got 65"])):
        expect(exe, ["-s", tiny, *args, *memq], 2, said)


def check_loop_socket_flag(exe, tiny, work, memq):
    """--loop-socket: a path too long for a socket address, or in a missing directory, refused at parse time."""
    too_long = os.path.join(work, "s" * 120)
    expect(exe, ["-s", tiny, "--loop-socket", too_long, *memq], 2, ["--loop-socket", "at most 107 bytes"])
    in_missing = os.path.join(work, "no-such-dir", "loop.sock")
    expect(exe, ["-s", tiny, "--loop-socket", in_missing, *memq], 2, ["--loop-socket", in_missing])


def check_rectify_experiment(exe, work, source):
    tiny, files = scenarios(work, source)
    out = ["--out", os.path.join(work, "experiment"), "--no-plots", "-q"]
    banner = "Acceptance checks"
    for flag, value in [("--length-mm", "nan"), ("--speeds", "5,nan"), ("--kps", "inf"), ("--kis", "nan"),
                        ("--seed", "-5"), ("--jobs", "0"), ("--repeats", "nan")]:
        # A list is checked element by element: the message names the bad one.
        expect(exe, [flag, value, *out], 2, [flag, value.split(",")[-1]], banner=banner)
    for path, names in files.values():
        expect(exe, ["-s", path, *out], 2, names, banner=banner)
    expect(exe, ["-s", work, *out], 2, ["--scenario", work], banner=banner)
    for flag in ("--loop-socket", "--bridge"):
        expect(exe, [flag, *out], 2, [flag, "--lcm"], banner=banner)
    a_file = write(os.path.join(work, "a_file"), "")
    expect(exe, ["--out", a_file, "--no-plots", "-q"], 2, ["--out", a_file], within_s=2.0, banner=banner)
    expect(exe, ["--out", os.path.join(a_file, "sub"), "--no-plots", "-q"], 2, ["--out", a_file], within_s=2.0,
           banner=banner)
    # An output file of the grid that is a directory: refused before the grid runs.
    blocked = os.path.join(work, "blocked")
    os.makedirs(os.path.join(blocked, "runs.csv"), exist_ok=True)
    expect(exe, ["--out", blocked, "--no-plots", "-q"], 2, ["--out", "runs.csv"], within_s=2.0, banner=banner)


def check_rectify_demo(exe, work, source):
    for flag, value in [("--kp", "nan"), ("--ki", "inf"), ("--sensor-hz", "nan"), ("--sensor-hz", "1000"),
                        ("--deviation-mm", "-inf"), ("--ramp-mm-s", "nan")]:
        expect(exe, [flag, value], 2, [flag, value])
    expect(exe, ["--csv", work], 2, ["--csv", work])
    expect(exe, ["--csv", os.path.join(work, "no-such-dir", "x.csv")], 2, ["--csv", "no-such-dir"])
    if os.path.exists("/dev/full"):
        expect(exe, ["--csv", "/dev/full"], 1, ["--csv", "/dev/full"])


def check_rectify_bench(exe, work, source):
    expect(exe, ["-n", "nan"], 2, ["--calls", "nan"])
    expect(exe, ["-n", "10"], 2, ["--calls", "10"])
    expect(exe, ["--only", "everything"], 2, ["--only", "everything"])


def check_rectify_bullet_bench(exe, work, source):
    urdf = os.path.join(source, "urdf", "er10l_c10.urdf")
    expect(exe, [urdf, "tcp", "nan"], 2, ["seconds", "nan"])
    expect(exe, [urdf, "tcp", "-1"], 2, ["seconds", "-1"])
    expect(exe, [work], 2, ["urdf", work])
    _, files = scenarios(work, source)
    bad_urdf = os.path.join(work, "nan_mass.urdf")
    expect(exe, [bad_urdf, "tcp", "0.01"], 2, [bad_urdf, "link_1", "mass"])


CHECKS = {
    "rectify-run": check_rectify_run,
    "rectify-sim": check_rectify_sim,
    "rectify-controller": check_rectify_controller,
    "rectify-experiment": check_rectify_experiment,
    "rectify-demo": check_rectify_demo,
    "rectify-bench": check_rectify_bench,
    "rectify-bullet-bench": check_rectify_bullet_bench,
}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--version", required=True, help="the project version --version must print")
    ap.add_argument("--source", required=True, help="source tree (urdf/)")
    ap.add_argument("--work", required=True, help="scratch directory (created)")
    ap.add_argument("name", choices=sorted(CHECKS))
    ap.add_argument("exe")
    a = ap.parse_args()
    work = os.path.join(os.path.abspath(a.work), a.name)
    os.makedirs(work, exist_ok=True)
    common(a.name, a.exe, a.version)
    CHECKS[a.name](a.exe, work, os.path.abspath(a.source))
    if FAILURES:
        print(f"{len(FAILURES)} check(s) failed")
        return 1
    print("PASS")
    return 0


if __name__ == "__main__":
    sys.exit(main())
