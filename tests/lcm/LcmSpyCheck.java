// Headless lcm-spy check: does lcm-spy find and decode every rectify type?
//
//   CLASSPATH=<rectify_lcmtypes.jar> java -cp lcm.jar:<tests> LcmSpyCheck <fingerprints.txt> <vector-dir>
//
// lcm-spy (lcm.spy.Spy) builds an lcm.spy.LCMTypeDatabase, which scans every
// entry of $CLASSPATH and java.class.path (lcm.util.ClassDiscoverer) for
// classes with a public static LCM_FINGERPRINT field. For each message it
// reads the first 8 bytes, looks the class up with getClassByFingerprint()
// and constructs it with the (java.io.DataInput) constructor. This program
// does the same, without a display and without any network:
//   * every type in fingerprints.txt is found by its fingerprint, under its
//     own class name;
//   * every rectify class in the jar(s) on $CLASSPATH is listed in
//     fingerprints.txt (so none is missed);
//   * each C-encoded vector decodes through the class found by the
//     fingerprint in its first 8 bytes, exactly as lcm-spy does, and
//     re-encodes to the same bytes.
// This class references no rectify type directly, so the classes can only
// come from $CLASSPATH, the way apps/rectify-spy hands them to lcm-spy.

import java.io.ByteArrayInputStream;
import java.io.ByteArrayOutputStream;
import java.io.DataInput;
import java.io.DataInputStream;
import java.io.DataOutputStream;
import java.io.File;
import java.io.IOException;
import java.nio.charset.StandardCharsets;
import java.nio.file.Files;
import java.nio.file.Path;
import java.nio.file.Paths;
import java.util.ArrayList;
import java.util.Arrays;
import java.util.Enumeration;
import java.util.LinkedHashMap;
import java.util.List;
import java.util.Map;
import java.util.jar.JarEntry;
import java.util.jar.JarFile;

import lcm.lcm.LCMEncodable;
import lcm.spy.LCMTypeDatabase;

public final class LcmSpyCheck
{
    static final List<String> failures = new ArrayList<>();

    static void fail(String what)
    {
        failures.add(what);
        System.err.println("FAIL " + what);
    }

    public static void main(String[] args) throws Exception
    {
        if (args.length != 2) {
            System.err.println("usage: LcmSpyCheck <fingerprints.txt> <vector-dir>");
            System.exit(2);
        }
        Map<String, Long> listed = new LinkedHashMap<>();
        for (String line : Files.readAllLines(Paths.get(args[0]), StandardCharsets.US_ASCII)) {
            line = line.trim();
            if (line.isEmpty() || line.startsWith("#"))
                continue;
            String[] parts = line.split("\\s+");
            listed.put(parts[0], Long.parseUnsignedLong(parts[1].replaceFirst("^0x", ""), 16));
        }
        if (listed.isEmpty())
            fail(args[0] + " lists no types");

        LCMTypeDatabase db = new LCMTypeDatabase();

        // 1. Every listed type is found by its fingerprint.
        for (Map.Entry<String, Long> e : listed.entrySet()) {
            Class<?> cls = db.getClassByFingerprint(e.getValue());
            if (cls == null)
                fail(e.getKey() + ": lcm-spy finds no class with fingerprint 0x" + Long.toHexString(e.getValue())
                     + " on CLASSPATH=" + System.getenv("CLASSPATH"));
            else if (!cls.getName().equals(e.getKey()))
                fail(e.getKey() + ": fingerprint 0x" + Long.toHexString(e.getValue()) + " resolves to " + cls.getName());
            else
                System.out.println("lcm-spy resolves 0x" + Long.toHexString(e.getValue()) + " -> " + cls.getName());
        }

        // 2. Every rectify class in the jars on $CLASSPATH is listed.
        String cp = System.getenv("CLASSPATH");
        int jarClasses = 0;
        if (cp != null) {
            for (String entry : cp.split(File.pathSeparator)) {
                if (!entry.endsWith(".jar") || !new File(entry).isFile())
                    continue;
                try (JarFile jar = new JarFile(entry)) {
                    for (Enumeration<JarEntry> en = jar.entries(); en.hasMoreElements();) {
                        String n = en.nextElement().getName();
                        if (!n.startsWith("rectify/") || !n.endsWith(".class") || n.contains("$"))
                            continue;
                        ++jarClasses;
                        String cname = n.substring(0, n.length() - 6).replace('/', '.');
                        if (!listed.containsKey(cname))
                            fail(cname + " is in " + entry + " but not in " + args[0]);
                    }
                }
            }
        }
        if (jarClasses == 0)
            fail("no rectify classes in the jars on CLASSPATH=" + cp);

        // 3. Decode each vector the way lcm.spy.Spy's subscriber does.
        Path dir = Paths.get(args[1]);
        for (String name : listed.keySet()) {
            Path p = dir.resolve(name.substring(name.indexOf('.') + 1) + ".hex");
            byte[] bytes = LcmVectorsHex.read(p);
            long fp = new DataInputStream(new ByteArrayInputStream(bytes)).readLong();
            Class<?> cls = db.getClassByFingerprint(fp);
            if (cls == null) {
                fail(p + ": lcm-spy would show the channel as undecodable (fingerprint 0x" + Long.toHexString(fp) + ")");
                continue;
            }
            Object o = cls.getConstructor(DataInput.class)
                          .newInstance(new DataInputStream(new ByteArrayInputStream(bytes)));
            ByteArrayOutputStream bos = new ByteArrayOutputStream();
            ((LCMEncodable) o).encode(new DataOutputStream(bos));
            if (!Arrays.equals(bos.toByteArray(), bytes))
                fail(p + ": decoded by " + cls.getName() + " but re-encodes differently");
            else
                System.out.println(p.getFileName() + ": decoded as " + cls.getName());
        }
        System.exit(failures.isEmpty() ? 0 : 1);
    }
}

final class LcmVectorsHex
{
    static byte[] read(Path p) throws IOException
    {
        String s = new String(Files.readAllBytes(p), StandardCharsets.US_ASCII).replaceAll("\\s", "");
        byte[] b = new byte[s.length() / 2];
        for (int i = 0; i < b.length; ++i)
            b[i] = (byte) Integer.parseInt(s.substring(2 * i, 2 * i + 2), 16);
        return b;
    }
}
