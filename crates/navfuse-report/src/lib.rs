//! navfuse offline reports.
//!
//! * [`table`]: the solution CSV read back with every documented column (status, test ratios,
//!   bias sigmas included);
//! * [`compare`]: per-epoch errors against a reference trajectory;
//! * [`command`]: the work of `navfuse report` and `navfuse track` (inputs read, scored,
//!   drawn and written);
//! * [`score`]: RMS and maximum errors against a reference (the one scorer of `navfuse
//!   evaluate`, `navfuse compare` and the report's summary), reading the reference;
//! * [`consistency`]: NIS per aiding source and NEES against a reference, against chi-square
//!   bounds, with a verdict in plain words;
//! * [`decimate`]: thinning 100 k+ row series for plotting while keeping every extreme;
//! * [`plot`]: figures as data, drawn to SVG by plotters (text left to the SVG viewer, so no
//!   font files are needed);
//! * [`report`] and [`html`]: the solution report (track, position / velocity / attitude with
//!   +-3 sigma bands, bias estimates, innovation test ratios) and one self-contained HTML page;
//! * [`track`]: map tracks in GeoJSON, KML and GPX, written (and read back) with the
//!   geojson, kml and gpx crates;
//! * [`verify`]: well-formedness checks of written SVG and HTML;
//! * [`allan`]: overlapping Allan deviation of IMU recordings, noise coefficients and the
//!   `[imu]` config keys they give.
//!
//! Conventions are navfuse-core's (NED, body FRD, SI inside); file units appear only in the
//! names of the solution columns and of the labels.

pub mod allan;
pub mod command;
pub mod compare;
pub mod consistency;
pub mod decimate;
mod error;
pub mod html;
pub mod plot;
pub mod report;
pub mod score;
pub mod table;
pub mod track;
pub mod verify;

pub use error::ReportError;
pub use report::{Report, ReportInput, SummaryRow};
pub use table::{SolutionTable, Status};
