//! PNG plots of the study on log-log axes, one curve per method, each point
//! tagged with its swept value. Text uses the embedded DejaVu Sans
//! (`server/assets/DejaVuSans.ttf`, licence beside it), so no system font
//! is needed.

use anyhow::{Result, anyhow};
use plotters::prelude::*;
use std::path::Path;
use std::sync::Once;

/// The embedded font's family name for plotters.
const FONT: &str = "sans-serif";
const FONT_BYTES: &[u8] = include_bytes!("../../../assets/DejaVuSans.ttf");
/// Picture size (pixels).
const SIZE: (u32, u32) = (960, 640);

/// One curve: a name for the legend and its points `(x, y, tag)`.
#[derive(Clone, Debug)]
pub struct Curve {
    /// Legend text.
    pub name: String,
    /// Points; those with a non-positive or non-finite coordinate are left
    /// out (log axes).
    pub points: Vec<(f64, f64, String)>,
}

/// Axis titles and caption of a chart.
#[derive(Clone, Debug)]
pub struct Chart<'a> {
    /// Caption above the plot.
    pub title: &'a str,
    /// X-axis title.
    pub x: &'a str,
    /// Y-axis title.
    pub y: &'a str,
}

fn register_font() -> Result<()> {
    static ONCE: Once = Once::new();
    let mut result = Ok(());
    ONCE.call_once(|| {
        result = plotters::style::register_font(FONT, FontStyle::Normal, FONT_BYTES)
            .map_err(|_| anyhow!("the embedded DejaVu Sans is not a valid font"));
    });
    result
}

/// Range `[lo, hi]` of `values` widened by a factor on both sides and to
/// at least one decade (so a log axis has a labelled power of ten).
fn log_range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values.fold((f64::INFINITY, 0.0f64), |(lo, hi), v| {
        (lo.min(v), hi.max(v))
    });
    if !lo.is_finite() {
        return (0.1, 10.0);
    }
    let pad = ((hi / lo).powf(0.08)).max(1.3);
    let (lo, hi) = (lo / pad, hi * pad);
    let short = (10.0 / (hi / lo)).max(1.0).sqrt();
    (lo / short, hi * short)
}

/// A tick label with as many decimals as a value below 10 needs for two
/// significant digits, trailing zeros dropped: `0.05`, `2`, `300`.
fn tick(v: f64) -> String {
    let decimals = if v >= 10.0 || v <= 0.0 {
        0
    } else {
        (1.0 - v.log10().floor()).clamp(0.0, 8.0) as usize
    };
    let text = format!("{v:.decimals$}");
    if text.contains('.') {
        text.trim_end_matches('0').trim_end_matches('.').to_owned()
    } else {
        text
    }
}

const COLOURS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(23, 190, 207),
];

/// Draws `curves` on log-log axes into the PNG `path`.
pub fn log_log(path: &Path, chart: &Chart, curves: &[Curve]) -> Result<()> {
    register_font()?;
    let draw = || -> Result<(), Box<dyn std::error::Error>> {
        let curves: Vec<Curve> = curves
            .iter()
            .map(|c| Curve {
                name: c.name.clone(),
                points: c
                    .points
                    .iter()
                    .filter(|(x, y, _)| x.is_finite() && y.is_finite() && *x > 0.0 && *y > 0.0)
                    .cloned()
                    .collect(),
            })
            .collect();
        let all = || curves.iter().flat_map(|c| c.points.iter());
        let (x0, x1) = log_range(all().map(|p| p.0));
        let (y0, y1) = log_range(all().map(|p| p.1));
        let root = BitMapBackend::new(path, SIZE).into_drawing_area();
        root.fill(&WHITE)?;
        let mut plot = ChartBuilder::on(&root)
            .caption(chart.title, (FONT, 24))
            .margin(20)
            .x_label_area_size(50)
            .y_label_area_size(80)
            .build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale())?;
        plot.configure_mesh()
            .x_desc(chart.x)
            .y_desc(chart.y)
            .label_style((FONT, 15))
            .axis_desc_style((FONT, 17))
            .x_label_formatter(&|v| tick(*v))
            .y_label_formatter(&|v| tick(*v))
            .draw()?;
        for (i, curve) in curves.iter().enumerate() {
            let colour = COLOURS[i % COLOURS.len()];
            let xy: Vec<(f64, f64)> = curve.points.iter().map(|p| (p.0, p.1)).collect();
            // One pixel wide: plotters 0.3.7 draws a wider, nearly
            // horizontal segment with a stray line to the image edge.
            plot.draw_series(LineSeries::new(xy.clone(), colour.stroke_width(1)))?
                .label(curve.name.as_str())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 24, y)], colour.stroke_width(3))
                });
            plot.draw_series(xy.iter().map(|&p| Circle::new(p, 4, colour.filled())))?;
            plot.draw_series(curve.points.iter().map(|(x, y, tag)| {
                EmptyElement::at((*x, *y)) + Text::new(tag.clone(), (6, -16), (FONT, 13))
            }))?;
        }
        plot.configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .label_font((FONT, 15))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()?;
        root.present()?;
        Ok(())
    };
    draw().map_err(|e| anyhow!("plot {}: {e}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tick_labels_keep_two_significant_digits_below_ten() {
        assert_eq!(tick(300.0), "300");
        assert_eq!(tick(2.0), "2");
        assert_eq!(tick(0.05), "0.05");
        assert_eq!(tick(0.5), "0.5");
    }

    #[test]
    fn log_log_writes_a_png_with_the_embedded_font() {
        let path = std::env::temp_dir().join(format!("sphaptic-plot-{}.png", std::process::id()));
        let curve = |name: &str, k: f64| Curve {
            name: name.to_owned(),
            // A point at y = 0 is left out (log axis).
            points: [
                (2.38, 7.904),
                (0.684, 7.902),
                (1.17, 7.897),
                (0.3965, 7.85),
                (0.35, 0.0),
            ]
            .iter()
            .map(|&(x, y)| (x * k, y * k, format!("{x}")))
            .collect(),
        };
        let chart = Chart {
            title: "α, Δx",
            x: "x",
            y: "y",
        };
        log_log(&path, &chart, &[curve("a", 1.0), curve("b", 1.1)]).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        std::fs::remove_file(&path).unwrap();
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    }
}
