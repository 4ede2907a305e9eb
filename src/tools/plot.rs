//! A log-log scatter plot drawn into an 8-bit RGB image with a built-in 5 × 7 bitmap font (no
//! font files, no system libraries): axes, decade (or 1-2-5) ticks with labels, a grid, one
//! polyline per series with its points labelled, a legend and a title.

/// Width of the plots, pixels.
pub const PLOT_WIDTH: u32 = 800;
/// Height of the plots, pixels.
pub const PLOT_HEIGHT: u32 = 560;

/// One labelled point.
#[derive(Clone, Debug, PartialEq)]
pub struct PlotPoint {
    pub x: f64,
    pub y: f64,
    pub label: String,
}

/// A named series of points, joined in order.
#[derive(Clone, Debug, PartialEq)]
pub struct PlotSeries {
    pub name: String,
    pub points: Vec<PlotPoint>,
}

/// The rows of glyph `c` of the 5 × 7 font (bit 4 is the leftmost column); lowercase letters
/// are drawn as capitals, anything unknown as `?`.
#[must_use]
fn glyph(c: char) -> [u8; 7] {
    match c.to_ascii_uppercase() {
        ' ' => [0; 7],
        '0' => [0x0E, 0x11, 0x13, 0x15, 0x19, 0x11, 0x0E],
        '1' => [0x04, 0x0C, 0x04, 0x04, 0x04, 0x04, 0x0E],
        '2' => [0x0E, 0x11, 0x01, 0x02, 0x04, 0x08, 0x1F],
        '3' => [0x1F, 0x02, 0x04, 0x02, 0x01, 0x11, 0x0E],
        '4' => [0x02, 0x06, 0x0A, 0x12, 0x1F, 0x02, 0x02],
        '5' => [0x1F, 0x10, 0x1E, 0x01, 0x01, 0x11, 0x0E],
        '6' => [0x06, 0x08, 0x10, 0x1E, 0x11, 0x11, 0x0E],
        '7' => [0x1F, 0x01, 0x02, 0x04, 0x08, 0x08, 0x08],
        '8' => [0x0E, 0x11, 0x11, 0x0E, 0x11, 0x11, 0x0E],
        '9' => [0x0E, 0x11, 0x11, 0x0F, 0x01, 0x02, 0x0C],
        'A' => [0x0E, 0x11, 0x11, 0x1F, 0x11, 0x11, 0x11],
        'B' => [0x1E, 0x11, 0x11, 0x1E, 0x11, 0x11, 0x1E],
        'C' => [0x0E, 0x11, 0x10, 0x10, 0x10, 0x11, 0x0E],
        'D' => [0x1C, 0x12, 0x11, 0x11, 0x11, 0x12, 0x1C],
        'E' => [0x1F, 0x10, 0x10, 0x1E, 0x10, 0x10, 0x1F],
        'F' => [0x1F, 0x10, 0x10, 0x1E, 0x10, 0x10, 0x10],
        'G' => [0x0E, 0x11, 0x10, 0x17, 0x11, 0x11, 0x0F],
        'H' => [0x11, 0x11, 0x11, 0x1F, 0x11, 0x11, 0x11],
        'I' => [0x0E, 0x04, 0x04, 0x04, 0x04, 0x04, 0x0E],
        'J' => [0x07, 0x02, 0x02, 0x02, 0x02, 0x12, 0x0C],
        'K' => [0x11, 0x12, 0x14, 0x18, 0x14, 0x12, 0x11],
        'L' => [0x10, 0x10, 0x10, 0x10, 0x10, 0x10, 0x1F],
        'M' => [0x11, 0x1B, 0x15, 0x15, 0x11, 0x11, 0x11],
        'N' => [0x11, 0x11, 0x19, 0x15, 0x13, 0x11, 0x11],
        'O' => [0x0E, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0E],
        'P' => [0x1E, 0x11, 0x11, 0x1E, 0x10, 0x10, 0x10],
        'Q' => [0x0E, 0x11, 0x11, 0x11, 0x15, 0x12, 0x0D],
        'R' => [0x1E, 0x11, 0x11, 0x1E, 0x14, 0x12, 0x11],
        'S' => [0x0F, 0x10, 0x10, 0x0E, 0x01, 0x01, 0x1E],
        'T' => [0x1F, 0x04, 0x04, 0x04, 0x04, 0x04, 0x04],
        'U' => [0x11, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0E],
        'V' => [0x11, 0x11, 0x11, 0x11, 0x11, 0x0A, 0x04],
        'W' => [0x11, 0x11, 0x11, 0x15, 0x15, 0x15, 0x0A],
        'X' => [0x11, 0x11, 0x0A, 0x04, 0x0A, 0x11, 0x11],
        'Y' => [0x11, 0x11, 0x11, 0x0A, 0x04, 0x04, 0x04],
        'Z' => [0x1F, 0x01, 0x02, 0x04, 0x08, 0x10, 0x1F],
        '.' => [0x00, 0x00, 0x00, 0x00, 0x00, 0x0C, 0x0C],
        ',' => [0x00, 0x00, 0x00, 0x00, 0x0C, 0x04, 0x08],
        '-' => [0x00, 0x00, 0x00, 0x1F, 0x00, 0x00, 0x00],
        '+' => [0x00, 0x04, 0x04, 0x1F, 0x04, 0x04, 0x00],
        '=' => [0x00, 0x00, 0x1F, 0x00, 0x1F, 0x00, 0x00],
        ':' => [0x00, 0x0C, 0x0C, 0x00, 0x0C, 0x0C, 0x00],
        '(' => [0x02, 0x04, 0x08, 0x08, 0x08, 0x04, 0x02],
        ')' => [0x08, 0x04, 0x02, 0x02, 0x02, 0x04, 0x08],
        '/' => [0x00, 0x01, 0x02, 0x04, 0x08, 0x10, 0x00],
        '%' => [0x18, 0x19, 0x02, 0x04, 0x08, 0x13, 0x03],
        '_' => [0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x1F],
        _ => [0x0E, 0x11, 0x01, 0x02, 0x04, 0x00, 0x04],
    }
}

/// An RGB image being drawn on; writes outside it are dropped.
struct Canvas {
    width: u32,
    height: u32,
    rgb: Vec<u8>,
}

impl Canvas {
    fn new(width: u32, height: u32) -> Self {
        Self { width, height, rgb: vec![255; 3 * width as usize * height as usize] }
    }

    fn set(&mut self, x: i64, y: i64, color: [u8; 3]) {
        if x >= 0 && y >= 0 && x < i64::from(self.width) && y < i64::from(self.height) {
            let i = 3 * (y as usize * self.width as usize + x as usize);
            self.rgb[i..i + 3].copy_from_slice(&color);
        }
    }

    fn rectangle(&mut self, x0: i64, y0: i64, x1: i64, y1: i64, color: [u8; 3]) {
        for y in y0..=y1 {
            for x in x0..=x1 {
                self.set(x, y, color);
            }
        }
    }

    /// A line `thickness` pixels wide (a square pen along Bresenham's line).
    fn line(&mut self, (x0, y0): (i64, i64), (x1, y1): (i64, i64), thickness: i64, color: [u8; 3]) {
        let (dx, dy) = ((x1 - x0).abs(), -(y1 - y0).abs());
        let (sx, sy) = (if x0 < x1 { 1 } else { -1 }, if y0 < y1 { 1 } else { -1 });
        let (mut x, mut y, mut error) = (x0, y0, dx + dy);
        let half = thickness / 2;
        loop {
            self.rectangle(x - half, y - half, x - half + thickness - 1, y - half + thickness - 1, color);
            if x == x1 && y == y1 {
                break;
            }
            let e2 = 2 * error;
            if e2 >= dy {
                error += dy;
                x += sx;
            }
            if e2 <= dx {
                error += dx;
                y += sy;
            }
        }
    }

    fn disc(&mut self, (cx, cy): (i64, i64), radius: i64, color: [u8; 3]) {
        for y in -radius..=radius {
            for x in -radius..=radius {
                if x * x + y * y <= radius * radius {
                    self.set(cx + x, cy + y, color);
                }
            }
        }
    }

    /// Text with its top-left corner at (`x`, `y`), each font pixel `scale` × `scale`.
    fn text(&mut self, x: i64, y: i64, text: &str, scale: i64, color: [u8; 3]) {
        for (i, c) in text.chars().enumerate() {
            let rows = glyph(c);
            let left = x + i as i64 * 6 * scale;
            for (row, bits) in rows.iter().enumerate() {
                for column in 0..5 {
                    if bits & (0x10 >> column) != 0 {
                        let (px, py) = (left + column * scale, y + row as i64 * scale);
                        self.rectangle(px, py, px + scale - 1, py + scale - 1, color);
                    }
                }
            }
        }
    }

    /// Text rotated a quarter turn counter-clockwise (reading upward), its glyphs' tops to
    /// the left, starting at the bottom (`x`, `y`).
    fn text_upward(&mut self, x: i64, y: i64, text: &str, scale: i64, color: [u8; 3]) {
        for (i, c) in text.chars().enumerate() {
            let rows = glyph(c);
            let bottom = y - i as i64 * 6 * scale;
            for (row, bits) in rows.iter().enumerate() {
                for column in 0..5 {
                    if bits & (0x10 >> column) != 0 {
                        let (px, py) = (x + row as i64 * scale, bottom - column * scale);
                        self.rectangle(px, py - scale + 1, px + scale - 1, py, color);
                    }
                }
            }
        }
    }
}

/// The width in pixels of `text` at `scale`.
fn text_width(text: &str, scale: i64) -> i64 {
    (text.chars().count() as i64 * 6 - 1).max(0) * scale
}

/// A log axis over [lo, hi] (positive, lo < hi).
#[derive(Clone, Copy, Debug)]
struct LogAxis {
    lo: f64,
    hi: f64,
}

impl LogAxis {
    /// Bounds the positive `values` with a margin of 8 % of the span in log space (at least a
    /// tenth of a decade each side).
    fn covering(values: impl Iterator<Item = f64>) -> Self {
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for v in values.filter(|v| v.is_finite() && *v > 0.0) {
            lo = lo.min(v.log10());
            hi = hi.max(v.log10());
        }
        if !lo.is_finite() {
            (lo, hi) = (0.0, 1.0);
        }
        let margin = (0.08 * (hi - lo)).max(0.1);
        Self { lo: lo - margin, hi: hi + margin }
    }

    /// Where `v` falls, 0 at `lo` to 1 at `hi`.
    fn fraction(&self, v: f64) -> f64 {
        (v.log10() - self.lo) / (self.hi - self.lo)
    }

    /// Tick values: the decades inside the axis, or, with fewer than 3, the 1-2-5 steps, or
    /// with fewer than 3 of those every integer multiple of the decades.
    fn ticks(&self) -> Vec<f64> {
        for mantissas in [&[1.0][..], &[1.0, 2.0, 5.0], &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0]] {
            let mut ticks = Vec::new();
            for decade in (self.lo.floor() as i32)..=(self.hi.ceil() as i32) {
                for m in mantissas {
                    let v = m * 10f64.powi(decade);
                    if (self.lo..=self.hi).contains(&v.log10()) {
                        ticks.push(v);
                    }
                }
            }
            if ticks.len() >= 3 {
                return ticks;
            }
        }
        vec![10f64.powf(self.lo), 10f64.powf(0.5 * (self.lo + self.hi)), 10f64.powf(self.hi)]
    }
}

/// A tick label: plain decimals with as many digits as the value needs (`0.002`, `15`, `3e-7`).
#[must_use]
pub fn tick_label(v: f64) -> String {
    if v.is_nan() || v <= 0.0 || v.is_infinite() {
        return format!("{v}");
    }
    if !(1e-5..1e6).contains(&v) {
        return format!("{v:.0e}");
    }
    let decimals = (-v.log10().floor()).max(0.0) as usize + 1;
    let text = format!("{v:.decimals$}");
    let text = if text.contains('.') { text.trim_end_matches('0').trim_end_matches('.').to_owned() } else { text };
    text
}

const COLORS: [[u8; 3]; 4] = [[31, 119, 180], [230, 110, 0], [44, 160, 44], [200, 30, 40]];
const INK: [u8; 3] = [20, 20, 20];
const GRID: [u8; 3] = [225, 225, 225];

/// Draws the series on log-log axes into a [`PLOT_WIDTH`] × [`PLOT_HEIGHT`] RGB image (rows
/// top to bottom). Points with a non-positive or non-finite coordinate cannot be placed on
/// log axes and are left out.
#[must_use]
pub fn log_log_plot(title: &str, x_label: &str, y_label: &str, series: &[PlotSeries]) -> Vec<u8> {
    let (width, height) = (i64::from(PLOT_WIDTH), i64::from(PLOT_HEIGHT));
    let mut canvas = Canvas::new(PLOT_WIDTH, PLOT_HEIGHT);
    let (left, right, top, bottom) = (100i64, width - 30, 50i64, height - 70);
    let placeable = |p: &&PlotPoint| p.x.is_finite() && p.y.is_finite() && p.x > 0.0 && p.y > 0.0;
    let all = || series.iter().flat_map(|s| s.points.iter().filter(placeable));
    let x_axis = LogAxis::covering(all().map(|p| p.x));
    let y_axis = LogAxis::covering(all().map(|p| p.y));
    let to_pixel = |p: &PlotPoint| -> (i64, i64) {
        let fx = x_axis.fraction(p.x);
        let fy = y_axis.fraction(p.y);
        (left + (fx * (right - left) as f64).round() as i64, bottom - (fy * (bottom - top) as f64).round() as i64)
    };
    for &t in &x_axis.ticks() {
        let x = left + (x_axis.fraction(t) * (right - left) as f64).round() as i64;
        canvas.line((x, top), (x, bottom), 1, GRID);
        canvas.line((x, bottom), (x, bottom + 6), 1, INK);
        let label = tick_label(t);
        canvas.text(x - text_width(&label, 2) / 2, bottom + 12, &label, 2, INK);
    }
    for &t in &y_axis.ticks() {
        let y = bottom - (y_axis.fraction(t) * (bottom - top) as f64).round() as i64;
        canvas.line((left, y), (right, y), 1, GRID);
        canvas.line((left - 6, y), (left, y), 1, INK);
        let label = tick_label(t);
        canvas.text(left - 10 - text_width(&label, 2), y - 7, &label, 2, INK);
    }
    canvas.line((left, top), (left, bottom), 2, INK);
    canvas.line((left, bottom), (right, bottom), 2, INK);
    canvas.line((left, top), (right, top), 1, INK);
    canvas.line((right, top), (right, bottom), 1, INK);
    canvas.text((width - text_width(title, 2)) / 2, 16, title, 2, INK);
    canvas.text((left + right - text_width(x_label, 2)) / 2, height - 26, x_label, 2, INK);
    canvas.text_upward(12, (top + bottom + text_width(y_label, 2)) / 2, y_label, 2, INK);
    for (i, s) in series.iter().enumerate() {
        let color = COLORS[i % COLORS.len()];
        let points: Vec<&PlotPoint> = s.points.iter().filter(placeable).collect();
        for pair in points.windows(2) {
            canvas.line(to_pixel(pair[0]), to_pixel(pair[1]), 2, color);
        }
        for p in &points {
            let (x, y) = to_pixel(p);
            canvas.disc((x, y), 5, color);
            canvas.text(x + 8, y - 18, &p.label, 2, color);
        }
        // Legend, top right inside the plot.
        let legend_y = top + 10 + 22 * i as i64;
        let legend_x = right - 20 - text_width(&s.name, 2) - 24;
        canvas.disc((legend_x, legend_y + 7), 5, color);
        canvas.text(legend_x + 14, legend_y, &s.name, 2, color);
    }
    canvas.rgb
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tick_labels_are_short_decimals() {
        assert_eq!(tick_label(0.002), "0.002");
        assert_eq!(tick_label(0.05), "0.05");
        assert_eq!(tick_label(1.0), "1");
        assert_eq!(tick_label(20.0), "20");
        assert_eq!(tick_label(3e-7), "3e-7");
    }

    #[test]
    fn ticks_lie_inside_the_axis_and_there_are_at_least_three() {
        for (lo, hi) in [(-3.2, 0.4), (0.1, 0.5), (-2.05, -1.95)] {
            let axis = LogAxis { lo, hi };
            let ticks = axis.ticks();
            assert!(ticks.len() >= 3, "{lo}..{hi}: {ticks:?}");
            assert!(ticks.iter().all(|t| t.log10() >= lo - 1e-9 && t.log10() <= hi + 1e-9), "{ticks:?}");
        }
    }

    #[test]
    fn a_plot_has_the_documented_size_and_draws_its_series_colour_at_each_point() {
        let series = vec![PlotSeries {
            name: "samples".into(),
            points: vec![PlotPoint { x: 0.5, y: 0.01, label: "16".into() }, PlotPoint { x: 2.0, y: 0.004, label: "64".into() }],
        }];
        let rgb = log_log_plot("TITLE", "SECONDS", "RMSE", &series);
        assert_eq!(rgb.len(), 3 * (PLOT_WIDTH * PLOT_HEIGHT) as usize);
        let count = rgb.chunks(3).filter(|p| *p == COLORS[0]).count();
        assert!(count > 200, "the series is drawn ({count} pixels)");
        // Non-placeable points are skipped, not a panic.
        let bad = vec![PlotSeries { name: "x".into(), points: vec![PlotPoint { x: 0.0, y: -1.0, label: "0".into() }] }];
        assert_eq!(log_log_plot("T", "X", "Y", &bad).len(), rgb.len());
    }
}
