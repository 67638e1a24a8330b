// Cross-language LCM test vectors, Java side (the classes in rectify_lcmtypes.jar).
//
//   java LcmVectors decode <indir> [<golden-dir>]
//       Decode <indir>/<type>.hex (written by the C encoder, or the checked-in
//       tests/lcm/vectors), compare every public field (by reflection, so none
//       is skipped) with the fixed instance restated here, and re-encode to
//       the same bytes. With <golden-dir>, also check the Java encoding of the
//       fixed instance equals the vectors there.
//
// The fixed values are restated independently in vectors_c.c,
// vectors_cpp.cpp and lcm_vectors.py; keep the four in step.

import java.io.ByteArrayOutputStream;
import java.io.DataOutputStream;
import java.io.IOException;
import java.lang.reflect.Field;
import java.lang.reflect.Modifier;
import java.nio.charset.StandardCharsets;
import java.nio.file.Files;
import java.nio.file.Path;
import java.nio.file.Paths;
import java.util.ArrayList;
import java.util.Arrays;
import java.util.List;

import lcm.lcm.LCMEncodable;

public final class LcmVectors
{
    static final double[] OFFSET = {0.00125, -0.0008, 3.5e-05, 0.0021, -0.0174533, -1e-12};
    static final double[] POSITION = {0.5, -1.5707963267948966, 1.2, -0.35, 3.141592653589793, -2.75,
                                      0.001, -0.001, 6.25, -6.25, 1e-09, -123.456};
    static final double[] VELOCITY = {0.5, -0.5, 0.25, -0.25, 0.125, -0.125, 1.0, -1.0, 2.0, -2.0, 1e-06, -3.75};
    static final double[] CORRECTION = {0.0001, -0.0002, 0.0003, -0.0004, 0.0005, -0.0006,
                                        0.0007, -0.0008, 0.0009, -0.001, 0.0011, -0.0012};
    static final double[] TOOL_POSITION = {0.85, -0.125, 0.42};
    static final double[] MEASURED = {0.25, -1.0471975511965976, 1.5707963267948966,
                                      -0.0625, 2.356194490192345, -3.0};
    static final double[] PROGRAMMED = {0.2505, -1.047, 1.5705, -0.063, 2.3565, -2.9995};

    static rectify.seam_offset_t seamOffset()
    {
        rectify.seam_offset_t m = new rectify.seam_offset_t();
        m.utime = 1700000000123456L;
        m.seq = 4294967301L;
        m.offset = OFFSET.clone();
        m.valid_mask = rectify.seam_offset_t.AXIS_X | rectify.seam_offset_t.AXIS_Y
                     | rectify.seam_offset_t.AXIS_RX | rectify.seam_offset_t.AXIS_RZ;
        m.quality = 0.875;
        m.sensor_id = "sim-laser0 (look-ahead 30 mm)";
        return m;
    }

    static rectify.joint_state_t jointState()
    {
        rectify.joint_state_t m = new rectify.joint_state_t();
        m.utime = 1700000000004000L;
        m.tick = 123456789L;
        m.n = 12;
        m.names = new String[12];
        for (int i = 0; i < 12; ++i)
            m.names[i] = "joint_" + (i + 1);
        m.position = POSITION.clone();
        m.velocity = VELOCITY.clone();
        m.seq = 9876543210L;
        return m;
    }

    static rectify.joint_command_t jointCommand()
    {
        rectify.joint_command_t m = new rectify.joint_command_t();
        m.utime = 1700000000008000L;
        m.tick = 123456790L;
        m.n = 12;
        m.commanded = new double[12];
        for (int i = 0; i < 12; ++i)
            m.commanded[i] = POSITION[i] + CORRECTION[i];
        m.programmed = POSITION.clone();
        m.correction = CORRECTION.clone();
        m.seq = 42;
        return m;
    }

    static rectify.robot_state_t robotState()
    {
        rectify.robot_state_t m = new rectify.robot_state_t();
        m.utime = 1700000000016000L;
        m.tick = 123456792L;
        m.n = 6;
        m.measured = MEASURED.clone();
        m.programmed = PROGRAMMED.clone();
        m.path_distance = 0.6180339887498949;
        m.has_path_distance = true;
        m.seq = 5000000001L;
        return m;
    }

    static rectify.rectify_params_t params()
    {
        rectify.rectify_params_t m = new rectify.rectify_params_t();
        m.utime = 1700000000500000L;
        m.seq = 7;
        m.enable = true;
        m.mode = rectify.rectify_params_t.MODE_PREDICTIVE;
        m.kp = new double[] {0.5, 0.5, 0.25, 0.125, -0.5, 0.75};
        m.ki = new double[] {2.5, 2.5, 1.25, 0.625, 0.3125, 5.0};
        return m;
    }

    static rectify.sim_truth_t simTruth()
    {
        rectify.sim_truth_t m = new rectify.sim_truth_t();
        m.utime = 1700000000012000L;
        m.seq = 3000000000L;
        m.tick = 123456791L;
        m.true_error = new double[] {-0.0011, 0.00045, -2.5e-05, 0.0012, -0.0007, 1e-06};
        m.path_distance = 0.3375;
        m.tool_position = TOOL_POSITION.clone();
        return m;
    }

    static rectify.rectify_status_t status()
    {
        rectify.rectify_status_t m = new rectify.rectify_status_t();
        m.utime = 1700000000008000L;
        m.seq = Long.MAX_VALUE;
        m.tick = 123456790L;
        m.state = rectify.rectify_status_t.STATE_KINEMATICS_FAULT;
        m.enabled = false;
        m.mode = rectify.rectify_params_t.MODE_PREDICTIVE;
        m.x_error = OFFSET.clone();
        m.task_correction = new double[] {0.000625, -0.0004, 1.75e-05, 0.00105, -0.00872665, -5e-13};
        m.integral = new double[] {-1e-05, 2e-05, -3e-05, 4e-05, -5e-05, 6e-05};
        m.limits = rectify.rectify_status_t.LIMIT_TASK_ENVELOPE | rectify.rectify_status_t.LIMIT_JOINT_BOUND
                 | rectify.rectify_status_t.LIMIT_JOINT_RATE | rectify.rectify_status_t.LIMIT_JOINT_POSITION
                 | rectify.rectify_status_t.LIMIT_DAMPING;
        m.task_limited_axes = 33;
        m.position_limited_joints = 2049;
        m.manipulability = 0.0123;
        m.damping = 0.045;
        m.tool_position = TOOL_POSITION.clone();
        m.sensor_age_us = -1;
        m.measurements_accepted = 1001;
        m.measurements_empty = 3;
        m.rejected_nonfinite = 1;
        m.rejected_implausible = 2;
        m.rejected_duplicate = 4;
        m.rejected_out_of_order = 5;
        m.rejected_future = 6;
        m.rejected_mask = 7;
        m.rejected_wrong_length = 8;
        m.rejected_stale = 9;
        m.steps = 10000000000L;
        m.step_errors = 11;
        m.kinematics_faults = 12;
        m.last_error = "measurement rejected: out of order (seq 17 < 18)";
        m.last_error_utime = Long.MIN_VALUE;
        m.rejected_malformed = 1099511627776L;
        m.rejected_jump = 14;
        m.rejected_params = 15;
        m.rejected_seq_jump = 16;
        m.servo_gaps = 17;
        m.command_step_limited = 18;
        m.robot_link = rectify.rectify_status_t.ROBOT_REFUSED;
        m.deadline_misses = 19;
        m.worst_lateness_us = 20000;
        m.robot_timeouts = 21;
        m.foreign_commands = 22;
        m.rejected_other_sensor = 23;
        m.seam_flags = 0x21;
        m.seam_points = 24;
        m.seam_overflows = 25;
        m.seam_unplaced = 26;
        m.path_jumps = 27;
        m.robot_period_us = 4000.25;
        m.tick_rate_off = 28;
        return m;
    }

    static final List<String> failures = new ArrayList<>();

    static void fail(String type, String what)
    {
        String s = "FAIL " + type + ": " + what;
        failures.add(s);
        System.err.println(s);
    }

    static byte[] readHex(Path p) throws IOException
    {
        String s = new String(Files.readAllBytes(p), StandardCharsets.US_ASCII).replaceAll("\\s", "");
        if (s.length() % 2 != 0)
            throw new IOException(p + ": odd number of hex digits");
        byte[] b = new byte[s.length() / 2];
        for (int i = 0; i < b.length; ++i)
            b[i] = (byte) Integer.parseInt(s.substring(2 * i, 2 * i + 2), 16);
        return b;
    }

    static byte[] encode(LCMEncodable m) throws IOException
    {
        ByteArrayOutputStream bos = new ByteArrayOutputStream();
        m.encode(new DataOutputStream(bos));
        return bos.toByteArray();
    }

    /** Equal, doubles bit for bit. */
    static boolean same(Object a, Object b)
    {
        if (a instanceof double[] && b instanceof double[]) {
            double[] x = (double[]) a, y = (double[]) b;
            if (x.length != y.length)
                return false;
            for (int i = 0; i < x.length; ++i)
                if (Double.doubleToRawLongBits(x[i]) != Double.doubleToRawLongBits(y[i]))
                    return false;
            return true;
        }
        if (a instanceof Double && b instanceof Double)
            return Double.doubleToRawLongBits((Double) a) == Double.doubleToRawLongBits((Double) b);
        if (a instanceof Object[] && b instanceof Object[])
            return Arrays.deepEquals((Object[]) a, (Object[]) b);
        return a == null ? b == null : a.equals(b);
    }

    static String show(Object v)
    {
        if (v instanceof double[])
            return Arrays.toString((double[]) v);
        if (v instanceof Object[])
            return Arrays.deepToString((Object[]) v);
        return String.valueOf(v);
    }

    /** Compare every public instance field of got and want. */
    static void compare(Object got, Object want, String origin) throws IllegalAccessException
    {
        int n = 0;
        for (Field f : want.getClass().getFields()) {
            if (Modifier.isStatic(f.getModifiers()))
                continue;
            ++n;
            Object g = f.get(got), w = f.get(want);
            if (!same(g, w))
                fail(want.getClass().getName(), origin + ": " + f.getName() + " = " + show(g) + ", expected " + show(w));
        }
        if (n == 0)
            fail(want.getClass().getName(), "no fields compared");
    }

    static LCMEncodable[] expected()
    {
        return new LCMEncodable[] {seamOffset(), jointState(), jointCommand(), robotState(), status(), params(),
                                    simTruth()};
    }

    public static void main(String[] args) throws Exception
    {
        if (args.length < 2 || !args[0].equals("decode")) {
            System.err.println("usage: LcmVectors decode <indir> [<golden-dir>]");
            System.exit(2);
        }
        Path indir = Paths.get(args[1]);
        for (LCMEncodable want : expected()) {
            Class<?> cls = want.getClass();
            String stem = cls.getSimpleName();
            Path p = indir.resolve(stem + ".hex");
            byte[] bytes;
            try {
                bytes = readHex(p);
            } catch (IOException e) {
                fail(cls.getName(), "cannot read " + p + ": " + e);
                continue;
            }
            Object got;
            try {
                got = cls.getConstructor(byte[].class).newInstance((Object) bytes);
            } catch (java.lang.reflect.InvocationTargetException e) {
                fail(cls.getName(), "decode of " + p + " failed: " + e.getCause());
                continue;
            }
            compare(got, want, p.toString());
            if (!Arrays.equals(encode((LCMEncodable) got), bytes))
                fail(cls.getName(), "re-encoding the decoded " + p + " gives different bytes");
            if (args.length > 2) {
                Path g = Paths.get(args[2]).resolve(stem + ".hex");
                if (!Arrays.equals(encode(want), readHex(g)))
                    fail(cls.getName(), "Java encoding differs from the checked-in " + g);
            }
            if (failures.isEmpty())
                System.out.printf("%-18s %5d bytes from %s: every field as expected, re-encodes identically%n",
                                  stem, bytes.length, p);
        }
        System.exit(failures.isEmpty() ? 0 : 1);
    }
}
