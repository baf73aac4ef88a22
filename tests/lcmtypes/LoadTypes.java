// Checks that every class in deltamap_lcmtypes.jar loads next to lcm.jar as an LCM type (what
// lcm-spy needs to decode the channels) and decodes the C++ sample encodings to identical bytes.
// usage: java -cp lcm.jar:deltamap_lcmtypes.jar LoadTypes.java <jar> <samples-dir>
import java.io.ByteArrayOutputStream;
import java.io.DataOutputStream;
import java.io.File;
import java.nio.file.Files;
import java.util.Arrays;
import java.util.Enumeration;
import java.util.jar.JarEntry;
import java.util.jar.JarFile;

public class LoadTypes {
  public static void main(String[] args) throws Exception {
    int types = 0, samples = 0, failures = 0;
    try (JarFile jar = new JarFile(args[0])) {
      for (Enumeration<JarEntry> e = jar.entries(); e.hasMoreElements(); ) {
        String entry = e.nextElement().getName();
        if (!entry.endsWith(".class") || entry.contains("$")) continue;
        String className = entry.substring(0, entry.length() - 6).replace('/', '.');
        Class<?> c = Class.forName(className);
        if (!lcm.lcm.LCMEncodable.class.isAssignableFrom(c)) {
          System.out.println("FAIL not an LCM type: " + className);
          failures++;
          continue;
        }
        long fingerprint = c.getField("LCM_FINGERPRINT").getLong(null);
        types++;
        File sample = new File(args[1], c.getSimpleName() + ".bin");
        if (!sample.exists()) {
          System.out.println("loaded " + className + " fingerprint " + Long.toHexString(fingerprint));
          continue;
        }
        byte[] data = Files.readAllBytes(sample.toPath());
        Object msg = c.getConstructor(byte[].class).newInstance((Object) data);
        ByteArrayOutputStream bytes = new ByteArrayOutputStream();
        ((lcm.lcm.LCMEncodable) msg).encode(new DataOutputStream(bytes));
        if (!Arrays.equals(bytes.toByteArray(), data)) {
          System.out.println("FAIL re-encoding differs: " + className);
          failures++;
        } else {
          System.out.println("loaded " + className + ", decoded C++ sample of " + data.length
              + " bytes");
          samples++;
        }
      }
    }
    System.out.println(types + " types, " + samples + " samples, " + failures + " failures");
    System.exit(failures == 0 && types == 16 && samples == 14 ? 0 : 1);
  }
}
