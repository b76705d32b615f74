//! The plotting core of the report: a figure is drawn once through plotters' generic
//! `DrawingBackend` and rendered twice — SVG (text left to the viewer's sans-serif font)
//! and PNG (an in-memory RGB bitmap encoded with `png`; text rasterised by ab_glyph from
//! DejaVu Sans embedded in the binary, so no system font or fontconfig is needed and the
//! pixels are the same on every machine). [`Panel`] is the one chart kind most figures
//! use: lines and dots over shaded bands, axes with units, a legend.

use std::ops::Range;
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::error::{Error, Result};

/// The font family every text of the figures uses.
pub const FONT: &str = "sans-serif";

/// Colours: measured, Problem 1, Problem 3, and further series.
pub const MEASURED: RGBColor = RGBColor(20, 20, 20);
pub const P1: RGBColor = RGBColor(31, 119, 180);
pub const P3: RGBColor = RGBColor(255, 127, 14);
pub const GREEN: RGBColor = RGBColor(44, 160, 44);
pub const RED: RGBColor = RGBColor(214, 39, 40);
pub const PURPLE: RGBColor = RGBColor(148, 103, 189);
pub const GREY: RGBColor = RGBColor(150, 150, 150);
/// The shading of grip-limited regions.
pub const BAND: RGBAColor = RGBAColor(46, 160, 67, 0.16);

/// The error of a drawing on backend `DB`.
pub type DrawResult<DB> =
    std::result::Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

/// A figure that can be drawn on any backend.
pub trait Draw {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB>;
}

/// A rendered figure.
#[derive(Debug, Clone)]
pub struct Rendered {
    pub size: (u32, u32),
    pub png: Vec<u8>,
    pub svg: String,
}

fn register_font() {
    static DONE: OnceLock<bool> = OnceLock::new();
    DONE.get_or_init(|| {
        plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular()).is_ok()
            && plotters::style::register_font(FONT, FontStyle::Bold, dejavu::sans::bold()).is_ok()
    });
}

/// Renders `fig` at `size` as SVG and PNG; `name` names the figure in errors.
pub fn render(name: &str, fig: &impl Draw, size: (u32, u32)) -> Result<Rendered> {
    register_font();
    let err = |e: String| Error::model(format!("figure {name}"), e);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        fig.draw(&root).map_err(|e| err(e.to_string()))?;
        root.present().map_err(|e| err(e.to_string()))?;
    }
    let mut rgb = vec![0u8; size.0 as usize * size.1 as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, size).into_drawing_area();
        fig.draw(&root).map_err(|e| err(e.to_string()))?;
        root.present().map_err(|e| err(e.to_string()))?;
    }
    let mut png_bytes = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut png_bytes, size.0, size.1);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut w = enc.write_header().map_err(|e| err(e.to_string()))?;
        w.write_image_data(&rgb).map_err(|e| err(e.to_string()))?;
    }
    Ok(Rendered {
        size,
        png: png_bytes,
        svg,
    })
}

/// How a series is drawn.
#[derive(Debug, Clone, Copy)]
pub enum Style {
    Line(u32),
    Dots(u32),
}

/// One series of a panel.
#[derive(Debug, Clone)]
pub struct Series {
    pub label: Option<String>,
    pub color: RGBAColor,
    pub style: Style,
    pub points: Vec<(f64, f64)>,
}

impl Series {
    pub fn line(label: &str, color: RGBColor, points: Vec<(f64, f64)>) -> Series {
        Series {
            label: (!label.is_empty()).then(|| label.to_string()),
            color: color.to_rgba(),
            style: Style::Line(2),
            points,
        }
    }

    pub fn dots(label: &str, color: RGBAColor, size: u32, points: Vec<(f64, f64)>) -> Series {
        Series {
            label: (!label.is_empty()).then(|| label.to_string()),
            color,
            style: Style::Dots(size),
            points,
        }
    }
}

/// A chart: axes with units, shaded x-bands, series and a legend.
#[derive(Debug, Clone, Default)]
pub struct Panel {
    pub title: String,
    pub x_desc: String,
    pub y_desc: String,
    /// Axis ranges; `None`: from the data, padded.
    pub x: Option<Range<f64>>,
    pub y: Option<Range<f64>>,
    /// Shaded x-intervals and their legend label.
    pub bands: Vec<(f64, f64)>,
    pub band_label: String,
    pub series: Vec<Series>,
    pub legend: Option<SeriesLabelPosition>,
    /// The x axis counts whole things (laps): labels on whole numbers only.
    pub x_integer: bool,
    /// y labels with the decimals their step needs, and never "-0".
    pub tidy_y: bool,
}

/// A label with `decimals` decimals, zero without its sign.
fn tidy_label(v: f64, decimals: usize) -> String {
    let s = format!("{v:.decimals$}");
    match s.strip_prefix('-') {
        Some(rest) if rest.chars().all(|c| c == '0' || c == '.') => rest.to_string(),
        _ => s,
    }
}

/// The label of a whole-number axis: the number, or nothing between two.
fn integer_label(x: &f64) -> String {
    if (x - x.round()).abs() < 1e-9 {
        format!("{:.0}", x.round())
    } else {
        String::new()
    }
}

/// [min, max] of `v` padded by 5 % (±1 when flat); `0..1` for no finite value.
pub fn padded(v: impl Iterator<Item = f64>) -> Range<f64> {
    let (lo, hi) = v
        .filter(|x| x.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
            (a.min(x), b.max(x))
        });
    if !lo.is_finite() {
        return 0.0..1.0;
    }
    if hi - lo < 1e-12 {
        return lo - 1.0..hi + 1.0;
    }
    let p = 0.05 * (hi - lo);
    lo - p..hi + p
}

/// The runs of `true` in `mask` as intervals of `s` (node k covers [s_k, s_k + ds)).
pub fn bands(mask: &[bool], s: &[f64], ds: f64) -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    let mut k = 0;
    while k < mask.len() {
        if !mask[k] {
            k += 1;
            continue;
        }
        let a = k;
        while k < mask.len() && mask[k] {
            k += 1;
        }
        out.push((s[a], s[k - 1] + ds));
    }
    out
}

impl Panel {
    /// Draws the panel on `area`.
    pub fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        let all = || self.series.iter().flat_map(|s| s.points.iter());
        let x = self.x.clone().unwrap_or_else(|| padded(all().map(|p| p.0)));
        let y = self.y.clone().unwrap_or_else(|| padded(all().map(|p| p.1)));
        let mut chart = ChartBuilder::on(area)
            .caption(&self.title, (FONT, 17))
            .margin(8)
            .x_label_area_size(42)
            .y_label_area_size(62)
            .build_cartesian_2d(x.clone(), y.clone())?;
        // About ten labels: as many decimals as a tenth of the range needs.
        let decimals = (-((y.end - y.start) / 10.0).log10()).ceil().clamp(0.0, 9.0) as usize;
        let tidy = move |v: &f64| tidy_label(*v, decimals);
        let mut mesh = chart.configure_mesh();
        mesh.x_desc(self.x_desc.as_str())
            .y_desc(self.y_desc.as_str())
            .label_style((FONT, 13))
            .axis_desc_style((FONT, 14))
            .light_line_style(RGBColor(235, 235, 235));
        if self.x_integer {
            // Whole numbers across the range, at most about ten of them.
            let span = (x.end - x.start).max(1.0);
            mesh.x_labels((span.floor() as usize + 1).min(11))
                .x_label_formatter(&integer_label);
        }
        if self.tidy_y {
            mesh.y_label_formatter(&tidy);
        }
        mesh.draw()?;
        if !self.bands.is_empty() {
            let a = chart.draw_series(
                self.bands
                    .iter()
                    .map(|&(a, b)| Rectangle::new([(a, y.start), (b, y.end)], BAND.filled())),
            )?;
            if !self.band_label.is_empty() {
                a.label(self.band_label.as_str()).legend(|(px, py)| {
                    Rectangle::new([(px, py - 5), (px + 18, py + 5)], BAND.filled())
                });
            }
        }
        for s in &self.series {
            let color = s.color;
            let anno = match s.style {
                Style::Line(w) => chart.draw_series(LineSeries::new(
                    s.points.iter().copied(),
                    color.stroke_width(w),
                ))?,
                Style::Dots(r) => chart.draw_series(
                    s.points
                        .iter()
                        .map(move |&p| Circle::new(p, r, color.filled())),
                )?,
            };
            if let Some(l) = &s.label {
                match s.style {
                    Style::Line(w) => anno.label(l.as_str()).legend(move |(px, py)| {
                        PathElement::new(vec![(px, py), (px + 18, py)], color.stroke_width(w))
                    }),
                    Style::Dots(_) => anno
                        .label(l.as_str())
                        .legend(move |(px, py)| Circle::new((px + 9, py), 4, color.filled())),
                };
            }
        }
        if let Some(pos) = &self.legend {
            chart
                .configure_series_labels()
                .position(pos.clone())
                .label_font((FONT, 13))
                .background_style(WHITE.mix(0.85))
                .border_style(RGBColor(180, 180, 180))
                .draw()?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn axis_labels_are_whole_laps_and_zero_has_no_sign() {
        assert_eq!(integer_label(&3.0), "3");
        assert_eq!(integer_label(&2.5), "");
        assert_eq!(tidy_label(-0.0001, 2), "0.00");
        assert_eq!(tidy_label(-0.05, 2), "-0.05");
        assert_eq!(tidy_label(19.4, 1), "19.4");
    }
}
