//! PNG figures of a run, in the spirit of the paper's figures: one panel per quantity, the
//! measured signal against its reference, contact intervals shaded in grey.
//!
//! Drawn with `plotters` on its bitmap backend; text uses the DejaVu Sans font embedded in the
//! binary, so no system font is needed.

use std::path::Path;

use plotters::prelude::*;

use crate::log::Log;

/// One line of a panel.
#[derive(Debug, Clone)]
pub struct Series {
    /// Column of the log.
    pub column: String,
    /// Legend text.
    pub label: String,
    /// Dashed (references, set points) or solid.
    pub dashed: bool,
}

impl Series {
    /// A solid line.
    #[must_use]
    pub fn solid(column: &str, label: &str) -> Self {
        Self {
            column: column.into(),
            label: label.into(),
            dashed: false,
        }
    }

    /// A dashed line.
    #[must_use]
    pub fn dashed(column: &str, label: &str) -> Self {
        Self {
            column: column.into(),
            label: label.into(),
            dashed: true,
        }
    }
}

/// A panel: a y label and its lines.
#[derive(Debug, Clone)]
pub struct Panel {
    /// Y axis label with unit.
    pub y_label: String,
    /// The lines.
    pub series: Vec<Series>,
}

const COLORS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(23, 190, 207),
];

fn register_font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        // The embedded font always parses; a failure would only lose the text.
        let _ = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            dejavu::sans::regular(),
        );
    });
}

/// Draws the panels stacked, sharing the time axis; `shade` names a 0/1 column whose 1
/// intervals are shaded.
///
/// # Errors
/// Drawing or file errors, as text.
pub fn draw(
    log: &Log,
    path: &Path,
    title: &str,
    panels: &[Panel],
    shade: Option<&str>,
) -> Result<(), String> {
    register_font();
    let time = log.column("time_s").ok_or("log has no time_s column")?;
    if time.len() < 2 || panels.is_empty() {
        return Err("nothing to plot".into());
    }
    let (t0, t1) = (time[0], time[time.len() - 1]);
    let height = 40 + 260 * panels.len() as u32;
    let root = BitMapBackend::new(path, (1200, height)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let root = root
        .titled(title, ("sans-serif", 26))
        .map_err(|e| e.to_string())?;
    let areas = root.split_evenly((panels.len(), 1));
    let shade_col = shade.and_then(|s| log.column(s));
    for (panel, area) in panels.iter().zip(areas.iter()) {
        let cols: Vec<(&Series, &[f64])> = panel
            .series
            .iter()
            .filter_map(|s| log.column(&s.column).map(|c| (s, c)))
            .collect();
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for (_, c) in &cols {
            for &v in c.iter().filter(|v| v.is_finite()) {
                lo = lo.min(v);
                hi = hi.max(v);
            }
        }
        if !lo.is_finite() {
            lo = -1.0;
            hi = 1.0;
        }
        let pad = ((hi - lo) * 0.1).max(1e-3);
        let (lo, hi) = (lo - pad, hi + pad);
        let mut chart = ChartBuilder::on(area)
            .margin(8)
            .x_label_area_size(32)
            .y_label_area_size(70)
            .build_cartesian_2d(t0..t1, lo..hi)
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc("time [s]")
            .y_desc(panel.y_label.as_str())
            .label_style(("sans-serif", 15))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(|e| e.to_string())?;
        if let Some(sc) = shade_col {
            let mut start = None;
            for (k, (&t, &s)) in time.iter().zip(sc).enumerate() {
                let on = s > 0.5;
                match (on, start) {
                    (true, None) => start = Some(t),
                    (false, Some(a)) => {
                        chart
                            .draw_series(std::iter::once(Rectangle::new(
                                [(a, lo), (t, hi)],
                                RGBColor(215, 215, 215).filled(),
                            )))
                            .map_err(|e| e.to_string())?;
                        start = None;
                    }
                    _ => {}
                }
                if k + 1 == time.len()
                    && let Some(a) = start
                {
                    chart
                        .draw_series(std::iter::once(Rectangle::new(
                            [(a, lo), (t, hi)],
                            RGBColor(215, 215, 215).filled(),
                        )))
                        .map_err(|e| e.to_string())?;
                }
            }
        }
        for (i, (s, c)) in cols.iter().enumerate() {
            let color = COLORS[i % COLORS.len()];
            let pts: Vec<(f64, f64)> = time
                .iter()
                .zip(c.iter())
                .filter(|(_, v)| v.is_finite())
                .map(|(&t, &v)| (t, v))
                .collect();
            let style = ShapeStyle::from(&color).stroke_width(2);
            let anno = if s.dashed {
                chart
                    .draw_series(DashedLineSeries::new(pts, 6, 4, style))
                    .map_err(|e| e.to_string())?
            } else {
                chart
                    .draw_series(LineSeries::new(pts, style))
                    .map_err(|e| e.to_string())?
            };
            anno.label(s.label.as_str()).legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
            });
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 14))
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(|e| e.to_string())?;
    }
    root.present().map_err(|e| e.to_string())?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_a_png() {
        let mut log = Log::new(vec!["time_s".into(), "x".into(), "x_sp".into(), "c".into()]);
        for k in 0..200 {
            let t = k as f64 * 0.05;
            log.push(&[
                t,
                t.sin(),
                0.0,
                if (3.0..6.0).contains(&t) { 1.0 } else { 0.0 },
            ]);
        }
        let dir = std::env::temp_dir().join(format!("omav-plot-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("fig.png");
        draw(
            &log,
            &p,
            "test",
            &[Panel {
                y_label: "x [m]".into(),
                series: vec![Series::solid("x", "x"), Series::dashed("x_sp", "set point")],
            }],
            Some("c"),
        )
        .unwrap();
        let bytes = std::fs::read(&p).unwrap();
        assert_eq!(&bytes[1..4], b"PNG");
        assert!(bytes.len() > 5000);
    }
}
