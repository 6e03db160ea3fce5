//! Figures as data, drawn to SVG with plotters. Text is emitted as SVG `<text>` in a generic
//! `sans-serif` family and laid out by the viewer, so no font file is needed here.
//!
//! A [`Figure`] is a title, a legend strip and one or more stacked [`Panel`]s sharing the x
//! axis; a panel is a list of [`Layer`]s drawn in order (shaded spans, bands, lines, dots).
//! plotters does not clip, so every coordinate is clamped into the panel's axis range here.
//!
//! Two rules keep figures readable:
//! * a time axis whose values are large (Unix-epoch seconds of a PX4 log, 1.7e9) is drawn in
//!   seconds from an origin that the axis label names ([`Figure::set_time_axis`]), so ticks
//!   read `0, 5, 10` and not `1.7e9` on every one;
//! * a panel with [`Panel::clip_outliers`] sizes its y axis to the typical values (between the
//!   2nd and 98th percentiles, widened); when spikes (a GNSS outage) reach far beyond, they are
//!   drawn at the axis edge with triangle markers and a note gives how far they go.

use crate::error::ReportError;
use navfuse_io::Sig;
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
    /// Size a linear y axis to the typical values and mark the points beyond it.
    pub clip_outliers: bool,
}

impl Panel {
    pub fn new(y_desc: impl Into<String>) -> Panel {
        Panel {
            y_desc: y_desc.into(),
            layers: Vec::new(),
            y_scale: Scale::Linear,
            y_include: Vec::new(),
            clip_outliers: false,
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
    /// Subtracted from every x value before drawing (the origin of a time axis).
    pub x_origin: f64,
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
            x_origin: 0.0,
        }
    }

    /// Make the x axis a time axis over `[t_first, t_last]` (s): when the times are large
    /// next to the span (see [`time_origin`]), the axis shows seconds from `t_first` and the
    /// label names that origin.
    pub fn set_time_axis(&mut self, t_first: f64, t_last: f64) {
        match time_origin(t_first, t_last) {
            Some(t0) => {
                self.x_origin = t0;
                self.x_desc = format!("time since time_s = {t0} (s)");
            }
            None => {
                self.x_origin = 0.0;
                self.x_desc = "time_s (s)".into();
            }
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
            let shifted;
            let fig = if self.x_origin != 0.0 {
                shifted = self.shifted(-self.x_origin);
                &shifted
            } else {
                self
            };
            fig.draw(&root).map_err(|msg| ReportError::Plot {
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

    /// A copy with every x value moved by `dx`.
    fn shifted(&self, dx: f64) -> Figure {
        let mut f = self.clone();
        f.x_origin = 0.0;
        let mv = |q: &mut (f64, f64)| q.0 += dx;
        for p in &mut f.panels {
            for l in &mut p.layers {
                match l {
                    Layer::Spans { spans, .. } => spans.iter_mut().for_each(|s| {
                        s.0 += dx;
                        s.1 += dx;
                    }),
                    Layer::Band { polys, .. } => polys.iter_mut().flatten().for_each(mv),
                    Layer::Line { runs, .. } => runs.iter_mut().flatten().for_each(mv),
                    Layer::Dots { pts, .. } => pts.iter_mut().for_each(mv),
                    Layer::Marker { at, .. } => mv(at),
                    Layer::HLine { .. } => {}
                }
            }
        }
        f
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
            let (y_ext, clipped) = y_range(panel);
            let y_range = pad_range(y_ext, panel.y_scale, 0.05);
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
                    if let Some(clip) = &clipped {
                        draw_clipped(c.plotting_area(), &panel.layers, clip, xr, yr)?;
                    }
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

/// Percentiles that bound the typical values of a [`Panel::clip_outliers`] panel.
const TYPICAL_PERCENTILES: (f64, f64) = (0.02, 0.98);
/// The typical range is widened by this fraction of its width on each side.
const TYPICAL_MARGIN: f64 = 0.5;
/// The axis is clipped only when all the data would need this many times the widened
/// typical range.
const CLIP_WHEN_WIDER: f64 = 2.0;

/// What a clipped axis leaves out: the extent of everything drawn, and of the lines and
/// dots alone (without the bands).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Clipped {
    pub full: (f64, f64),
    pub values: (f64, f64),
}

/// The y extent a panel's axis shows (before padding), and whether points lie beyond it.
pub fn y_range(p: &Panel) -> ((f64, f64), Option<Clipped>) {
    let full = panel_y_extent(p);
    if !p.clip_outliers || p.y_scale != Scale::Linear {
        return (full, None);
    }
    let mut v: Vec<f64> = Vec::new();
    let mut values = Extent::default();
    for l in &p.layers {
        match l {
            Layer::Line { runs, .. } => runs.iter().flatten().for_each(|q| {
                values.add(q.1);
                v.push(q.1);
            }),
            Layer::Dots { pts, .. } => pts.iter().for_each(|q| {
                values.add(q.1);
                v.push(q.1);
            }),
            Layer::Band { polys, extent, .. } => v.extend(
                polys
                    .iter()
                    .flatten()
                    .map(|q| extent.map_or(q.1, |(a, b)| q.1.clamp(a, b))),
            ),
            _ => {}
        }
    }
    v.retain(|x| x.is_finite());
    if v.len() < 20 {
        return (full, None);
    }
    v.sort_by(f64::total_cmp);
    let at = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize];
    let (lo, hi) = (at(TYPICAL_PERCENTILES.0), at(TYPICAL_PERCENTILES.1));
    let w = (hi - lo).max(1e-12 * lo.abs().max(hi.abs()));
    let (mut a, mut b) = (lo - TYPICAL_MARGIN * w, hi + TYPICAL_MARGIN * w);
    if full.1 - full.0 <= CLIP_WHEN_WIDER * (b - a) {
        return (full, None);
    }
    // Gate lines and included values stay on the axis.
    for y in p
        .y_include
        .iter()
        .chain(p.layers.iter().filter_map(|l| match l {
            Layer::HLine { y, .. } => Some(y),
            _ => None,
        }))
    {
        if y.is_finite() {
            a = a.min(*y);
            b = b.max(*y);
        }
    }
    let values = values.get().unwrap_or((a, b));
    (
        (a.max(full.0), b.min(full.1)),
        Some(Clipped { full, values }),
    )
}

/// Where a time axis over `[t_first, t_last]` should start counting: `Some(t_first)` when
/// the times are large (at least 1e6 s, or 1e5 times the span), so that tick labels would
/// need more digits than they have; `None` to show the times as they are.
pub fn time_origin(t_first: f64, t_last: f64) -> Option<f64> {
    let big = t_first.abs().max(t_last.abs());
    let span = (t_last - t_first).abs();
    (t_first.is_finite() && t_last.is_finite() && (big >= 1e6 || big >= 1e5 * span))
        .then_some(t_first)
        .filter(|t| *t != 0.0)
}

/// Triangle markers at the edge for line and dot points beyond a clipped axis (at most one
/// per pixel column), and a note of how far the data goes.
fn draw_clipped<DB, CT>(
    area: &DrawingArea<DB, CT>,
    layers: &[Layer],
    clip: &Clipped,
    xr: (f64, f64),
    yr: (f64, f64),
) -> Result<(), String>
where
    DB: DrawingBackend,
    CT: CoordTranslate<From = (f64, f64)>,
{
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    const MARKS: usize = 300;
    let cell = (xr.1 - xr.0) / MARKS as f64;
    let mut marked = vec![[false; 2]; MARKS + 1];
    for l in layers {
        let (pts, color): (Vec<(f64, f64)>, RGBColor) = match l {
            Layer::Line { runs, color, .. } => (runs.iter().flatten().copied().collect(), *color),
            Layer::Dots { pts, color, .. } => (pts.clone(), *color),
            _ => continue,
        };
        for (x, y) in pts {
            if !(x >= xr.0 && x <= xr.1 && y.is_finite()) || (y >= yr.0 && y <= yr.1) {
                continue;
            }
            let above = y > yr.1;
            let k = (((x - xr.0) / cell) as usize).min(MARKS);
            if std::mem::replace(&mut marked[k][usize::from(above)], true) {
                continue;
            }
            let at = if above { (x, yr.1) } else { (x, yr.0) };
            let marker = if above {
                TriangleMarker::new(at, 5, color.filled())
            } else {
                // A negative size turns the triangle upside down.
                TriangleMarker::new(at, -5, color.filled())
            };
            area.draw(&marker).map_err(e)?;
        }
    }
    let mut beyond = Vec::new();
    if clip.values.1 > yr.1 {
        beyond.push(format!("values up to {} (▲)", Sig(clip.values.1, 3)));
    }
    if clip.values.0 < yr.0 {
        beyond.push(format!("values down to {} (▼)", Sig(clip.values.0, 3)));
    }
    if clip.full != clip.values && (clip.full.0 < yr.0 || clip.full.1 > yr.1) {
        beyond.push(format!(
            "the band spans {} .. {}",
            Sig(clip.full.0, 3),
            Sig(clip.full.1, 3)
        ));
    }
    if !beyond.is_empty() {
        let note = format!(
            "axis shows the typical values; beyond it: {}",
            beyond.join(", ")
        );
        let at = (xr.0 + 0.01 * (xr.1 - xr.0), yr.1);
        area.draw(&(EmptyElement::at(at) + Text::new(note, (4, 4), (FONT, 14).into_font())))
            .map_err(e)?;
    }
    Ok(())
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
        Sig(v, 3).to_string()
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

    fn line(pts: Vec<(f64, f64)>) -> Layer {
        Layer::Line {
            runs: vec![pts],
            color: colors::ESTIMATE,
            width: 1,
            dashed: false,
        }
    }

    /// Issue 25, item 5: a PX4 log's Unix-epoch times on the axis are seconds from the
    /// first row, and the label names that origin; no tick reads 1.7e9.
    #[test]
    fn large_times_are_drawn_from_a_labelled_origin() {
        let t0 = 1_710_773_350.354;
        let mut f = Figure::new("t", "epoch times", "time_s (s)");
        let mut p = Panel::new("error (m)");
        p.layers.push(line(
            (0..300)
                .map(|k| (t0 + 0.1 * k as f64, (k % 7) as f64))
                .collect(),
        ));
        p.layers.push(Layer::Spans {
            spans: vec![(t0 + 5.0, t0 + 8.0)],
            color: colors::DEAD_RECKONING,
            opacity: 0.2,
        });
        f.panels.push(p);
        f.set_time_axis(t0, t0 + 29.9);
        assert_eq!(f.x_origin, t0);
        let svg = f.to_svg().expect("svg");
        assert!(
            svg.contains("time since time_s = 1710773350.354 (s)"),
            "{svg}"
        );
        assert!(!svg.contains("1.7e9") && !svg.contains("1.71e9"), "{svg}");
        assert!(
            svg.contains("\n10\n</text>") && svg.contains("\n20\n</text>"),
            "ticks in seconds: {svg}"
        );
        // Times that read well as they are keep their axis.
        assert_eq!(time_origin(456_300.0, 459_700.0), None);
        assert_eq!(time_origin(0.0, 100.0), None);
        assert_eq!(time_origin(456_300.0, 456_300.5), Some(456_300.0));
        assert_eq!(time_origin(t0, t0 + 30.0), Some(t0));
    }

    /// Issue 25, item 5: an outage spike does not squash the typical error: the axis is
    /// sized from the percentiles, the spike is marked at the edge and the note says how
    /// far it goes.
    #[test]
    fn spikes_are_clipped_and_marked() {
        let noise: Vec<(f64, f64)> = (0..2000)
            .map(|k| (k as f64, ((k * 37 % 101) as f64 / 50.0) - 1.0))
            .collect();
        let mut spiky = noise.clone();
        for q in &mut spiky[1000..1020] {
            q.1 = 480.0 + q.0 - 1000.0;
        }
        let mut p = Panel::new("north error (m)");
        p.clip_outliers = true;
        p.layers.push(line(spiky));
        let ((a, b), clipped) = y_range(&p);
        assert!(a >= -2.5 && b <= 2.5, "typical range {a}..{b}");
        assert_eq!(clipped.map(|c| c.full.1), Some(499.0));
        let mut f = Figure::new("c", "clipped", "time_s (s)");
        f.panels.push(p.clone());
        let svg = f.to_svg().expect("svg");
        assert!(
            svg.contains("axis shows the typical values; beyond it: values up to 499 (▲)"),
            "{svg}"
        );
        // Without spikes, or without the flag, the axis shows everything.
        let mut calm = Panel::new("calm");
        calm.clip_outliers = true;
        calm.layers.push(line(noise));
        assert_eq!(y_range(&calm).1, None);
        p.clip_outliers = false;
        assert_eq!(y_range(&p), ((-1.0, 499.0), None));
    }
}
