"""A controller that commands the robot in bursts, as one stalled now and then on a loaded machine does.

Of every PERIOD robot states it holds the answers to the first HOLD and sends them, late, with the
next; each command holds the joints of its state (commanded = measured, no correction). Its seq starts
at SEQ0, far above any rectify-controller's, so a log tells the two apart. Runs until SIGTERM.

  python stalling_controller.py --url URL --python-dir DIR [--period 8] [--hold 4]
"""
import argparse
import signal
import sys

SEQ0 = 1 << 40


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--url", required=True)
    ap.add_argument("--python-dir", required=True, help="the generated LCM Python types")
    ap.add_argument("--period", type=int, default=8)
    ap.add_argument("--hold", type=int, default=4)
    args = ap.parse_args()
    if not 0 <= args.hold < args.period:
        ap.error("--hold must be from 0 to --period - 1")
    sys.path.insert(0, args.python_dir)
    import lcm
    from rectify import joint_command_t, joint_state_t

    lc = lcm.LCM(args.url)
    held, seq = [], [SEQ0]
    running = [True]
    signal.signal(signal.SIGTERM, lambda *_: running.__setitem__(0, False))

    def answer(js):
        m = joint_command_t()
        m.utime, m.tick, m.n = js.utime, js.tick, js.n
        m.commanded = list(js.position)
        m.programmed = list(js.position)
        m.correction = [0.0] * js.n
        m.seq = seq[0]
        seq[0] += 1
        lc.publish("RECTIFY_JOINT_COMMAND", m.encode())

    def on_state(channel, data):
        js = joint_state_t.decode(data)
        held.append(js)
        if js.tick % args.period < args.hold:
            return
        for s in held:
            answer(s)
        held.clear()

    lc.subscribe("RECTIFY_JOINT_STATE", on_state)
    while running[0]:
        lc.handle_timeout(100)
    return 0


if __name__ == "__main__":
    sys.exit(main())
