//! Map tracks of a solution for GIS tools and virtual globes (QGIS, Google Earth), written
//! with the georust crates: GeoJSON (`geojson`), KML (`kml`) and GPX (`gpx`).
//!
//! The track is cut into stretches of one `status`; a stretch starts at the last point of
//! the one before so the line stays continuous, and a time gap (a clock restart, a cut file)
//! starts a new, unconnected stretch. Points closer than [`MIN_SPACING_M`] to the last kept
//! one are dropped (a car parked for ten minutes is one point, not 6000).
//!
//! * GeoJSON (RFC 7946): a FeatureCollection of LineStrings `[lon, lat, height]` with
//!   `status`, `start_time_s`, `end_time_s` and simplestyle `stroke` properties; heights are
//!   above the WGS-84 ellipsoid, as RFC 7946 defines them.
//! * KML 2.2: a Document with one Style per status and one Placemark per stretch (status and
//!   times in ExtendedData), clamped to the ground (KML altitudes are above mean sea level,
//!   which navfuse does not model).
//! * GPX 1.1: track "navfuse solution" with one segment per time-contiguous run, and, when
//!   there are any, track "dead reckoning" with those stretches. `ele` holds the height above
//!   the ellipsoid (no geoid model here); points carry no time (the solution's time base is
//!   the input's, not UTC).

use crate::error::ReportError;
use crate::report::LocalGrid;
use crate::table::{SolutionTable, Status};
use std::collections::HashMap;
use std::path::Path;

/// Points closer than this to the last kept point are dropped (m).
pub const MIN_SPACING_M: f64 = 0.5;
/// Consecutive rows further apart than this many median row intervals (and at least 1 s)
/// are not joined.
const GAP_INTERVALS: f64 = 10.0;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TrackFormat {
    GeoJson,
    Kml,
    Gpx,
}

impl TrackFormat {
    /// From the file extension: `.geojson` / `.json`, `.kml`, `.gpx`.
    pub fn from_path(path: &Path) -> Option<TrackFormat> {
        let ext = path.extension()?.to_str()?.to_ascii_lowercase();
        match ext.as_str() {
            "geojson" | "json" => Some(TrackFormat::GeoJson),
            "kml" => Some(TrackFormat::Kml),
            "gpx" => Some(TrackFormat::Gpx),
            _ => None,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            TrackFormat::GeoJson => "GeoJSON",
            TrackFormat::Kml => "KML",
            TrackFormat::Gpx => "GPX",
        }
    }
}

/// A run of one status: positions `[lon_deg, lat_deg, height_m]`.
#[derive(Clone, Debug, PartialEq)]
pub struct Stretch {
    /// `None` when the solution has no `status` column.
    pub status: Option<Status>,
    pub start_time_s: f64,
    pub end_time_s: f64,
    pub points: Vec<[f64; 3]>,
    /// True when this stretch starts where the previous one ended.
    pub joined: bool,
}

/// Cut a solution into thinned stretches.
pub fn stretches(sol: &SolutionTable) -> Vec<Stretch> {
    let t = sol.t_s();
    let (Some(lat), Some(lon), Some(h)) = (
        sol.col(crate::table::names::LAT),
        sol.col(crate::table::names::LON),
        sol.col(crate::table::names::HEIGHT),
    ) else {
        return Vec::new();
    };
    if t.is_empty() {
        return Vec::new();
    }
    let mut d: Vec<f64> = t
        .windows(2)
        .map(|w| w[1] - w[0])
        .filter(|x| *x > 0.0)
        .collect();
    let med = if d.is_empty() {
        1.0
    } else {
        let k = d.len() / 2;
        *d.select_nth_unstable_by(k, f64::total_cmp).1
    };
    let max_gap = (GAP_INTERVALS * med).max(1.0);
    let grid = LocalGrid::new(lat[0].to_radians(), lon[0].to_radians(), h[0]);
    let ne = |i: usize| {
        let v = grid.ned(lat[i].to_radians(), lon[i].to_radians(), h[i]);
        (v.x, v.y)
    };
    let status = |i: usize| sol.status.as_ref().map(|s| s[i]);
    let mut out: Vec<Stretch> = Vec::new();
    let mut last_kept = ne(0);
    let mut cur = Stretch {
        status: status(0),
        start_time_s: t[0],
        end_time_s: t[0],
        points: vec![[lon[0], lat[0], h[0]]],
        joined: false,
    };
    for i in 1..t.len() {
        let gap = !(t[i] - t[i - 1]).is_finite() || (t[i] - t[i - 1]).abs() > max_gap;
        let st = status(i);
        if gap || st != cur.status {
            let last_row = [lon[i - 1], lat[i - 1], h[i - 1]];
            if cur.points.last() != Some(&last_row) {
                cur.points.push(last_row);
            }
            let joined = !gap;
            let mut next = Stretch {
                status: st,
                start_time_s: if joined { t[i - 1] } else { t[i] },
                end_time_s: t[i],
                points: Vec::new(),
                joined,
            };
            if joined {
                next.points.push(last_row);
            }
            next.points.push([lon[i], lat[i], h[i]]);
            out.push(std::mem::replace(&mut cur, next));
            last_kept = ne(i);
            continue;
        }
        cur.end_time_s = t[i];
        let q = ne(i);
        if (q.0 - last_kept.0).hypot(q.1 - last_kept.1) >= MIN_SPACING_M {
            cur.points.push([lon[i], lat[i], h[i]]);
            last_kept = q;
        }
    }
    let n = t.len() - 1;
    let last_row = [lon[n], lat[n], h[n]];
    if cur.points.last() != Some(&last_row) {
        cur.points.push(last_row);
    }
    out.push(cur);
    out
}

fn status_name(s: Option<Status>) -> &'static str {
    s.map_or("solution", Status::name)
}

/// `(red, green, blue)` of each status, as in the report's plots.
fn status_rgb(s: Option<Status>) -> (u8, u8, u8) {
    match s {
        Some(Status::DeadReckoning) => (255, 127, 14),
        Some(Status::Aligning) => (140, 140, 140),
        Some(Status::Realigning) => (188, 189, 34),
        Some(Status::Degraded) => (214, 39, 40),
        Some(Status::Other) => (148, 103, 189),
        Some(Status::Nominal) | None => (31, 119, 180),
    }
}

/// Write the track of `sol` to `path` in `format`. Returns the number of stretches.
pub fn write(sol: &SolutionTable, path: &Path, format: TrackFormat) -> Result<usize, ReportError> {
    let st = stretches(sol);
    let name = format!(
        "navfuse solution {}",
        sol.path
            .file_name()
            .map_or(String::new(), |n| n.to_string_lossy().into_owned())
    );
    let err = |msg: String| ReportError::Track {
        path: path.to_path_buf(),
        kind: format.name(),
        msg,
    };
    let bytes = match format {
        TrackFormat::GeoJson => geojson_bytes(&st, &name),
        TrackFormat::Kml => kml_bytes(&st, &name).map_err(err)?,
        TrackFormat::Gpx => gpx_bytes(&st, &name).map_err(err)?,
    };
    crate::report::write_atomic(path, &bytes)?;
    Ok(st.len())
}

fn geojson_bytes(st: &[Stretch], name: &str) -> Vec<u8> {
    use geojson::{Feature, FeatureCollection, Geometry, JsonObject, JsonValue};
    let features = st
        .iter()
        .map(|s| {
            let mut props = JsonObject::new();
            props.insert("status".into(), JsonValue::from(status_name(s.status)));
            props.insert("start_time_s".into(), JsonValue::from(s.start_time_s));
            props.insert("end_time_s".into(), JsonValue::from(s.end_time_s));
            let (r, g, b) = status_rgb(s.status);
            props.insert(
                "stroke".into(),
                JsonValue::from(format!("#{r:02x}{g:02x}{b:02x}")),
            );
            props.insert(
                "stroke-width".into(),
                JsonValue::from(if s.status == Some(Status::DeadReckoning) {
                    4
                } else {
                    2
                }),
            );
            let geometry = if s.points.len() >= 2 {
                Geometry::new_line_string(s.points.iter().copied())
            } else {
                Geometry::new_point(s.points[0])
            };
            Feature {
                bbox: None,
                geometry: Some(geometry),
                id: None,
                properties: Some(props),
                foreign_members: None,
            }
        })
        .collect();
    let mut fm = JsonObject::new();
    fm.insert("name".into(), JsonValue::from(name));
    let fc = FeatureCollection {
        bbox: None,
        features,
        foreign_members: Some(fm),
    };
    let mut s = fc.to_string();
    s.push('\n');
    s.into_bytes()
}

fn kml_bytes(st: &[Stretch], name: &str) -> Result<Vec<u8>, String> {
    use kml::types::{
        AltitudeMode, Coord, Element, Geometry, LineString, LineStyle, Placemark, Point, Style,
    };
    use kml::{Kml, KmlDocument, KmlVersion, KmlWriter};
    let text = |n: &str, v: &str| Element {
        name: n.into(),
        content: Some(v.into()),
        ..Element::default()
    };
    let mut elements: Vec<Kml> = vec![Kml::Element(text("name", name))];
    let mut seen: Vec<Option<Status>> = Vec::new();
    for s in st {
        if !seen.contains(&s.status) {
            seen.push(s.status);
        }
    }
    for s in &seen {
        let (r, g, b) = status_rgb(*s);
        elements.push(Kml::Style(Style {
            id: Some(status_name(*s).into()),
            line: Some(LineStyle {
                // KML colours are aabbggrr.
                color: format!("ff{b:02x}{g:02x}{r:02x}"),
                width: if *s == Some(Status::DeadReckoning) {
                    5.0
                } else {
                    3.0
                },
                ..LineStyle::default()
            }),
            ..Style::default()
        }));
    }
    for s in st {
        let data = |n: &str, v: String| Element {
            name: "Data".into(),
            attrs: HashMap::from([("name".to_string(), n.to_string())]),
            children: vec![text("value", &v)],
            ..Element::default()
        };
        let coords: Vec<Coord> = s
            .points
            .iter()
            .map(|p| Coord::new(p[0], p[1], Some(p[2])))
            .collect();
        let geometry = if coords.len() >= 2 {
            Geometry::LineString(LineString {
                coords,
                tessellate: true,
                altitude_mode: AltitudeMode::ClampToGround,
                ..LineString::default()
            })
        } else {
            Geometry::Point(Point {
                coord: coords[0],
                altitude_mode: AltitudeMode::ClampToGround,
                ..Point::default()
            })
        };
        elements.push(Kml::Placemark(Placemark {
            name: Some(format!(
                "{} {:.1} .. {:.1} s",
                status_name(s.status),
                s.start_time_s,
                s.end_time_s
            )),
            description: Some("heights are above the WGS-84 ellipsoid".into()),
            geometry: Some(geometry),
            // styleUrl and ExtendedData as children: written before the geometry, in the
            // order the KML schema gives.
            children: vec![
                text("styleUrl", &format!("#{}", status_name(s.status))),
                Element {
                    name: "ExtendedData".into(),
                    children: vec![
                        data("status", status_name(s.status).into()),
                        data("start_time_s", format!("{}", s.start_time_s)),
                        data("end_time_s", format!("{}", s.end_time_s)),
                    ],
                    ..Element::default()
                },
            ],
            ..Placemark::default()
        }));
    }
    let doc = Kml::KmlDocument(KmlDocument {
        version: KmlVersion::V22,
        attrs: HashMap::from([(
            "xmlns".to_string(),
            "http://www.opengis.net/kml/2.2".to_string(),
        )]),
        elements: vec![Kml::Document {
            attrs: HashMap::new(),
            elements,
        }],
    });
    let mut buf = b"<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n".to_vec();
    KmlWriter::<_, f64>::from_writer(&mut buf)
        .write(&doc)
        .map_err(|e| e.to_string())?;
    buf.push(b'\n');
    Ok(buf)
}

fn gpx_bytes(st: &[Stretch], name: &str) -> Result<Vec<u8>, String> {
    use gpx::{Gpx, GpxVersion, Metadata, Track, TrackSegment, Waypoint};
    let wpt = |p: &[f64; 3]| {
        let mut w = Waypoint::new(geo_types::Point::new(p[0], p[1]));
        w.elevation = Some(p[2]);
        w
    };
    let mut all = Track {
        name: Some(name.to_string()),
        description: Some("ele is the height above the WGS-84 ellipsoid".into()),
        type_: Some("solution".into()),
        ..Track::new()
    };
    for s in st {
        if !s.joined || all.segments.is_empty() {
            all.segments.push(TrackSegment::new());
        }
        let seg = all.segments.last_mut().ok_or("no segment")?;
        let skip = usize::from(s.joined && !seg.points.is_empty());
        seg.points.extend(s.points.iter().skip(skip).map(wpt));
    }
    let mut tracks = vec![all];
    let dr: Vec<TrackSegment> = st
        .iter()
        .filter(|s| s.status == Some(Status::DeadReckoning))
        .map(|s| TrackSegment {
            points: s.points.iter().map(wpt).collect(),
        })
        .collect();
    if !dr.is_empty() {
        tracks.push(Track {
            name: Some("dead reckoning".into()),
            description: Some("stretches without accepted GNSS".into()),
            type_: Some("dead_reckoning".into()),
            segments: dr,
            ..Track::new()
        });
    }
    let doc = Gpx {
        version: GpxVersion::Gpx11,
        creator: Some("navfuse".into()),
        metadata: Some(Metadata {
            name: Some(name.to_string()),
            ..Metadata::default()
        }),
        tracks,
        ..Gpx::default()
    };
    let mut buf = Vec::new();
    gpx::write(&doc, &mut buf).map_err(|e| e.to_string())?;
    buf.push(b'\n');
    Ok(buf)
}

/// What a track file holds, read back with the same crates.
#[derive(Clone, Debug, PartialEq)]
pub struct TrackSummary {
    /// Line strings (GeoJSON / KML features, GPX segments).
    pub lines: usize,
    pub points: usize,
    /// `[lon, lat]` of the first and last point.
    pub first: [f64; 2],
    pub last: [f64; 2],
    /// Status names found (GeoJSON properties, KML ExtendedData, GPX track types).
    pub statuses: Vec<String>,
}

fn summarise(lines: Vec<Vec<[f64; 2]>>, statuses: Vec<String>) -> Result<TrackSummary, String> {
    let first = *lines
        .iter()
        .find_map(|l| l.first())
        .ok_or("the track has no points")?;
    let last = *lines
        .iter()
        .rev()
        .find_map(|l| l.last())
        .ok_or("the track has no points")?;
    let mut st = statuses;
    st.sort();
    st.dedup();
    Ok(TrackSummary {
        lines: lines.len(),
        points: lines.iter().map(Vec::len).sum(),
        first,
        last,
        statuses: st,
    })
}

/// Parse a track file back (GeoJSON, KML or GPX by extension).
pub fn read_back(path: &Path) -> Result<TrackSummary, ReportError> {
    let format = TrackFormat::from_path(path).ok_or_else(|| ReportError::Format {
        path: path.to_path_buf(),
        msg: "unknown track extension (want .geojson, .kml or .gpx)".into(),
    })?;
    let bad = |msg: String| ReportError::Format {
        path: path.to_path_buf(),
        msg,
    };
    let text = std::fs::read_to_string(path).map_err(|e| ReportError::io(path, e))?;
    match format {
        TrackFormat::GeoJson => {
            let gj: geojson::GeoJson = text
                .parse()
                .map_err(|e: geojson::Error| bad(e.to_string()))?;
            let geojson::GeoJson::FeatureCollection(fc) = gj else {
                return Err(bad("not a FeatureCollection".into()));
            };
            let mut lines = Vec::new();
            let mut statuses = Vec::new();
            for f in &fc.features {
                if let Some(s) = f.property("status").and_then(|v| v.as_str()) {
                    statuses.push(s.to_string());
                }
                match f.geometry.as_ref().map(|g| &g.value) {
                    Some(geojson::GeometryValue::LineString { coordinates }) => lines.push(
                        coordinates
                            .iter()
                            .map(|p| [p.as_slice()[0], p.as_slice()[1]])
                            .collect(),
                    ),
                    Some(geojson::GeometryValue::Point { coordinates }) => {
                        lines.push(vec![[coordinates.as_slice()[0], coordinates.as_slice()[1]]])
                    }
                    _ => return Err(bad("a feature that is not a LineString".into())),
                }
            }
            summarise(lines, statuses).map_err(|m| bad(m.to_string()))
        }
        TrackFormat::Kml => {
            let k: kml::Kml = text.parse().map_err(|e: kml::Error| bad(e.to_string()))?;
            let mut lines = Vec::new();
            let mut statuses = Vec::new();
            collect_kml(&k, &mut lines, &mut statuses);
            summarise(lines, statuses).map_err(|m| bad(m.to_string()))
        }
        TrackFormat::Gpx => {
            let g = gpx::read(text.as_bytes()).map_err(|e| bad(e.to_string()))?;
            let mut lines = Vec::new();
            let mut statuses = Vec::new();
            for t in &g.tracks {
                if let Some(ty) = &t.type_ {
                    statuses.push(ty.clone());
                }
                if t.type_.as_deref() != Some("solution") {
                    continue;
                }
                for s in &t.segments {
                    lines.push(
                        s.points
                            .iter()
                            .map(|w| [w.point().x(), w.point().y()])
                            .collect(),
                    );
                }
            }
            summarise(lines, statuses).map_err(|m| bad(m.to_string()))
        }
    }
}

fn collect_kml(k: &kml::Kml, lines: &mut Vec<Vec<[f64; 2]>>, statuses: &mut Vec<String>) {
    use kml::types::Geometry;
    use kml::Kml;
    match k {
        Kml::KmlDocument(d) => d
            .elements
            .iter()
            .for_each(|e| collect_kml(e, lines, statuses)),
        Kml::Document { elements, .. } => elements
            .iter()
            .for_each(|e| collect_kml(e, lines, statuses)),
        Kml::Folder(f) => f
            .elements
            .iter()
            .for_each(|e| collect_kml(e, lines, statuses)),
        Kml::Placemark(p) => {
            for c in &p.children {
                if c.name == "ExtendedData" {
                    for d in &c.children {
                        if d.attrs.get("name").map(String::as_str) == Some("status") {
                            if let Some(v) = d.children.first().and_then(|v| v.content.clone()) {
                                statuses.push(v.trim().to_string());
                            }
                        }
                    }
                }
            }
            match &p.geometry {
                Some(Geometry::LineString(l)) => {
                    lines.push(l.coords.iter().map(|c| [c.x, c.y]).collect())
                }
                Some(Geometry::Point(pt)) => lines.push(vec![[pt.coord.x, pt.coord.y]]),
                _ => {}
            }
        }
        _ => {}
    }
}
