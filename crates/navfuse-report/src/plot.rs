//! Figures as data, drawn to SVG with plotters. Text is emitted as SVG `<text>` in a generic
//! `sans-serif` family and laid out by the viewer, so no font file is needed here.
//!
//! A [`Figure`] is a title, a legend strip and one or more stacked [`Panel`]s sharing the x
//! axis; a panel is a list of [`Layer`]s drawn in order (shaded spans, bands, lines, dots).
//! plotters does not clip, so every coordinate is clamped into the panel's axis range here.

use crate::error::ReportError;
use plotters::coord::ranged1d::ValueFormatter;
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;

/// Colours used across the report.
pub mod colors {
    use plotters::style::RGBColor;
    pub const ESTIMATE: RGBColor = RGBColor(31, 119, 180);
    pub const REFERENCE: RGBColor = RGBColor(20, 20, 20);
    pub const ONBOARD: RGBColor = RGBColor(44, 160, 44);
    pub const GNSS: RGBColor = RGBColor(120, 120, 120);
    pub const DEAD_RECKONING: RGBColor = RGBColor(255, 127, 14);
    pub const ALIGNING: RGBColor = RGBColor(150, 150, 150);
    pub const REJECTED: RGBColor = RGBColor(214, 39, 40);
    pub const GATE: RGBColor = RGBColor(214, 39, 40);
    pub const AXES: [RGBColor; 3] = [
        RGBColor(31, 119, 180),
        RGBColor(214, 39, 40),
        RGBColor(44, 160, 44),
    ];
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Scale {
    Linear,
    Log,
}

/// One drawing layer of a panel, in data coordinates.
#[derive(Clone, Debug)]
pub enum Layer {
    /// Shaded full-height x spans (dead-reckoning stretches).
    Spans {
        spans: Vec<(f64, f64)>,
        color: RGBColor,
        opacity: f64,
    },
    /// Filled polygons (a +-3 sigma band); `extent` is the y range the axis should show of
    /// it (a band can be far wider than the data while a filter converges).
    Band {
        polys: Vec<Vec<(f64, f64)>>,
        color: RGBColor,
        opacity: f64,
        extent: Option<(f64, f64)>,
    },
    /// Polylines.
    Line {
        runs: Vec<Vec<(f64, f64)>>,
        color: RGBColor,
        width: u32,
        dashed: bool,
    },
    /// Filled circles.
    Dots {
        pts: Vec<(f64, f64)>,
        color: RGBColor,
        radius: u32,
    },
    /// A horizontal line across the panel.
    HLine {
        y: f64,
        color: RGBColor,
        dashed: bool,
    },
    /// A labelled marker (start / end of a track).
    Marker {
        at: (f64, f64),
        color: RGBColor,
        text: String,
    },
}

#[derive(Clone, Debug)]
pub struct Panel {
    pub y_desc: String,
    pub layers: Vec<Layer>,
    pub y_scale: Scale,
    /// Values the y axis always shows (a gate line not at the edge).
    pub y_include: Vec<f64>,
}

impl Panel {
    pub fn new(y_desc: impl Into<String>) -> Panel {
        Panel {
            y_desc: y_desc.into(),
            layers: Vec::new(),
            y_scale: Scale::Linear,
            y_include: Vec::new(),
        }
    }
}

/// A legend entry: what the swatch looks like.
#[derive(Clone, Debug)]
pub enum Swatch {
    Line(RGBColor, bool),
    Fill(RGBColor, f64),
    Dot(RGBColor),
}

#[derive(Clone, Debug)]
pub struct Figure {
    /// File stem and HTML anchor (`track` -> `track.svg`).
    pub name: String,
    pub title: String,
    pub x_desc: String,
    pub x_scale: Scale,
    pub panels: Vec<Panel>,
    pub legend: Vec<(Swatch, String)>,
    pub width: u32,
    pub panel_height: u32,
    /// Same metres per pixel on both axes (the track plot).
    pub equal_aspect: bool,
}

const TITLE_H: u32 = 34;
const LEGEND_H: u32 = 26;
const FONT: &str = "sans-serif";

impl Figure {
    pub fn new(name: &str, title: impl Into<String>, x_desc: impl Into<String>) -> Figure {
        Figure {
            name: name.to_string(),
            title: title.into(),
            x_desc: x_desc.into(),
            x_scale: Scale::Linear,
            panels: Vec::new(),
            legend: Vec::new(),
            width: 1100,
            panel_height: 240,
            equal_aspect: false,
        }
    }

    pub fn height(&self) -> u32 {
        TITLE_H + LEGEND_H + self.panel_height * self.panels.len().max(1) as u32
    }

    /// Draw to an SVG document.
    pub fn to_svg(&self) -> Result<String, ReportError> {
        let mut svg = String::new();
        {
            let root =
                SVGBackend::with_string(&mut svg, (self.width, self.height())).into_drawing_area();
            self.draw(&root).map_err(|msg| ReportError::Plot {
                name: self.name.clone(),
                msg,
            })?;
            root.present().map_err(|e| ReportError::Plot {
                name: self.name.clone(),
                msg: e.to_string(),
            })?;
        }
        Ok(svg)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
        root.fill(&WHITE).map_err(e)?;
        let (top, rest) = root.split_vertically(TITLE_H);
        top.draw_text(&self.title, &(FONT, 23).into_font().color(&BLACK), (14, 9))
            .map_err(e)?;
        let (legend, body) = rest.split_vertically(LEGEND_H);
        draw_legend(&legend, &self.legend)?;
        if self.panels.is_empty() {
            return Ok(());
        }
        let areas = body.split_evenly((self.panels.len(), 1));
        let x_range = pad_range(self.x_extent(), self.x_scale, 0.01);
        for (k, (panel, area)) in self.panels.iter().zip(&areas).enumerate() {
            let last = k + 1 == self.panels.len();
            let y_range = pad_range(panel_y_extent(panel), panel.y_scale, 0.05);
            let x_desc = if last { self.x_desc.as_str() } else { "" };
            let (xr, yr) = if self.equal_aspect {
                let (w, h) = plot_dims(area, x_desc, &panel.y_desc)?;
                equal_aspect(x_range, y_range, w, h)
            } else {
                (x_range, y_range)
            };
            match (self.x_scale, panel.y_scale) {
                (Scale::Linear, Scale::Linear) => {
                    let mut c = builder(area, x_desc)
                        .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)
                        .map_err(e)?;
                    mesh(&mut c, x_desc, &panel.y_desc, (xr, yr))?;
                    draw_layers(c.plotting_area(), &panel.layers, xr, yr)?;
                }
                (Scale::Linear, Scale::Log) => {
                    let mut c = builder(area, x_desc)
                        .build_cartesian_2d(xr.0..xr.1, (yr.0..yr.1).log_scale())
                        .map_err(e)?;
                    mesh(&mut c, x_desc, &panel.y_desc, (xr, yr))?;
                    draw_layers(c.plotting_area(), &panel.layers, xr, yr)?;
                }
                (Scale::Log, Scale::Log) => {
                    let mut c = builder(area, x_desc)
                        .build_cartesian_2d((xr.0..xr.1).log_scale(), (yr.0..yr.1).log_scale())
                        .map_err(e)?;
                    mesh(&mut c, x_desc, &panel.y_desc, (xr, yr))?;
                    draw_layers(c.plotting_area(), &panel.layers, xr, yr)?;
                }
                (Scale::Log, Scale::Linear) => {
                    let mut c = builder(area, x_desc)
                        .build_cartesian_2d((xr.0..xr.1).log_scale(), yr.0..yr.1)
                        .map_err(e)?;
                    mesh(&mut c, x_desc, &panel.y_desc, (xr, yr))?;
                    draw_layers(c.plotting_area(), &panel.layers, xr, yr)?;
                }
            }
        }
        Ok(())
    }

    fn x_extent(&self) -> (f64, f64) {
        let mut ext = Extent::default();
        for p in &self.panels {
            for l in &p.layers {
                match l {
                    Layer::Line { runs, .. } => runs.iter().flatten().for_each(|q| ext.add(q.0)),
                    Layer::Band { polys, .. } => polys.iter().flatten().for_each(|q| ext.add(q.0)),
                    Layer::Dots { pts, .. } => pts.iter().for_each(|q| ext.add(q.0)),
                    Layer::Marker { at, .. } => ext.add(at.0),
                    Layer::Spans { .. } | Layer::HLine { .. } => {}
                }
            }
        }
        if self.equal_aspect {
            // The track: also fit the y data, so that both axes can share one scale.
            return ext.get().unwrap_or((0.0, 1.0));
        }
        ext.get().unwrap_or((0.0, 1.0))
    }
}

#[derive(Default)]
struct Extent(Option<(f64, f64)>);

impl Extent {
    fn add(&mut self, v: f64) {
        if !v.is_finite() {
            return;
        }
        self.0 = Some(match self.0 {
            None => (v, v),
            Some((a, b)) => (a.min(v), b.max(v)),
        });
    }
    fn get(&self) -> Option<(f64, f64)> {
        self.0
    }
}

fn panel_y_extent(p: &Panel) -> (f64, f64) {
    let mut ext = Extent::default();
    let log = p.y_scale == Scale::Log;
    let mut add = |v: f64| {
        if !log || v > 0.0 {
            ext.add(v)
        }
    };
    p.y_include.iter().for_each(|y| add(*y));
    for l in &p.layers {
        match l {
            Layer::Line { runs, .. } => runs.iter().flatten().for_each(|q| add(q.1)),
            Layer::Band { polys, extent, .. } => match extent {
                Some((a, b)) => {
                    add(*a);
                    add(*b)
                }
                None => polys.iter().flatten().for_each(|q| add(q.1)),
            },
            Layer::Dots { pts, .. } => pts.iter().for_each(|q| add(q.1)),
            Layer::HLine { y, .. } => add(*y),
            Layer::Marker { at, .. } => add(at.1),
            Layer::Spans { .. } => {}
        }
    }
    ext.get()
        .unwrap_or(if log { (0.1, 10.0) } else { (-1.0, 1.0) })
}

/// Widen a range by `frac` on each side (in log space for a log axis); a degenerate range
/// gets a small symmetric width.
fn pad_range((a, b): (f64, f64), scale: Scale, frac: f64) -> (f64, f64) {
    match scale {
        Scale::Linear => {
            let w = b - a;
            if w > 1e-12 * a.abs().max(b.abs()) && w > 0.0 {
                (a - w * frac, b + w * frac)
            } else {
                let d = (a.abs() * 0.1).max(1e-9);
                (a - d, b + d)
            }
        }
        Scale::Log => {
            let (la, lb) = (a.max(1e-300).ln(), b.max(1e-300).ln());
            let w = lb - la;
            if w > 1e-9 {
                ((la - w * frac).exp(), (lb + w * frac).exp())
            } else {
                (a / 2.0, b * 2.0)
            }
        }
    }
}

/// Widen one of the two ranges so that a data unit has the same pixel length on both axes.
fn equal_aspect(x: (f64, f64), y: (f64, f64), w: u32, h: u32) -> ((f64, f64), (f64, f64)) {
    let (w, h) = (w.max(1) as f64, h.max(1) as f64);
    let (sx, sy) = ((x.1 - x.0) / w, (y.1 - y.0) / h);
    if sx > sy {
        let c = 0.5 * (y.0 + y.1);
        let half = 0.5 * sx * h;
        (x, (c - half, c + half))
    } else {
        let c = 0.5 * (x.0 + x.1);
        let half = 0.5 * sy * w;
        ((c - half, c + half), y)
    }
}

fn builder<'a, 'b, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    x_desc: &str,
) -> ChartBuilder<'a, 'b, DB> {
    let mut b = ChartBuilder::on(area);
    b.margin_left(10)
        .margin_right(24)
        .margin_top(8)
        .margin_bottom(4)
        .x_label_area_size(if x_desc.is_empty() { 24 } else { 44 })
        .y_label_area_size(78);
    b
}

/// Pixel size of the plotting area a panel would get.
fn plot_dims<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    x_desc: &str,
    _y_desc: &str,
) -> Result<(u32, u32), String> {
    let c = builder(area, x_desc)
        .build_cartesian_2d(0.0..1.0, 0.0..1.0)
        .map_err(|e| e.to_string())?;
    Ok(c.plotting_area().dim_in_pixel())
}

/// A tick label; values within `zero` of 0 (float noise of a key point) print as 0.
fn tick(v: f64, zero: f64) -> String {
    let a = v.abs();
    if a <= zero {
        "0".into()
    } else if !(1e-3..1e7).contains(&a) {
        format!("{v:.1e}")
    } else if a >= 100.0 {
        format!("{v:.0}")
    } else {
        let s = format!("{v:.4}");
        let s = s.trim_end_matches('0').trim_end_matches('.');
        s.to_string()
    }
}

fn mesh<DB, X, Y>(
    c: &mut ChartContext<'_, DB, Cartesian2d<X, Y>>,
    x_desc: &str,
    y_desc: &str,
    (xr, yr): ((f64, f64), (f64, f64)),
) -> Result<(), String>
where
    DB: DrawingBackend,
    X: Ranged<ValueType = f64> + ValueFormatter<f64>,
    Y: Ranged<ValueType = f64> + ValueFormatter<f64>,
{
    let zx = 1e-9 * (xr.1 - xr.0).abs();
    let zy = 1e-9 * (yr.1 - yr.0).abs();
    let fx = |v: &f64| tick(*v, zx);
    let fy = |v: &f64| tick(*v, zy);
    c.configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .x_labels(10)
        .y_labels(6)
        .x_label_formatter(&fx)
        .y_label_formatter(&fy)
        .label_style((FONT, 15))
        .axis_desc_style((FONT, 16))
        .light_line_style(RGBColor(238, 238, 238))
        .bold_line_style(RGBColor(215, 215, 215))
        .draw()
        .map_err(|e| e.to_string())
}

/// Clamp into the axis box (log axes: also keep positive).
struct Clamp {
    x: (f64, f64),
    y: (f64, f64),
}

impl Clamp {
    fn p(&self, q: (f64, f64)) -> (f64, f64) {
        (q.0.clamp(self.x.0, self.x.1), q.1.clamp(self.y.0, self.y.1))
    }
    fn inside(&self, q: (f64, f64)) -> bool {
        q.0 >= self.x.0 && q.0 <= self.x.1 && q.1 >= self.y.0 && q.1 <= self.y.1
    }
}

fn draw_layers<DB, CT>(
    area: &DrawingArea<DB, CT>,
    layers: &[Layer],
    xr: (f64, f64),
    yr: (f64, f64),
) -> Result<(), String>
where
    DB: DrawingBackend,
    CT: CoordTranslate<From = (f64, f64)>,
{
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    let clamp = Clamp { x: xr, y: yr };
    // Shaded spans and bands first, everything else over them in the order given.
    let order = |l: &Layer| match l {
        Layer::Spans { .. } => 0,
        Layer::Band { .. } => 1,
        _ => 2,
    };
    let mut sorted: Vec<&Layer> = layers.iter().collect();
    sorted.sort_by_key(|l| order(l));
    for l in sorted {
        match l {
            Layer::Spans {
                spans,
                color,
                opacity,
            } => {
                for &(a, b) in spans {
                    if b < xr.0 || a > xr.1 {
                        continue;
                    }
                    let r = Rectangle::new(
                        [clamp.p((a, yr.0)), clamp.p((b, yr.1))],
                        color.mix(*opacity).filled(),
                    );
                    area.draw(&r).map_err(e)?;
                }
            }
            Layer::Band {
                polys,
                color,
                opacity,
                ..
            } => {
                for poly in polys {
                    let pts: Vec<(f64, f64)> = poly.iter().map(|q| clamp.p(*q)).collect();
                    area.draw(&Polygon::new(pts, color.mix(*opacity).filled()))
                        .map_err(e)?;
                }
            }
            Layer::HLine { y, color, dashed } => {
                if *y < yr.0 || *y > yr.1 {
                    continue;
                }
                let pts = vec![(xr.0, *y), (xr.1, *y)];
                if *dashed {
                    area.draw(&DashedPathElement::new(pts, 8, 5, color.stroke_width(2)))
                        .map_err(e)?;
                } else {
                    area.draw(&PathElement::new(pts, color.stroke_width(1)))
                        .map_err(e)?;
                }
            }
            Layer::Line {
                runs,
                color,
                width,
                dashed,
            } => {
                for run in runs {
                    let pts: Vec<(f64, f64)> = run.iter().map(|q| clamp.p(*q)).collect();
                    if pts.len() == 1 {
                        area.draw(&Circle::new(pts[0], 1, color.filled()))
                            .map_err(e)?;
                    } else if *dashed {
                        area.draw(&DashedPathElement::new(
                            pts,
                            7,
                            5,
                            color.stroke_width(*width),
                        ))
                        .map_err(e)?;
                    } else {
                        area.draw(&PathElement::new(pts, color.stroke_width(*width)))
                            .map_err(e)?;
                    }
                }
            }
            Layer::Dots { pts, color, radius } => {
                for q in pts.iter().filter(|q| clamp.inside(**q)) {
                    area.draw(&Circle::new(*q, *radius, color.filled()))
                        .map_err(e)?;
                }
            }
            Layer::Marker { at, color, text } => {
                if !clamp.inside(*at) {
                    continue;
                }
                area.draw(&Circle::new(*at, 6, color.filled())).map_err(e)?;
                area.draw(&Circle::new(*at, 6, BLACK.stroke_width(1)))
                    .map_err(e)?;
                area.draw(
                    &(EmptyElement::at(*at)
                        + Text::new(text.clone(), (9, -20), (FONT, 17).into_font())),
                )
                .map_err(e)?;
            }
        }
    }
    Ok(())
}

fn draw_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    items: &[(Swatch, String)],
) -> Result<(), String> {
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    let mut x = 90i32;
    let y = 12i32;
    for (sw, label) in items {
        match sw {
            Swatch::Line(c, dashed) => {
                if *dashed {
                    area.draw(&DashedPathElement::new(
                        vec![(x, y), (x + 26, y)],
                        6,
                        4,
                        c.stroke_width(2),
                    ))
                    .map_err(e)?;
                } else {
                    area.draw(&PathElement::new(
                        vec![(x, y), (x + 26, y)],
                        c.stroke_width(2),
                    ))
                    .map_err(e)?;
                }
            }
            Swatch::Fill(c, a) => {
                area.draw(&Rectangle::new(
                    [(x, y - 6), (x + 26, y + 6)],
                    c.mix(*a).filled(),
                ))
                .map_err(e)?;
            }
            Swatch::Dot(c) => {
                area.draw(&Circle::new((x + 13, y), 4, c.filled()))
                    .map_err(e)?;
            }
        }
        area.draw_text(
            label,
            &(FONT, 16).into_font().color(&BLACK),
            (x + 32, y - 7),
        )
        .map_err(e)?;
        x += 32 + 8 * label.chars().count() as i32 + 24;
    }
    Ok(())
}

/// Type of the linear plotting area, for callers that draw extra elements.
pub type LinearCoord = Cartesian2d<RangedCoordf64, RangedCoordf64>;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn svg_has_text_lines_and_polygons() {
        let mut f = Figure::new("t", "A test figure", "time (s)");
        let mut p = Panel::new("value (m)");
        p.layers.push(Layer::Band {
            polys: vec![vec![(0.0, -1.0), (10.0, -1.0), (10.0, 1.0), (0.0, 1.0)]],
            color: colors::ESTIMATE,
            opacity: 0.2,
            extent: None,
        });
        p.layers.push(Layer::Line {
            runs: vec![vec![(0.0, 0.0), (5.0, 0.5), (10.0, -0.2)]],
            color: colors::ESTIMATE,
            width: 1,
            dashed: false,
        });
        p.layers.push(Layer::Spans {
            spans: vec![(2.0, 3.0)],
            color: colors::DEAD_RECKONING,
            opacity: 0.2,
        });
        f.panels.push(p);
        f.legend
            .push((Swatch::Line(colors::ESTIMATE, false), "estimate".into()));
        let svg = f.to_svg().expect("svg");
        assert!(svg.contains("<svg"), "{svg}");
        assert!(svg.contains("<polyline") || svg.contains("<path"), "{svg}");
        assert!(svg.contains("<polygon"), "{svg}");
        assert!(svg.contains("A test figure"));
        assert!(svg.contains("time (s)"));
    }

    #[test]
    fn log_axes_draw() {
        let mut f = Figure::new("l", "log", "tau (s)");
        f.x_scale = Scale::Log;
        let mut p = Panel::new("adev");
        p.y_scale = Scale::Log;
        p.layers.push(Layer::Line {
            runs: vec![vec![(0.01, 1.0), (1.0, 0.1), (100.0, 0.05)]],
            color: colors::AXES[0],
            width: 2,
            dashed: true,
        });
        f.panels.push(p);
        assert!(f.to_svg().expect("svg").contains("<svg"));
    }

    #[test]
    fn equal_aspect_widens_the_short_side() {
        let (x, y) = equal_aspect((0.0, 100.0), (0.0, 10.0), 500, 500);
        assert_eq!(x, (0.0, 100.0));
        assert!((y.1 - y.0 - 100.0).abs() < 1e-9);
    }
}
