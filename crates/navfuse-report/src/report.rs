//! The solution report: which figures, from which columns, and the summary table.
//!
//! Figures (file stem: content):
//! * `track`: the solution on a local east/north grid (metres, tangent plane at the first
//!   row), dead-reckoning stretches drawn over it, the reference, the onboard estimate and the
//!   GNSS fixes when given;
//! * `position`, `velocity`, `attitude`: errors against the reference with the solution's
//!   +-3 sigma band, or, without a reference, the values themselves with the band (position as
//!   local north/east/down from the first row);
//! * `accel_bias`, `gyro_bias`: the estimates with +-3 sigma bands, and the reference's
//!   injected biases when it carries them;
//! * `test_ratios`: the GNSS position and velocity innovation test ratios (NIS over the
//!   gate) of each update, with the gate at 1.
//!
//! Dead-reckoning stretches (`status == dead_reckoning`) are shaded on every time plot.

use crate::compare::{self, ErrorSeries};
use crate::decimate;
use crate::error::ReportError;
use crate::plot::{colors, Figure, Layer, Panel, Scale, Swatch};
use crate::table::{names, SolutionTable, Status};
use nalgebra::{Matrix3, Vector3};
use navfuse_core::wgs84::{c_ne, lla_to_ecef};
use navfuse_core::GnssSample;
use navfuse_io::{Sig, TrajectoryRow};
use plotters::style::RGBColor;
use std::path::{Path, PathBuf};

/// Slices per plotted series (each keeps at most four points): about one per pixel.
pub const PLOT_BUCKETS: usize = 1200;
/// Opacity of the +-3 sigma bands and of the dead-reckoning shading.
const BAND_OPACITY: f64 = 0.22;
const SPAN_OPACITY: f64 = 0.16;
/// Test ratios are drawn on a log axis; smaller values sit on this floor.
const RATIO_FLOOR: f64 = 1e-3;

/// An extra line on a time figure: three axes of values, their times, colour and label.
type Overlay<'a> = ([&'a [f64]; 3], &'a [f64], RGBColor, &'a str);
type Points = Vec<(f64, f64)>;

/// One line of the summary table.
#[derive(Clone, Debug, PartialEq)]
pub struct SummaryRow {
    pub group: String,
    pub name: String,
    pub value: String,
}

impl SummaryRow {
    pub fn new(group: &str, name: impl Into<String>, value: impl Into<String>) -> SummaryRow {
        SummaryRow {
            group: group.to_string(),
            name: name.into(),
            value: value.into(),
        }
    }
}

/// What a report is made of. References are in SI (radians).
pub struct ReportInput<'a> {
    pub title: String,
    pub solution: &'a SolutionTable,
    pub reference: Option<&'a [TrajectoryRow]>,
    pub onboard: Option<&'a [TrajectoryRow]>,
    pub gnss: Option<&'a [GnssSample]>,
    /// Rows the caller adds to the summary (scores computed elsewhere).
    pub extra_summary: Vec<SummaryRow>,
}

/// A drawn figure.
#[derive(Clone, Debug)]
pub struct RenderedFigure {
    pub name: String,
    pub title: String,
    pub svg: String,
}

#[derive(Clone, Debug)]
pub struct Report {
    pub title: String,
    pub figures: Vec<RenderedFigure>,
    pub summary: Vec<SummaryRow>,
}

/// The page written next to the SVG files.
pub const HTML_NAME: &str = "report.html";

impl Report {
    pub fn build(input: &ReportInput) -> Result<Report, ReportError> {
        let sol = input.solution;
        if sol.len() < 2 {
            return Err(ReportError::Input(format!(
                "{}: fewer than two solution rows",
                sol.path.display()
            )));
        }
        let rows = sol.trajectory();
        let ctx = Context::new(sol, &rows, input);
        let mut figs = vec![ctx.track()];
        figs.extend(ctx.position());
        figs.extend(ctx.velocity());
        figs.extend(ctx.attitude());
        figs.extend(ctx.bias(false));
        figs.extend(ctx.bias(true));
        figs.extend(ctx.test_ratios());
        let figures = figs
            .into_iter()
            .map(|f| {
                Ok(RenderedFigure {
                    svg: f.to_svg()?,
                    name: f.name,
                    title: f.title,
                })
            })
            .collect::<Result<Vec<_>, ReportError>>()?;
        let mut summary = ctx.summary();
        summary.extend(input.extra_summary.iter().cloned());
        Ok(Report {
            title: input.title.clone(),
            figures,
            summary,
        })
    }

    /// Write every figure as `NAME.svg` and the page as [`HTML_NAME`] into `dir` (created
    /// when missing). Returns the paths written.
    pub fn write(&self, dir: &Path) -> Result<Vec<PathBuf>, ReportError> {
        std::fs::create_dir_all(dir).map_err(|e| ReportError::io(dir, e))?;
        let mut out = Vec::new();
        for f in &self.figures {
            let p = dir.join(format!("{}.svg", f.name));
            write_atomic(&p, f.svg.as_bytes())?;
            out.push(p);
        }
        let p = dir.join(HTML_NAME);
        write_atomic(&p, crate::html::page(self).as_bytes())?;
        out.push(p);
        Ok(out)
    }
}

/// Write to a temporary name beside the target, then rename: never a half-written file.
pub(crate) fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), ReportError> {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned());
    let tmp = path.with_file_name(format!(
        ".{}.{}.tmp",
        name.unwrap_or_default(),
        std::process::id()
    ));
    std::fs::write(&tmp, bytes).map_err(|e| ReportError::io(&tmp, e))?;
    std::fs::rename(&tmp, path).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        ReportError::io(path, e)
    })
}

/// A local tangent plane at a geodetic origin: NED metres of any point.
#[derive(Clone, Copy, Debug)]
pub struct LocalGrid {
    r0_e: Vector3<f64>,
    c_ne: Matrix3<f64>,
    h0_m: f64,
}

impl LocalGrid {
    /// The plane at a point; without a height (`NaN`), at height 0.
    pub fn new(lat_rad: f64, lon_rad: f64, height_m: f64) -> LocalGrid {
        let h0_m = if height_m.is_finite() { height_m } else { 0.0 };
        LocalGrid {
            r0_e: lla_to_ecef(lat_rad, lon_rad, h0_m),
            c_ne: c_ne(lat_rad, lon_rad),
            h0_m,
        }
    }

    /// North, east, down (m) of a point; without a height, north and east at the origin's
    /// height and down `NaN`.
    pub fn ned(&self, lat_rad: f64, lon_rad: f64, height_m: f64) -> Vector3<f64> {
        if !height_m.is_finite() {
            let mut v = self.ned(lat_rad, lon_rad, self.h0_m);
            v.z = f64::NAN;
            return v;
        }
        self.c_ne * (lla_to_ecef(lat_rad, lon_rad, height_m) - self.r0_e)
    }
}

struct Context<'a> {
    sol: &'a SolutionTable,
    rows: &'a [TrajectoryRow],
    input: &'a ReportInput<'a>,
    t: &'a [f64],
    grid: LocalGrid,
    dr_spans: Vec<(f64, f64)>,
    align_spans: Vec<(f64, f64)>,
    /// Rows used to size band axes: all but `aligning` (a converging filter's sigma would
    /// flatten everything else).
    settled: Vec<bool>,
    err: Option<ErrorSeries>,
    onboard_err: Option<ErrorSeries>,
}

fn med_interval(t: &[f64]) -> f64 {
    let mut d: Vec<f64> = t
        .windows(2)
        .map(|w| w[1] - w[0])
        .filter(|d| *d > 0.0)
        .collect();
    if d.is_empty() {
        return 0.0;
    }
    let k = d.len() / 2;
    *d.select_nth_unstable_by(k, f64::total_cmp).1
}

impl<'a> Context<'a> {
    fn new(sol: &'a SolutionTable, rows: &'a [TrajectoryRow], input: &'a ReportInput<'a>) -> Self {
        let t = sol.t_s();
        let r0 = &rows[0];
        let half = 0.5 * med_interval(t);
        let spans = |kind: Status| -> Vec<(f64, f64)> {
            sol.status_runs()
                .into_iter()
                .filter(|r| r.0 == kind)
                .map(|(_, a, b)| (t[a] - half, t[b] + half))
                .collect()
        };
        let dr_spans = spans(Status::DeadReckoning);
        let align_spans = spans(Status::Aligning);
        let settled = match &sol.status {
            Some(s) if s.iter().any(|x| *x != Status::Aligning) => {
                s.iter().map(|x| *x != Status::Aligning).collect()
            }
            _ => vec![true; t.len()],
        };
        let err = input.reference.map(|r| compare::errors(rows, r));
        let onboard_err = match (input.reference, input.onboard) {
            (Some(r), Some(o)) => Some(compare::errors(o, r)),
            _ => None,
        };
        Context {
            sol,
            rows,
            input,
            t,
            grid: LocalGrid::new(r0.lat_rad, r0.lon_rad, r0.height_m),
            dr_spans,
            align_spans,
            settled,
            err,
            onboard_err,
        }
    }

    /// Seconds from the first row on the x axis when the times are large (Unix epoch).
    fn time_axis(&self, fig: &mut Figure) {
        fig.set_time_axis(self.t[0], self.t[self.t.len() - 1]);
    }

    /// Shaded status stretches: aligning (grey) and dead reckoning (orange).
    fn span_layers(&self) -> Vec<Layer> {
        let mut out = Vec::new();
        if !self.align_spans.is_empty() {
            out.push(Layer::Spans {
                spans: self.align_spans.clone(),
                color: colors::ALIGNING,
                opacity: SPAN_OPACITY,
            });
        }
        if !self.dr_spans.is_empty() {
            out.push(Layer::Spans {
                spans: self.dr_spans.clone(),
                color: colors::DEAD_RECKONING,
                opacity: SPAN_OPACITY,
            });
        }
        out
    }

    fn legend_spans(&self, fig: &mut Figure) {
        if !self.align_spans.is_empty() {
            fig.legend.push((
                Swatch::Fill(colors::ALIGNING, SPAN_OPACITY * 2.0),
                "aligning".into(),
            ));
        }
        if !self.dr_spans.is_empty() {
            fig.legend.push((
                Swatch::Fill(colors::DEAD_RECKONING, SPAN_OPACITY * 2.0),
                "dead reckoning".into(),
            ));
        }
    }

    fn line(&self, x: &[f64], y: &[f64], color: RGBColor, width: u32, wrap: bool) -> Layer {
        Layer::Line {
            runs: decimate::lines(x, y, PLOT_BUCKETS, wrap.then_some(180.0)),
            color,
            width,
            dashed: false,
        }
    }

    /// A +-3 sigma band around `center` (zero when `None`).
    /// With `wrap`, the band is cut where the centre wraps through +-180 deg.
    fn band(&self, center: Option<&[f64]>, sigma: &[f64], color: RGBColor, wrap: bool) -> Layer {
        let n = sigma.len();
        let c = |i: usize| match center {
            None => 0.0,
            Some(c) if wrap && i > 0 && (c[i] - c[i - 1]).abs() > 180.0 => f64::NAN,
            Some(c) => c[i],
        };
        let lo: Vec<f64> = (0..n).map(|i| c(i) - 3.0 * sigma[i]).collect();
        let hi: Vec<f64> = (0..n).map(|i| c(i) + 3.0 * sigma[i]).collect();
        let mut ext: Option<(f64, f64)> = None;
        for i in 0..n {
            if self.settled[i] && lo[i].is_finite() && hi[i].is_finite() {
                ext = Some(match ext {
                    None => (lo[i], hi[i]),
                    Some((a, b)) => (a.min(lo[i]), b.max(hi[i])),
                });
            }
        }
        Layer::Band {
            polys: decimate::bands(self.t, &lo, &hi, PLOT_BUCKETS),
            color,
            opacity: BAND_OPACITY,
            extent: ext,
        }
    }

    fn track(&self) -> Figure {
        let mut fig = Figure::new(
            "track",
            "Track on a local east/north grid (m, tangent plane at the first row)",
            "east (m)",
        );
        fig.equal_aspect = true;
        fig.width = 1000;
        fig.panel_height = 760;
        let mut p = Panel::new("north (m)");
        let en = |lat: f64, lon: f64, h: f64| {
            let v = self.grid.ned(lat, lon, h);
            (v.y, v.x)
        };
        let pts: Vec<(f64, f64)> = self
            .rows
            .iter()
            .map(|r| en(r.lat_rad, r.lon_rad, r.height_m))
            .collect();
        let (mut lo, mut hi) = ((f64::MAX, f64::MAX), (f64::MIN, f64::MIN));
        for q in &pts {
            lo = (lo.0.min(q.0), lo.1.min(q.1));
            hi = (hi.0.max(q.0), hi.1.max(q.1));
        }
        let step = ((hi.0 - lo.0).max(hi.1 - lo.1) / 3000.0).max(1e-3);
        if let Some(g) = self.input.gnss {
            let fixes: Vec<(f64, f64)> = g
                .iter()
                .map(|s| en(s.lat_rad, s.lon_rad, s.height_m))
                .collect();
            p.layers.push(Layer::Dots {
                pts: decimate::path(&fixes, step),
                color: colors::GNSS,
                radius: 2,
            });
            fig.legend.push((
                Swatch::Dot(colors::GNSS),
                format!("GNSS fixes ({})", g.len()),
            ));
        }
        for (rows, color, label) in [
            (self.input.reference, colors::REFERENCE, "reference"),
            (self.input.onboard, colors::ONBOARD, "onboard estimate"),
        ] {
            if let Some(rows) = rows {
                let q: Vec<(f64, f64)> = rows
                    .iter()
                    .map(|r| en(r.lat_rad, r.lon_rad, r.height_m))
                    .collect();
                p.layers.push(Layer::Line {
                    runs: vec![decimate::path(&q, step)],
                    color,
                    width: 1,
                    dashed: false,
                });
                fig.legend.push((Swatch::Line(color, false), label.into()));
            }
        }
        p.layers.push(Layer::Line {
            runs: vec![decimate::path(&pts, step)],
            color: colors::ESTIMATE,
            width: 2,
            dashed: false,
        });
        fig.legend
            .push((Swatch::Line(colors::ESTIMATE, false), "solution".into()));
        let dr: Vec<Vec<(f64, f64)>> = self
            .sol
            .status_runs()
            .into_iter()
            .filter(|r| r.0 == Status::DeadReckoning)
            .map(|(_, a, b)| decimate::path(&pts[a..=b], step))
            .collect();
        if !dr.is_empty() {
            p.layers.push(Layer::Line {
                runs: dr,
                color: colors::DEAD_RECKONING,
                width: 5,
                dashed: false,
            });
            fig.legend.push((
                Swatch::Line(colors::DEAD_RECKONING, false),
                "dead reckoning (no accepted GNSS)".into(),
            ));
        }
        if let (Some(a), Some(b)) = (pts.first(), pts.last()) {
            p.layers.push(Layer::Marker {
                at: *a,
                color: RGBColor(60, 200, 60),
                text: "start".into(),
            });
            p.layers.push(Layer::Marker {
                at: *b,
                color: RGBColor(220, 50, 50),
                text: "end".into(),
            });
        }
        fig.panels.push(p);
        fig
    }

    /// A three-panel time figure: values or errors, bands from `sigma`, overlay lines.
    #[allow(clippy::too_many_arguments)]
    fn triple_figure(
        &self,
        name: &str,
        title: &str,
        axes: [&str; 3],
        main: [&[f64]; 3],
        main_label: &str,
        sigma: Option<[&[f64]; 3]>,
        band_centered: bool,
        overlays: &[Overlay],
        wrap_last: bool,
    ) -> Figure {
        let mut fig = Figure::new(name, title, "time_s (s)");
        self.time_axis(&mut fig);
        fig.legend
            .push((Swatch::Line(colors::ESTIMATE, false), main_label.into()));
        if sigma.is_some() {
            fig.legend.push((
                Swatch::Fill(colors::ESTIMATE, BAND_OPACITY * 1.5),
                "±3σ (solution)".into(),
            ));
        }
        for (_, _, c, l) in overlays {
            fig.legend.push((Swatch::Line(*c, false), l.to_string()));
        }
        self.legend_spans(&mut fig);
        for k in 0..3 {
            let mut p = Panel::new(axes[k]);
            // Errors: the axis shows the typical error, outage spikes are marked at its edge.
            p.clip_outliers = !band_centered;
            p.layers.extend(self.span_layers());
            let wrap = wrap_last && k == 2;
            if let Some(sig) = sigma {
                let center = band_centered.then_some(main[k]);
                p.layers
                    .push(self.band(center, sig[k], colors::ESTIMATE, wrap));
            }
            for (ys, ts, c, _) in overlays {
                p.layers.push(self.line(ts, ys[k], *c, 1, wrap));
            }
            p.layers
                .push(self.line(self.t, main[k], colors::ESTIMATE, 1, wrap));
            fig.panels.push(p);
        }
        fig
    }

    fn onboard_overlay<'b>(
        &'b self,
        values: &'b Option<([Vec<f64>; 3], Vec<f64>)>,
        errs: Option<[&'b [f64]; 3]>,
    ) -> Vec<Overlay<'b>> {
        let mut out = Vec::new();
        if let (Some(e), Some(oe)) = (errs, &self.onboard_err) {
            out.push((
                e,
                oe.t_s.as_slice(),
                colors::ONBOARD,
                "onboard estimate error",
            ));
        } else if let Some((v, t)) = values {
            out.push((
                [v[0].as_slice(), v[1].as_slice(), v[2].as_slice()],
                t.as_slice(),
                colors::ONBOARD,
                "onboard estimate",
            ));
        }
        out
    }

    fn position(&self) -> Option<Figure> {
        let sigma = self.sol.triple(names::POS_STD);
        if let Some(e) = &self.err {
            let oe = self
                .onboard_err
                .as_ref()
                .map(|o| o.pos_m.each_ref().map(|v| v.as_slice()));
            let ov = self.onboard_overlay(&None, oe);
            return Some(self.triple_figure(
                "position",
                "Position error against the reference (NED, m) with the solution's ±3σ",
                ["north error (m)", "east error (m)", "down error (m)"],
                e.pos_m.each_ref().map(|v| v.as_slice()),
                "solution error",
                sigma,
                false,
                &ov,
                false,
            ));
        }
        let ned: Vec<Vector3<f64>> = self
            .rows
            .iter()
            .map(|r| self.grid.ned(r.lat_rad, r.lon_rad, r.height_m))
            .collect();
        let v: [Vec<f64>; 3] = std::array::from_fn(|k| ned.iter().map(|x| x[k]).collect());
        let onboard = self.input.onboard.map(|o| {
            let n: Vec<Vector3<f64>> = o
                .iter()
                .map(|r| self.grid.ned(r.lat_rad, r.lon_rad, r.height_m))
                .collect();
            let vals: [Vec<f64>; 3] = std::array::from_fn(|k| n.iter().map(|x| x[k]).collect());
            (vals, o.iter().map(|r| r.t_s).collect::<Vec<f64>>())
        });
        let ov = self.onboard_overlay(&onboard, None);
        Some(self.triple_figure(
            "position",
            "Position (local north/east/down from the first row, m) with ±3σ",
            ["north (m)", "east (m)", "down (m)"],
            v.each_ref().map(|v| v.as_slice()),
            "solution",
            sigma,
            true,
            &ov,
            false,
        ))
    }

    fn velocity(&self) -> Option<Figure> {
        let sigma = self.sol.triple(names::VEL_STD);
        if let Some(e) = &self.err {
            if e.vel_mps[0].iter().any(|x| x.is_finite()) {
                let oe = self
                    .onboard_err
                    .as_ref()
                    .map(|o| o.vel_mps.each_ref().map(|v| v.as_slice()));
                let ov = self.onboard_overlay(&None, oe);
                return Some(self.triple_figure(
                    "velocity",
                    "Velocity error against the reference (NED, m/s) with the solution's ±3σ",
                    ["north error (m/s)", "east error (m/s)", "down error (m/s)"],
                    e.vel_mps.each_ref().map(|v| v.as_slice()),
                    "solution error",
                    sigma,
                    false,
                    &ov,
                    false,
                ));
            }
        }
        let v = self.sol.triple(names::VEL)?;
        let onboard = self.input.onboard.map(|o| {
            let vals: [Vec<f64>; 3] = std::array::from_fn(|k| {
                o.iter()
                    .map(|r| r.vel_n_mps.map_or(f64::NAN, |v| v[k]))
                    .collect()
            });
            (vals, o.iter().map(|r| r.t_s).collect::<Vec<f64>>())
        });
        let ov = self.onboard_overlay(&onboard, None);
        Some(self.triple_figure(
            "velocity",
            "Velocity (NED, m/s) with ±3σ",
            ["north (m/s)", "east (m/s)", "down (m/s)"],
            v,
            "solution",
            sigma,
            true,
            &ov,
            false,
        ))
    }

    fn attitude(&self) -> Option<Figure> {
        let sigma = self.sol.triple(names::ATT_STD);
        if let Some(e) = &self.err {
            if e.att_deg[0].iter().any(|x| x.is_finite()) {
                let oe = self
                    .onboard_err
                    .as_ref()
                    .map(|o| o.att_deg.each_ref().map(|v| v.as_slice()));
                let ov = self.onboard_overlay(&None, oe);
                return Some(self.triple_figure(
                    "attitude",
                    "Attitude error against the reference (deg) with the solution's ±3σ (about N, E, D)",
                    ["roll error (deg)", "pitch error (deg)", "yaw error (deg)"],
                    e.att_deg.each_ref().map(|v| v.as_slice()),
                    "solution error",
                    sigma,
                    false,
                    &ov,
                    false,
                ));
            }
        }
        let v = self.sol.triple(names::RPY)?;
        let onboard = self.input.onboard.map(|o| {
            let vals: [Vec<f64>; 3] = std::array::from_fn(|k| {
                o.iter()
                    .map(|r| r.rpy_rad.map_or(f64::NAN, |v| v[k].to_degrees()))
                    .collect()
            });
            (vals, o.iter().map(|r| r.t_s).collect::<Vec<f64>>())
        });
        let ov = self.onboard_overlay(&onboard, None);
        Some(self.triple_figure(
            "attitude",
            "Attitude (roll, pitch, yaw in deg) with ±3σ (about N, E, D)",
            ["roll (deg)", "pitch (deg)", "yaw (deg)"],
            v,
            "solution",
            sigma,
            true,
            &ov,
            true,
        ))
    }

    fn bias(&self, gyro: bool) -> Option<Figure> {
        let (cols, std_cols, name, title, unit) = if gyro {
            (
                names::GYRO_BIAS,
                names::GYRO_BIAS_STD,
                "gyro_bias",
                "Gyro bias estimate (body axes, deg/h) with ±3σ",
                "deg/h",
            )
        } else {
            (
                names::ACCEL_BIAS,
                names::ACCEL_BIAS_STD,
                "accel_bias",
                "Accelerometer bias estimate (body axes, m/s²) with ±3σ",
                "m/s²",
            )
        };
        let v = self.sol.triple(cols)?;
        if v[0].iter().all(|x| !x.is_finite()) {
            return None;
        }
        let sigma = self.sol.triple(std_cols);
        // The reference's injected bias, when it carries one.
        let truth: Option<([Vec<f64>; 3], Vec<f64>)> = self.input.reference.and_then(|r| {
            let get = |row: &TrajectoryRow| {
                if gyro {
                    row.gyro_bias_radps
                        .map(|b| b / navfuse_core::units::DEG_PER_H)
                } else {
                    row.accel_bias_mps2
                }
            };
            r.iter().any(|row| get(row).is_some()).then(|| {
                let vals: [Vec<f64>; 3] = std::array::from_fn(|k| {
                    r.iter()
                        .map(|row| get(row).map_or(f64::NAN, |b| b[k]))
                        .collect()
                });
                (vals, r.iter().map(|row| row.t_s).collect())
            })
        });
        let overlays: Vec<Overlay> = truth
            .as_ref()
            .map(|(v, t)| {
                (
                    [v[0].as_slice(), v[1].as_slice(), v[2].as_slice()],
                    t.as_slice(),
                    colors::REFERENCE,
                    "reference (injected bias)",
                )
            })
            .into_iter()
            .collect();
        Some(self.triple_figure(
            name,
            title,
            [
                &format!("x ({unit})"),
                &format!("y ({unit})"),
                &format!("z ({unit})"),
            ],
            v,
            "estimate",
            sigma,
            true,
            &overlays,
            false,
        ))
    }

    /// Distinct updates of a held test-ratio column: `(t, ratio)` where the value changes.
    fn updates(&self, col: &[f64]) -> Vec<(f64, f64)> {
        let mut out = Vec::new();
        let mut prev = f64::NAN;
        for (i, &r) in col.iter().enumerate() {
            if r.is_finite() && r != prev {
                out.push((self.t[i], r));
            }
            prev = r;
        }
        out
    }

    fn test_ratios(&self) -> Option<Figure> {
        let pos = self.sol.col_with_values(names::POS_TEST_RATIO);
        let vel = self.sol.col_with_values(names::VEL_TEST_RATIO);
        if pos.is_none() && vel.is_none() {
            return None;
        }
        let mut fig = Figure::new(
            "test_ratios",
            "GNSS innovation test ratios (NIS over the gate; > 1 rejected)",
            "time_s (s)",
        );
        self.time_axis(&mut fig);
        fig.panel_height = 260;
        fig.legend
            .push((Swatch::Dot(colors::ESTIMATE), "update, accepted".into()));
        fig.legend.push((
            Swatch::Dot(colors::REJECTED),
            "update, rejected (> 1)".into(),
        ));
        fig.legend
            .push((Swatch::Line(colors::GATE, true), "gate (1.0)".into()));
        self.legend_spans(&mut fig);
        for (col, label) in [(pos, "position test ratio"), (vel, "velocity test ratio")] {
            let Some(col) = col else { continue };
            let u = self.updates(col);
            let mut p = Panel::new(label);
            p.y_scale = Scale::Log;
            p.y_include.push(3.0);
            p.layers.extend(self.span_layers());
            let thin = |v: Vec<(f64, f64)>| -> Vec<(f64, f64)> {
                if v.len() <= 4 * PLOT_BUCKETS {
                    return v;
                }
                let (x, y): (Vec<f64>, Vec<f64>) = v.into_iter().unzip();
                decimate::lines(&x, &y, PLOT_BUCKETS, None)
                    .into_iter()
                    .flatten()
                    .collect()
            };
            let floor = |v: Vec<(f64, f64)>| -> Vec<(f64, f64)> {
                v.into_iter()
                    .map(|(t, r)| (t, r.max(RATIO_FLOOR)))
                    .collect()
            };
            let (ok, bad): (Points, Points) = u.into_iter().partition(|q| q.1 <= 1.0);
            p.layers.push(Layer::Dots {
                pts: thin(floor(ok)),
                color: colors::ESTIMATE,
                radius: 2,
            });
            p.layers.push(Layer::Dots {
                pts: bad,
                color: colors::REJECTED,
                radius: 3,
            });
            p.layers.push(Layer::HLine {
                y: 1.0,
                color: colors::GATE,
                dashed: true,
            });
            fig.panels.push(p);
        }
        Some(fig)
    }

    fn summary(&self) -> Vec<SummaryRow> {
        let mut s = Vec::new();
        let t = self.t;
        let (t0, t1) = (t[0], t[t.len() - 1]);
        let g = "solution";
        s.push(SummaryRow::new(
            g,
            "file",
            self.sol.path.display().to_string(),
        ));
        s.push(SummaryRow::new(g, "rows", format!("{}", t.len())));
        if self.sol.skipped.count > 0 {
            s.push(SummaryRow::new(
                g,
                "rows skipped (unreadable)",
                format!("{}", self.sol.skipped.count),
            ));
        }
        s.push(SummaryRow::new(
            g,
            "time span",
            format!("{t0:.3} .. {t1:.3} s"),
        ));
        s.push(SummaryRow::new(
            g,
            "duration",
            format!("{:.1} s ({:.1} min)", t1 - t0, (t1 - t0) / 60.0),
        ));
        let dt = med_interval(t);
        if dt > 0.0 {
            s.push(SummaryRow::new(
                g,
                "row interval (median)",
                format!("{} s ({} Hz)", Sig(dt, 3), Sig(1.0 / dt, 3)),
            ));
        }
        if let Some(st) = &self.sol.status {
            let g = "status (share of rows)";
            for kind in Status::ALL {
                let n = st.iter().filter(|x| **x == kind).count();
                if n > 0 {
                    s.push(SummaryRow::new(
                        g,
                        kind.name(),
                        format!("{:.1} % ({n} rows)", 100.0 * n as f64 / st.len() as f64),
                    ));
                }
            }
            let spans = self.sol.dead_reckoning_spans();
            if !spans.is_empty() {
                let lens: Vec<f64> = spans.iter().map(|(a, b)| b - a + dt).collect();
                let longest = lens.iter().copied().fold(0.0, f64::max);
                let total: f64 = lens.iter().sum();
                s.push(SummaryRow::new(
                    g,
                    "dead-reckoning stretches",
                    format!(
                        "{} (longest {longest:.1} s, total {total:.1} s)",
                        spans.len()
                    ),
                ));
            }
        }
        for (col, label) in [
            (names::POS_TEST_RATIO, "position"),
            (names::VEL_TEST_RATIO, "velocity"),
        ] {
            if let Some(c) = self.sol.col_with_values(col) {
                let u = self.updates(c);
                let rejected = u.iter().filter(|q| q.1 > 1.0).count();
                let mut r: Vec<f64> = u.iter().map(|q| q.1).collect();
                r.sort_by(f64::total_cmp);
                let median = r.get(r.len() / 2).copied().unwrap_or(f64::NAN);
                s.push(SummaryRow::new(
                    "GNSS updates",
                    format!("{label} test ratio"),
                    format!(
                        "{} updates, {rejected} over the gate, median {}",
                        u.len(),
                        Sig(median, 3)
                    ),
                ));
            }
        }
        if let Some(gn) = self.input.gnss {
            s.push(SummaryRow::new(
                "GNSS updates",
                "fixes in the GNSS file",
                format!("{}", gn.len()),
            ));
        }
        if let Some(e) = &self.err {
            s.push(SummaryRow::new(
                "plots",
                "solution epochs with a reference",
                format!("{} of {}", e.epochs(), t.len()),
            ));
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use navfuse_core::units::DEG;
    use navfuse_io::solution::COLUMNS;

    /// Issue 25, items 5 and 9: a PX4-like solution (Unix-epoch times, test ratios of a few
    /// 1e-4) against a reference with an outage spike.
    #[test]
    fn epoch_times_small_ratios_and_a_spike() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("sol.csv");
        let t0 = 1_710_773_350.35;
        let col = |n: &str| COLUMNS.iter().position(|c| *c == n).expect("column");
        let mut text = COLUMNS.join(",");
        text.push('\n');
        let n = 600;
        for k in 0..n {
            let mut cells = vec![String::new(); COLUMNS.len()];
            cells[col(names::TIME)] = format!("{}", t0 + 0.1 * k as f64);
            cells[col(names::LAT)] = "47.3977".into();
            cells[col(names::LON)] = "8.5455".into();
            cells[col(names::HEIGHT)] = "488".into();
            for c in names::POS_STD {
                cells[col(c)] = "0.5".into();
            }
            let r = 0.00043 * (1.0 + ((k % 10) as f64 - 5.0) * 1e-3);
            cells[col(names::POS_TEST_RATIO)] = format!("{r}");
            cells[col(names::STATUS)] = "nominal".into();
            text.push_str(&cells.join(","));
            text.push('\n');
        }
        std::fs::write(&path, text).expect("write");
        let sol = SolutionTable::read(&path).expect("read");
        // The reference: centimetres off, except 2 s where it is 40 m off (an outage).
        let reference: Vec<TrajectoryRow> = (0..n)
            .map(|k| {
                let off = if (300..320).contains(&k) {
                    40.0
                } else {
                    0.01 * (k % 3) as f64
                };
                TrajectoryRow {
                    t_s: t0 + 0.1 * k as f64,
                    lat_rad: (47.3977 + off / 111_200.0) * DEG,
                    lon_rad: 8.5455 * DEG,
                    height_m: 488.0,
                    ..TrajectoryRow::default()
                }
            })
            .collect();
        let report = Report::build(&ReportInput {
            title: "t".into(),
            solution: &sol,
            reference: Some(&reference),
            onboard: None,
            gnss: None,
            extra_summary: Vec::new(),
        })
        .expect("report");
        let ratio = report
            .summary
            .iter()
            .find(|r| r.name == "position test ratio")
            .expect("ratio row");
        assert!(ratio.value.ends_with("median 0.000430"), "{}", ratio.value);
        let svg = |name: &str| {
            &report
                .figures
                .iter()
                .find(|f| f.name == name)
                .expect("figure")
                .svg
        };
        for name in ["position", "test_ratios"] {
            let s = svg(name);
            assert!(
                s.contains("time since time_s = 1710773350.35 (s)"),
                "{name}"
            );
            assert!(!s.contains("1.7e9") && !s.contains("1.71e9"), "{name}: {s}");
        }
        let pos = svg("position");
        assert!(
            pos.contains("axis shows the typical values; beyond it: values down to -40"),
            "the spike is clipped and named: {pos}"
        );
    }
}
