//! Line charts as SVG or PNG files, for `--plot DIR` and the reports.
//!
//! SVG is the default: text stays text and the browser draws it. PNG (for slides and
//! documents that take no SVG) is drawn with the bitmap backend and a font compiled
//! into the binary (`validate/fonts`, DejaVu Sans cut to Latin, Greek and symbols), so
//! neither format needs fontconfig or system fonts.

use std::path::Path;
use std::sync::Once;

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::{Result, ValidateError};

/// One line of a chart.
#[derive(Debug, Clone, Copy)]
pub struct Line<'a> {
    /// Legend text (empty: none).
    pub label: &'a str,
    /// x values.
    pub x: &'a [f64],
    /// y values.
    pub y: &'a [f64],
}

/// Axes of a chart.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Scale {
    #[default]
    /// Linear axes.
    Linear,
    /// Logarithmic y (spectra); non-positive values are left out.
    LogY,
    /// Logarithmic x and y.
    LogLog,
    /// Logarithmic x, linear y (a phase or a coherence over frequency).
    LogX,
}

/// A chart to draw.
#[derive(Debug, Clone, Default)]
pub struct Chart<'a> {
    /// Title.
    pub title: &'a str,
    /// x axis label.
    pub x_label: &'a str,
    /// y axis label.
    pub y_label: &'a str,
    /// The lines.
    pub lines: Vec<Line<'a>>,
    /// Axis scales.
    pub scale: Scale,
    /// Marked points (detected peaks, say), drawn as dots after the lines, each set
    /// in the next colour.
    pub points: Vec<Line<'a>>,
}

/// The font PNG text is drawn with.
const FONT: &[u8] = include_bytes!("../fonts/DejaVuSans-subset.ttf");

fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The bytes are compiled in and parsed by the unit test, so this cannot fail
        // at run time unless the file in the repository is replaced by a bad one.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

/// Category-10 colours (as matplotlib's default cycle, blue, red and green first), so
/// the nine tests of a rig campaign get nine different colours; past ten they repeat.
const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// At most this many points per line are drawn (evenly decimated, keeping each
/// stretch's extremes), so an hour at 1280 Hz stays a small file.
const MAX_POINTS: usize = 4000;

fn decimate(x: &[f64], y: &[f64]) -> Vec<(f64, f64)> {
    let n = x.len().min(y.len());
    if n <= MAX_POINTS {
        return (0..n).map(|i| (x[i], y[i])).collect();
    }
    let per = n.div_ceil(MAX_POINTS / 2);
    let mut out = Vec::with_capacity(MAX_POINTS + 2);
    for c in (0..n).step_by(per) {
        let end = (c + per).min(n);
        let (mut lo, mut hi) = (c, c);
        for i in c..end {
            if y[i] < y[lo] {
                lo = i;
            }
            if y[i] > y[hi] {
                hi = i;
            }
        }
        let (a, b) = if lo < hi { (lo, hi) } else { (hi, lo) };
        out.push((x[a], y[a]));
        if b != a {
            out.push((x[b], y[b]));
        }
    }
    out
}

/// Draw `chart` into `path`, 900 × 500: PNG when the path ends in `.png`, else SVG.
pub fn draw(path: &Path, chart: &Chart) -> Result<()> {
    register_font();
    let err = |message: String| ValidateError::Plot { path: path.to_path_buf(), message };
    if path.extension().is_some_and(|e| e.eq_ignore_ascii_case("png")) {
        render(BitMapBackend::new(path, (900, 500)).into_drawing_area(), chart, &err)
    } else {
        render(SVGBackend::new(path, (900, 500)).into_drawing_area(), chart, &err)
    }
}

/// Charts stacked one above another in one file, each 900 × 320 (a frequency
/// response's magnitude, phase and coherence on one x axis): PNG for `.png`, else SVG.
pub fn draw_stacked(path: &Path, charts: &[Chart]) -> Result<()> {
    register_font();
    let err = |message: String| ValidateError::Plot { path: path.to_path_buf(), message };
    let size = (900, 320 * charts.len().max(1) as u32);
    let png = path.extension().is_some_and(|e| e.eq_ignore_ascii_case("png"));
    macro_rules! stack {
        ($root:expr) => {{
            let root = $root.into_drawing_area();
            root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
            for (area, chart) in root.split_evenly((charts.len().max(1), 1)).into_iter().zip(charts) {
                render_into(&area, chart, &err)?;
            }
            root.present().map_err(|e| err(e.to_string()))
        }};
    }
    if png { stack!(BitMapBackend::new(path, size)) } else { stack!(SVGBackend::new(path, size)) }
}

/// The same chart as SVG and, with `png`, also as PNG beside it (same stem).
pub fn draw_with_png(path: &Path, chart: &Chart, png: bool) -> Result<()> {
    draw(path, chart)?;
    if png {
        draw(&path.with_extension("png"), chart)?;
    }
    Ok(())
}

fn render<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    chart: &Chart,
    err: &dyn Fn(String) -> ValidateError,
) -> Result<()> {
    root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
    render_into(&root, chart, err)?;
    root.present().map_err(|e| err(e.to_string()))?;
    Ok(())
}

fn render_into<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    chart: &Chart,
    err: &dyn Fn(String) -> ValidateError,
) -> Result<()> {
    let keep = |x: f64, y: f64| {
        x.is_finite()
            && y.is_finite()
            && match chart.scale {
                Scale::Linear => true,
                Scale::LogY => y > 0.0,
                Scale::LogLog => x > 0.0 && y > 0.0,
                Scale::LogX => x > 0.0,
            }
    };
    let filtered = |ls: &[Line]| -> Vec<(String, Vec<(f64, f64)>)> {
        ls.iter()
            .map(|l| (l.label.to_string(), decimate(l.x, l.y).into_iter().filter(|&(x, y)| keep(x, y)).collect()))
            .collect()
    };
    let (lines, points) = (filtered(&chart.lines), filtered(&chart.points));
    let all: Vec<(f64, f64)> = lines.iter().chain(&points).flat_map(|(_, p)| p.iter().copied()).collect();
    if all.is_empty() {
        return Err(err("no finite points to plot".into()));
    }
    let (mut x0, mut x1, mut y0, mut y1) = all
        .iter()
        .fold((f64::MAX, f64::MIN, f64::MAX, f64::MIN), |a, &(x, y)| (a.0.min(x), a.1.max(x), a.2.min(y), a.3.max(y)));
    if x1 <= x0 {
        x1 = x0 + 1.0;
    }
    if y1 <= y0 {
        let d = if y0 == 0.0 { 1.0 } else { y0.abs() * 0.1 };
        (y0, y1) = (y0 - d, y1 + d);
    } else if matches!(chart.scale, Scale::Linear | Scale::LogX) {
        let pad = 0.05 * (y1 - y0);
        (y0, y1) = (y0 - pad, y1 + pad);
    }
    if chart.scale == Scale::LogLog && x0 <= 0.0 {
        x0 = x1 * 1e-3;
    }
    let mut builder = ChartBuilder::on(root);
    builder.caption(chart.title, ("sans-serif", 20)).margin(12).x_label_area_size(40).y_label_area_size(70);
    macro_rules! body {
        ($ctx:expr) => {{
            let mut ctx = $ctx.map_err(|e| err(e.to_string()))?;
            let log_y = matches!(chart.scale, Scale::LogY | Scale::LogLog);
            let log_x = matches!(chart.scale, Scale::LogLog | Scale::LogX);
            let short = |v: &f64| {
                if v.abs() >= 1e4 || (v.abs() < 1e-2 && *v != 0.0) { format!("{v:.0e}") } else { format!("{v}") }
            };
            let mut mesh = ctx.configure_mesh();
            mesh.x_desc(chart.x_label).y_desc(chart.y_label).light_line_style(RGBColor(235, 235, 235));
            if log_y {
                mesh.y_label_formatter(&short);
            }
            if log_x {
                mesh.x_label_formatter(&short);
            }
            mesh.draw().map_err(|e| err(e.to_string()))?;
            // A line without a label continues the style of the one before it (the
            // lower edge of a corridor) and gets no legend entry of its own.
            let mut color_index = 0;
            for (i, (label, points)) in lines.iter().enumerate() {
                if i > 0 && !label.is_empty() {
                    color_index += 1;
                }
                let color = PALETTE[color_index % PALETTE.len()];
                let series = ctx
                    .draw_series(LineSeries::new(points.iter().copied(), color.stroke_width(1)))
                    .map_err(|e| err(e.to_string()))?;
                if !label.is_empty() {
                    series
                        .label(label.as_str())
                        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2)));
                }
            }
            for (label, marks) in &points {
                color_index += 1;
                let color = PALETTE[color_index % PALETTE.len()];
                let series = ctx
                    .draw_series(marks.iter().map(|&p| Circle::new(p, 4, color.filled())))
                    .map_err(|e| err(e.to_string()))?;
                if !label.is_empty() {
                    series.label(label.as_str()).legend(move |(x, y)| Circle::new((x + 9, y), 4, color.filled()));
                }
            }
            if lines.iter().chain(&points).any(|(l, _)| !l.is_empty()) {
                ctx.configure_series_labels()
                    .background_style(WHITE.mix(0.85))
                    .border_style(BLACK)
                    .draw()
                    .map_err(|e| err(e.to_string()))?;
            }
        }};
    }
    match chart.scale {
        Scale::Linear => body!(builder.build_cartesian_2d(x0..x1, y0..y1)),
        Scale::LogY => body!(builder.build_cartesian_2d(x0..x1, (y0..y1).log_scale())),
        Scale::LogLog => body!(builder.build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale())),
        Scale::LogX => body!(builder.build_cartesian_2d((x0..x1).log_scale(), y0..y1)),
    }
    Ok(())
}

/// Counts over a grid of bins (a rainflow matrix), drawn as coloured cells.
#[derive(Debug, Clone, Copy)]
pub struct Heatmap<'a> {
    /// Title.
    pub title: &'a str,
    /// x axis label.
    pub x_label: &'a str,
    /// y axis label.
    pub y_label: &'a str,
    /// Bin edges along x, one more than the columns.
    pub x_edges: &'a [f64],
    /// Bin edges along y, one more than the rows.
    pub y_edges: &'a [f64],
    /// `counts[i][j]`: the cell of x bin `i` and y bin `j`.
    pub counts: &'a [Vec<f64>],
}

/// The colour of a cell holding a share `u` in [0, 1] of the decades between the
/// smallest and the largest count: pale yellow through orange to dark red.
fn heat(u: f64) -> RGBColor {
    let stops = [(255.0, 237.0, 160.0), (254.0, 178.0, 76.0), (240.0, 59.0, 32.0), (128.0, 0.0, 38.0)];
    let x = u.clamp(0.0, 1.0) * (stops.len() - 1) as f64;
    let k = (x.floor() as usize).min(stops.len() - 2);
    let f = x - k as f64;
    let mix = |a: f64, b: f64| (a + (b - a) * f).round() as u8;
    RGBColor(mix(stops[k].0, stops[k + 1].0), mix(stops[k].1, stops[k + 1].1), mix(stops[k].2, stops[k + 1].2))
}

/// Draw `map` into `path` (SVG, or PNG for `.png`), 900 × 600: each non-empty cell in
/// a colour by the logarithm of its count (a rainflow matrix spans decades), empty
/// cells left white, and a scale of the counts on the right.
pub fn draw_heatmap(path: &Path, map: &Heatmap) -> Result<()> {
    register_font();
    let err = |message: String| ValidateError::Plot { path: path.to_path_buf(), message };
    if path.extension().is_some_and(|e| e.eq_ignore_ascii_case("png")) {
        render_heatmap(BitMapBackend::new(path, (900, 600)).into_drawing_area(), map, &err)
    } else {
        render_heatmap(SVGBackend::new(path, (900, 600)).into_drawing_area(), map, &err)
    }
}

fn render_heatmap<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    map: &Heatmap,
    err: &dyn Fn(String) -> ValidateError,
) -> Result<()> {
    let (nx, ny) = (map.x_edges.len().saturating_sub(1), map.y_edges.len().saturating_sub(1));
    if nx == 0 || ny == 0 || map.counts.len() != nx || map.counts.iter().any(|r| r.len() != ny) {
        return Err(err(format!("a {}×{} grid needs {nx}×{ny} counts", map.x_edges.len(), map.y_edges.len())));
    }
    let cells: Vec<(usize, usize, f64)> = map
        .counts
        .iter()
        .enumerate()
        .flat_map(|(i, r)| r.iter().enumerate().map(move |(j, c)| (i, j, *c)))
        .filter(|(_, _, c)| c.is_finite() && *c > 0.0)
        .collect();
    if cells.is_empty() {
        return Err(err("no cycles to plot: every cell is empty".into()));
    }
    let (lo, hi) = cells.iter().fold((f64::MAX, f64::MIN), |(a, b), (_, _, c)| (a.min(*c), b.max(*c)));
    let (l0, l1) = (lo.log10(), hi.log10());
    let share = |c: f64| if l1 > l0 { (c.log10() - l0) / (l1 - l0) } else { 1.0 };
    root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
    let (area, bar) = root.split_horizontally(800);
    let (x0, x1) = (map.x_edges[0], map.x_edges[nx]);
    let (y0, y1) = (map.y_edges[0], map.y_edges[ny]);
    let mut ctx = ChartBuilder::on(&area)
        .caption(map.title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| err(e.to_string()))?;
    ctx.configure_mesh()
        .x_desc(map.x_label)
        .y_desc(map.y_label)
        .light_line_style(RGBColor(240, 240, 240))
        .draw()
        .map_err(|e| err(e.to_string()))?;
    ctx.draw_series(cells.iter().map(|&(i, j, c)| {
        Rectangle::new(
            [(map.x_edges[i], map.y_edges[j]), (map.x_edges[i + 1], map.y_edges[j + 1])],
            heat(share(c)).filled(),
        )
    }))
    .map_err(|e| err(e.to_string()))?;
    // The scale: ten steps from the fewest cycles to the most, labelled at its ends.
    let mut scale = ChartBuilder::on(&bar)
        .margin_top(44)
        .margin_bottom(52)
        .margin_right(40)
        .y_label_area_size(0)
        .build_cartesian_2d(0.0..1.0, 0.0..1.0)
        .map_err(|e| err(e.to_string()))?;
    scale
        .draw_series((0..10).map(|k| {
            let u = k as f64 / 10.0;
            Rectangle::new([(0.0, u), (1.0, u + 0.1)], heat(u + 0.05).filled())
        }))
        .map_err(|e| err(e.to_string()))?;
    let label = |v: f64| if v >= 1e4 { format!("{v:.1e}") } else { format!("{v:.3}") };
    for (v, y) in [(hi, 1.0), (lo, 0.0)] {
        scale
            .draw_series(std::iter::once(Text::new(label(v), (0.0, y), ("sans-serif", 12))))
            .map_err(|e| err(e.to_string()))?;
    }
    root.present().map_err(|e| err(e.to_string()))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A heat map: one filled cell per non-empty bin, coloured by its count's
    /// logarithm (the fewest cycles pale, the most dark), the title and the axes.
    #[test]
    fn a_heatmap_draws_each_nonempty_cell_in_its_colour() {
        let dir = tempfile::tempdir().unwrap();
        let edges: Vec<f64> = (0..=4).map(f64::from).collect();
        let mut counts = vec![vec![0.0; 4]; 4];
        counts[0][1] = 1.0;
        counts[2][3] = 1000.0;
        counts[3][0] = 10.0;
        let path = dir.path().join("m.svg");
        let map = Heatmap {
            title: "Rainflow matrix",
            x_label: "range [N]",
            y_label: "mean [N]",
            x_edges: &edges,
            y_edges: &edges,
            counts: &counts,
        };
        draw_heatmap(&path, &map).unwrap();
        let svg = std::fs::read_to_string(&path).unwrap();
        for text in ["Rainflow matrix", "range [N]", "mean [N]"] {
            assert!(svg.contains(text), "missing {text}");
        }
        let hex = |c: RGBColor| format!("#{:02X}{:02X}{:02X}", c.0, c.1, c.2);
        // The three cells in the scale's colours at 0, 1/3 and 1 of its three decades.
        for u in [0.0, 1.0 / 3.0, 1.0] {
            assert!(svg.contains(&hex(heat(u))), "no cell coloured {}", hex(heat(u)));
        }
        assert_eq!(heat(0.0), RGBColor(255, 237, 160));
        assert_eq!(heat(1.0), RGBColor(128, 0, 38));
        draw_heatmap(&dir.path().join("m.png"), &map).unwrap();
        let empty = vec![vec![0.0; 4]; 4];
        let e = draw_heatmap(&dir.path().join("e.svg"), &Heatmap { counts: &empty, ..map });
        assert!(e.unwrap_err().to_string().contains("every cell is empty"));
        let e = draw_heatmap(&dir.path().join("b.svg"), &Heatmap { counts: &counts[..3], ..map });
        assert!(e.is_err());
    }

    /// The file is SVG with the title, the axis labels and one path per line; a
    /// million-point line is decimated but keeps its extremes.
    #[test]
    fn draws_an_svg_with_labels_and_lines() {
        let dir = tempfile::tempdir().unwrap();
        let x: Vec<f64> = (0..1_000_000).map(|i| i as f64 * 1e-3).collect();
        let y: Vec<f64> =
            x.iter().map(|t| (t * 3.0).sin() + if (*t - 500.0).abs() < 1e-9 { 7.0 } else { 0.0 }).collect();
        let y2: Vec<f64> = y.iter().map(|v| v * 0.5).collect();
        let path = dir.path().join("c.svg");
        draw(
            &path,
            &Chart {
                title: "Body acceleration",
                x_label: "time [s]",
                y_label: "a [m/s²]",
                lines: vec![Line { label: "measured", x: &x, y: &y }, Line { label: "simulated", x: &x, y: &y2 }],
                scale: Scale::Linear,
                points: vec![],
            },
        )
        .unwrap();
        let svg = std::fs::read_to_string(&path).unwrap();
        assert!(svg.starts_with("<svg"), "{}", &svg[..100]);
        for text in ["Body acceleration", "time [s]", "measured", "simulated"] {
            assert!(svg.contains(text), "missing {text}");
        }
        assert!(svg.len() < 2_000_000, "{} bytes", svg.len());
        let d = decimate(&x, &y);
        assert!(d.len() <= MAX_POINTS + 2);
        assert!(d.iter().any(|p| p.1 > 5.0), "the spike survives decimation");
        let e = draw(
            &dir.path().join("e.svg"),
            &Chart {
                title: "",
                x_label: "",
                y_label: "",
                lines: vec![Line { label: "", x: &[1.0], y: &[-1.0] }],
                scale: Scale::LogY,
                points: vec![],
            },
        );
        assert!(e.unwrap_err().to_string().contains("no finite points"));
    }

    /// The nine labelled lines of a rig campaign are drawn in nine different colours.
    #[test]
    fn nine_tests_get_nine_colours() {
        let dir = tempfile::tempdir().unwrap();
        let x: Vec<f64> = (0..50).map(f64::from).collect();
        let ys: Vec<Vec<f64>> = (0..9).map(|k| x.iter().map(|v| v * f64::from(k)).collect()).collect();
        let labels: Vec<String> = (0..9).map(|k| format!("test {k}")).collect();
        let path = dir.path().join("nine.svg");
        let lines = ys.iter().zip(&labels).map(|(y, l)| Line { label: l, x: &x, y }).collect();
        draw(&path, &Chart { title: "t", x_label: "x", y_label: "y", lines, scale: Scale::Linear, points: vec![] })
            .unwrap();
        let svg = std::fs::read_to_string(&path).unwrap();
        let strokes: std::collections::BTreeSet<&str> = svg
            .split("<polyline")
            .skip(1)
            .filter_map(|el| el.split("stroke=\"").nth(1)?.split('"').next())
            .filter(|c| *c != "#000000") // axes and the legend's frame
            .collect();
        assert_eq!(strokes.len(), 9, "{strokes:?}");
    }

    /// PNG: a real 900 × 500 image whose text is drawn with the bundled font (a chart
    /// with a title differs from the same chart without one), no system fonts needed.
    #[test]
    fn draws_png_with_the_bundled_font() {
        assert!(plotters::style::register_font("sans-serif", FontStyle::Normal, FONT).is_ok(), "the font parses");
        let dir = tempfile::tempdir().unwrap();
        let x: Vec<f64> = (0..100).map(f64::from).collect();
        let y: Vec<f64> = x.iter().map(|v| v.sin()).collect();
        let peaks_x = [1.6, 7.9];
        let peaks_y = [1.0, 1.0];
        let chart = |title| Chart {
            title,
            x_label: "time [s]",
            y_label: "a [m/s²]",
            lines: vec![Line { label: "measured", x: &x, y: &y }],
            points: vec![Line { label: "peaks", x: &peaks_x, y: &peaks_y }],
            ..Chart::default()
        };
        let (a, b) = (dir.path().join("a.svg"), dir.path().join("b.png"));
        draw_with_png(&a, &chart("Free decay ζ"), true).unwrap();
        draw(&b, &chart("")).unwrap();
        let png = std::fs::read(a.with_extension("png")).unwrap();
        assert!(png.starts_with(b"\x89PNG\r\n\x1a\n"));
        assert_eq!(u32::from_be_bytes(png[16..20].try_into().unwrap()), 900);
        assert_eq!(u32::from_be_bytes(png[20..24].try_into().unwrap()), 500);
        assert_ne!(png, std::fs::read(&b).unwrap(), "the title is drawn");
        let svg = std::fs::read_to_string(&a).unwrap();
        assert!(svg.contains("<circle") && svg.contains("peaks"), "marked points and their legend");
    }
}
