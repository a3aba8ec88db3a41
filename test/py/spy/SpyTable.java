// Starts lcm-spy (lcm.spy.Spy, as script/auv-spy does) and, when a line (or the end) comes on
// standard input, reads what its window shows: the rows of its channel table as the table itself gives them (getValueAt,
// the cells it draws) and a screenshot of the window taken from the X server (java.awt.Robot),
// with, for each row, how many of its pixels differ from the row's background (its text drawn).
//   java -cp lcm.jar:auv-lcmtypes.jar:DIR SpyTable SCREENSHOT.png [lcm-spy's arguments]
// Prints "title\t...", "columns\t...", one "row\t<cells...>\tinked=N" a row, then exits.
import java.awt.Color;
import java.awt.Component;
import java.awt.Container;
import java.awt.Frame;
import java.awt.Point;
import java.awt.Rectangle;
import java.awt.Robot;
import java.awt.Window;
import java.awt.image.BufferedImage;
import java.io.BufferedReader;
import java.io.File;
import java.io.InputStreamReader;
import java.util.ArrayList;
import java.util.Arrays;
import java.util.HashMap;
import java.util.List;
import java.util.Map;
import javax.imageio.ImageIO;
import javax.swing.JTable;
import javax.swing.SwingUtilities;

public class SpyTable {
    static JTable findTable(Component c) {
        if (c instanceof JTable) return (JTable) c;
        if (c instanceof Container)
            for (Component k : ((Container) c).getComponents()) {
                JTable t = findTable(k);
                if (t != null) return t;
            }
        return null;
    }

    // Pixels of the region that are not its most common colour.
    static int inked(BufferedImage img, Rectangle r) {
        Map<Integer, Integer> n = new HashMap<>();
        int total = 0;
        for (int y = Math.max(0, r.y); y < Math.min(img.getHeight(), r.y + r.height); y++)
            for (int x = Math.max(0, r.x); x < Math.min(img.getWidth(), r.x + r.width); x++) {
                n.merge(img.getRGB(x, y), 1, Integer::sum);
                total++;
            }
        int most = 0;
        for (int v : n.values()) most = Math.max(most, v);
        return total - most;
    }

    public static void main(String[] args) throws Exception {
        File shot = new File(args[0]);
        lcm.spy.Spy.main(Arrays.copyOfRange(args, 1, args.length));
        System.out.println("started");
        System.out.flush();
        new BufferedReader(new InputStreamReader(System.in)).readLine();
        List<String> out = new ArrayList<>();
        SwingUtilities.invokeAndWait(() -> {
            for (Window w : Window.getWindows()) {
                JTable t = findTable(w);
                if (t == null || !w.isShowing()) continue;
                out.add("title\t" + (w instanceof Frame ? ((Frame) w).getTitle() : ""));
                StringBuilder cols = new StringBuilder("columns");
                for (int c = 0; c < t.getColumnCount(); c++) cols.append('\t').append(t.getColumnName(c));
                out.add(cols.toString());
                BufferedImage img;
                Point origin;
                try {
                    origin = w.getLocationOnScreen();
                    img = new Robot().createScreenCapture(new Rectangle(origin, w.getSize()));
                    ImageIO.write(img, "png", shot);
                } catch (Exception e) {
                    out.add("error\tno screenshot: " + e);
                    return;
                }
                for (int r = 0; r < t.getRowCount(); r++) {
                    StringBuilder row = new StringBuilder("row");
                    for (int c = 0; c < t.getColumnCount(); c++) row.append('\t').append(t.getValueAt(r, c));
                    Rectangle cell = t.getCellRect(r, 0, true);
                    Point at = SwingUtilities.convertPoint(t, cell.getLocation(), w);
                    Rectangle onShot = new Rectangle(at.x, at.y, t.getWidth(), cell.height);
                    row.append("\tinked=").append(t.getVisibleRect().intersects(cell) ? inked(img, onShot) : -1);
                    out.add(row.toString());
                }
            }
        });
        for (String line : out) System.out.println(line);
        System.out.flush();
        System.exit(0);
    }
}
