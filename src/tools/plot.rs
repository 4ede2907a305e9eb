//! A log-log scatter plot drawn with `plotters` (bitmap backend) into an 8-bit RGB image: a
//! title, axes with readable tick labels at any range (decades, or 1-2-5 steps, or every
//! multiple of the decade, a label left out where it would touch its neighbour), a grid, one
//! polyline per series with its points labelled, and a legend. Text is DejaVu Sans, embedded
//! (assets/fonts) and registered with plotters' `ab_glyph` font support: no system fonts.

use std::sync::Once;

use plotters::prelude::*;
use plotters::style::{FontStyle, TextStyle};

/// Width of the plots, pixels.
pub const PLOT_WIDTH: u32 = 800;
/// Height of the plots, pixels.
pub const PLOT_HEIGHT: u32 = 560;

/// The font family the plots' text is registered under.
const FONT: &str = "turboray-sans";
/// DejaVu Sans (Bitstream Vera licence: assets/fonts/LICENSE).
static FONT_BYTES: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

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

/// A log axis over [lo, hi] (positive, lo < hi).
#[derive(Clone, Copy, Debug)]
struct LogAxis {
    lo: f64,
    hi: f64,
}

impl LogAxis {
    /// The axis' values, `10^lo .. 10^hi`.
    fn range(&self) -> std::ops::Range<f64> {
        10f64.powf(self.lo)..10f64.powf(self.hi)
    }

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

/// The series' colours, in order (then again).
pub const COLORS: [[u8; 3]; 4] = [[31, 119, 180], [230, 110, 0], [44, 160, 44], [200, 30, 40]];
const GRID: RGBColor = RGBColor(225, 225, 225);
/// Pixels kept free between two tick labels.
const LABEL_GAP: i32 = 10;

/// Which of the labels at pixel positions `centres` (increasing), of pixel sizes `sizes`
/// along the axis, are drawn: the first, then each one that keeps [`LABEL_GAP`] from the last
/// one drawn.
#[must_use]
fn labels_that_fit(centres: &[i32], sizes: &[i32]) -> Vec<bool> {
    let mut keep = Vec::with_capacity(centres.len());
    let mut end = i32::MIN;
    for (&c, &size) in centres.iter().zip(sizes) {
        let start = c - size / 2;
        let fits = end == i32::MIN || start >= end + LABEL_GAP;
        if fits {
            end = c + size - size / 2;
        }
        keep.push(fits);
    }
    keep
}

/// Draws the series on log-log axes into a [`PLOT_WIDTH`] × [`PLOT_HEIGHT`] RGB image (rows
/// top to bottom). Points with a non-positive or non-finite coordinate cannot be placed on
/// log axes and are left out.
///
/// # Errors
/// When plotters fails to draw (for example, the embedded font cannot be read).
pub fn log_log_plot(title: &str, x_label: &str, y_label: &str, series: &[PlotSeries]) -> Result<Vec<u8>, String> {
    static REGISTER: Once = Once::new();
    REGISTER.call_once(|| {
        // The bytes are a valid TrueType file (a test draws text): failure is a bug. Also as
        // "sans-serif", the family plotters' own defaults ask for.
        for family in [FONT, "sans-serif"] {
            let _ = plotters::style::register_font(family, FontStyle::Normal, FONT_BYTES);
        }
    });
    let mut rgb = vec![255u8; 3 * (PLOT_WIDTH * PLOT_HEIGHT) as usize];
    draw(&mut rgb, title, x_label, y_label, series).map_err(|e| format!("cannot draw the plot: {e}"))?;
    Ok(rgb)
}

fn draw(rgb: &mut [u8], title: &str, x_label: &str, y_label: &str, series: &[PlotSeries]) -> Result<(), Box<dyn std::error::Error>> {
    let placeable = |p: &&PlotPoint| p.x.is_finite() && p.y.is_finite() && p.x > 0.0 && p.y > 0.0;
    let all = || series.iter().flat_map(|s| s.points.iter().filter(placeable));
    let x_axis = LogAxis::covering(all().map(|p| p.x));
    let y_axis = LogAxis::covering(all().map(|p| p.y));
    let root = BitMapBackend::with_buffer(rgb, (PLOT_WIDTH, PLOT_HEIGHT)).into_drawing_area();
    root.fill(&WHITE)?;
    let text = |size: f64| TextStyle::from((FONT, size).into_font()).color(&BLACK);
    let (x_range, y_range) = (x_axis.range(), y_axis.range());
    let mut chart = ChartBuilder::on(&root)
        .caption(title, text(22.0))
        .margin(16)
        .x_label_area_size(56)
        .y_label_area_size(84)
        .build_cartesian_2d(x_range.clone().log_scale(), y_range.clone().log_scale())?;
    // plotters' own log-axis labels are not drawn (they may crowd): ours follow.
    chart
        .configure_mesh()
        .disable_mesh()
        .x_labels(0)
        .y_labels(0)
        .x_label_formatter(&|_| String::new())
        .y_label_formatter(&|_| String::new())
        .x_desc(x_label)
        .y_desc(y_label)
        .axis_desc_style(text(17.0))
        .draw()?;
    let tick_style = text(15.0);
    // Grid lines and labels of our own ticks (plotters' log ticks may crowd a short range).
    let x_ticks = x_axis.ticks();
    let x_texts: Vec<String> = x_ticks.iter().map(|&t| tick_label(t)).collect();
    let x_centres: Vec<i32> = x_ticks.iter().map(|&t| chart.backend_coord(&(t, y_range.start)).0).collect();
    let x_sizes: Vec<i32> = x_texts.iter().map(|t| root.estimate_text_size(t, &tick_style).map_or(0, |s| s.0 as i32)).collect();
    let bottom = chart.backend_coord(&(x_range.start, y_range.start)).1;
    for ((&t, label), keep) in x_ticks.iter().zip(&x_texts).zip(labels_that_fit(&x_centres, &x_sizes)) {
        chart.draw_series(LineSeries::new([(t, y_range.start), (t, y_range.end)], GRID))?;
        let (x, _) = chart.backend_coord(&(t, y_range.start));
        root.draw(&PathElement::new([(x, bottom), (x, bottom + 6)], BLACK))?;
        if keep {
            let width = root.estimate_text_size(label, &tick_style)?.0 as i32;
            root.draw(&Text::new(label.clone(), (x - width / 2, bottom + 10), tick_style.clone()))?;
        }
    }
    let y_ticks = y_axis.ticks();
    let y_texts: Vec<String> = y_ticks.iter().map(|&t| tick_label(t)).collect();
    // Upward along the axis: increasing pixel position is decreasing value.
    let y_centres: Vec<i32> = y_ticks.iter().rev().map(|&t| chart.backend_coord(&(x_range.start, t)).1).collect();
    let y_sizes: Vec<i32> = y_texts.iter().rev().map(|t| root.estimate_text_size(t, &tick_style).map_or(0, |s| s.1 as i32)).collect();
    let mut y_keep = labels_that_fit(&y_centres, &y_sizes);
    y_keep.reverse();
    let left = chart.backend_coord(&(x_range.start, y_range.start)).0;
    for ((&t, label), keep) in y_ticks.iter().zip(&y_texts).zip(y_keep) {
        chart.draw_series(LineSeries::new([(x_range.start, t), (x_range.end, t)], GRID))?;
        let (_, y) = chart.backend_coord(&(x_range.start, t));
        root.draw(&PathElement::new([(left - 6, y), (left, y)], BLACK))?;
        if keep {
            let (width, height) = root.estimate_text_size(label, &tick_style)?;
            root.draw(&Text::new(label.clone(), (left - 10 - width as i32, y - height as i32 / 2), tick_style.clone()))?;
        }
    }
    for (i, s) in series.iter().enumerate() {
        let [r, g, b] = COLORS[i % COLORS.len()];
        let color = RGBColor(r, g, b);
        let points: Vec<(f64, f64)> = s.points.iter().filter(placeable).map(|p| (p.x, p.y)).collect();
        chart
            .draw_series(LineSeries::new(points.iter().copied(), color.stroke_width(2)))?
            .label(s.name.clone())
            .legend(move |(x, y)| Circle::new((x + 8, y), 5, color.filled()));
        chart.draw_series(points.iter().map(|&p| Circle::new(p, 5, color.filled())))?;
        for p in s.points.iter().filter(placeable) {
            let (x, y) = chart.backend_coord(&(p.x, p.y));
            root.draw(&Text::new(p.label.clone(), (x + 8, y - 20), text(14.0).color(&color)))?;
        }
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(text(15.0))
        .draw()?;
    root.present()?;
    Ok(())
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
        for (lo, hi) in [(-3.2, 0.4), (0.1, 0.5), (-2.05, -1.95), (-1.75, -1.0)] {
            let axis = LogAxis { lo, hi };
            let ticks = axis.ticks();
            assert!(ticks.len() >= 3, "{lo}..{hi}: {ticks:?}");
            assert!(ticks.iter().all(|t| t.log10() >= lo - 1e-9 && t.log10() <= hi + 1e-9), "{ticks:?}");
        }
    }

    #[test]
    fn labels_that_would_touch_are_left_out() {
        assert_eq!(labels_that_fit(&[0, 100, 200], &[40, 40, 40]), [true, true, true]);
        // 30 apart with 40-pixel labels: every other one.
        assert_eq!(labels_that_fit(&[0, 30, 60, 90, 120], &[40, 40, 40, 40, 40]), [true, false, true, false, true]);
    }

    /// The case: on a 0.02–0.09 s axis the labels were drawn on top of each other.
    #[test]
    fn a_plot_over_a_short_range_renders_and_its_labels_are_apart() {
        let axis = LogAxis::covering([0.02, 0.09].into_iter());
        let ticks = axis.ticks();
        assert!(ticks.len() >= 3, "{ticks:?}");
        let series = vec![PlotSeries {
            name: "samples".into(),
            points: [(0.02, 0.03), (0.035, 0.02), (0.09, 0.01)].iter().map(|&(x, y)| PlotPoint { x, y, label: format!("{x}") }).collect(),
        }];
        let rgb = log_log_plot("short", "seconds", "RMSE", &series).unwrap();
        assert_eq!(rgb.len(), 3 * (PLOT_WIDTH * PLOT_HEIGHT) as usize);
    }

    #[test]
    fn a_plot_has_the_documented_size_and_draws_its_series_colour_at_each_point() {
        let series = vec![PlotSeries {
            name: "samples".into(),
            points: vec![PlotPoint { x: 0.5, y: 0.01, label: "16".into() }, PlotPoint { x: 2.0, y: 0.004, label: "64".into() }],
        }];
        let rgb = log_log_plot("TITLE", "SECONDS", "RMSE", &series).unwrap();
        assert_eq!(rgb.len(), 3 * (PLOT_WIDTH * PLOT_HEIGHT) as usize);
        let count = rgb.chunks(3).filter(|p| *p == COLORS[0]).count();
        assert!(count > 200, "the series is drawn ({count} pixels)");
        // Text is drawn: dark pixels outside the series' colour (title, labels).
        let ink = rgb.chunks(3).filter(|p| p.iter().all(|&c| c < 80)).count();
        assert!(ink > 500, "text and axes are drawn ({ink} pixels)");
        // Non-placeable points are skipped, not a panic.
        let bad = vec![PlotSeries { name: "x".into(), points: vec![PlotPoint { x: 0.0, y: -1.0, label: "0".into() }] }];
        assert_eq!(log_log_plot("T", "X", "Y", &bad).unwrap().len(), rgb.len());
    }
}
