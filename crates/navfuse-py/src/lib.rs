//! `navfuse._navfuse`: the native half of the `navfuse` Python package (issue 21). The Python
//! half (`python/navfuse/`) turns arrays, DataFrames and dicts into named float64 columns and
//! back; this half runs the CLI's own code on them with the GIL released:
//! - [`replay_tables`]: [`navfuse_replay::memory::replay`], the pipeline of `navfuse replay --imu
//!   --gnss`, writing the solution CSV to a temporary file that is read back into columns (the
//!   CSV is the one the CLI writes, so a Python solution is the CLI's, value for value);
//! - [`replay_log`]: `navfuse replay LOG`;
//! - [`read_log`]: the samples of a drone log;
//! - [`evaluate_files`]: `navfuse evaluate --json`.
//!
//! Errors are `navfuse.NavfuseError` with the CLI's message (the cause chain as `main` prints
//! it, without the `error: ` prefix).

use navfuse_core::units::DEG;
use navfuse_core::Window;
use navfuse_io::schema::{
    HEIGHT_M, LAT_DEG, LON_DEG, PITCH_DEG, ROLL_DEG, TIME_S, VEL_D_MPS, VEL_E_MPS, VEL_N_MPS,
    YAW_DEG,
};
use navfuse_replay::memory::{Column, Table};
use navfuse_replay::ReplayOptions;
use navfuse_replay::Summary;
use numpy::{PyArray1, PyReadonlyArray1};
use pyo3::create_exception;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use std::path::{Path, PathBuf};

create_exception!(
    _navfuse,
    NavfuseError,
    PyValueError,
    "An input, a config or a run that navfuse refuses, with the CLI's message."
);

/// The error and its causes as the CLI prints them (`outer: inner`, a cause the message
/// already ends with left out).
fn chain(e: &anyhow::Error) -> String {
    let mut out = String::new();
    for cause in e.chain() {
        let text = cause.to_string();
        if out.ends_with(&text) {
            continue;
        }
        if !out.is_empty() {
            out.push_str(": ");
        }
        out.push_str(&text);
    }
    out
}

fn py_err(e: impl Into<anyhow::Error>) -> PyErr {
    NavfuseError::new_err(chain(&e.into()))
}

/// One input column from the Python side: (name, a contiguous float64 array, the index of
/// the column's first value in it, values per row). A float64 column is itself (start 0,
/// stride 1); a field of packed float64 records is the records' buffer seen as float64
/// (start the field's position in a record, stride the values per record).
type InCol<'py> = (String, PyReadonlyArray1<'py, f64>, usize, usize);

/// The columns as a [`Table`] borrowing the arrays' memory: no copy. The arrays are read
/// while the GIL is released (as numpy's own functions do): another thread must not write
/// them during the call.
fn table<'a>(name: &str, cols: &'a [InCol<'_>]) -> PyResult<Table<'a>> {
    let columns = cols
        .iter()
        .map(|(n, values, start, stride)| {
            let values = values.as_slice().map_err(|_| {
                NavfuseError::new_err(format!(
                    "{name}: column {n} is not a contiguous, aligned array"
                ))
            })?;
            let column = Column::strided(values, *start, *stride).ok_or_else(|| {
                NavfuseError::new_err(format!(
                    "{name}: column {n}: {} values are not records of {stride} with the \
                     column at {start}",
                    values.len()
                ))
            })?;
            Ok((n.clone(), column))
        })
        .collect::<PyResult<_>>()?;
    Ok(Table {
        name: name.to_string(),
        columns,
    })
}

/// The config, from the Python side's `(kind, value)`: `("path", file)`, `("toml", text)`
/// or `("json", a dict as JSON)`, written out as TOML where a file is needed.
fn config_text(kind: &str, value: &str) -> anyhow::Result<(String, String)> {
    match kind {
        "path" => Ok((
            std::fs::read_to_string(value).map_err(|e| anyhow::anyhow!("{value}: {e}"))?,
            value.to_string(),
        )),
        "toml" => Ok((value.to_string(), "<config>".to_string())),
        "json" => {
            let v: serde_json::Value = serde_json::from_str(value)?;
            let text = toml::to_string(&v)
                .map_err(|e| anyhow::anyhow!("the config dict is not a TOML table: {e}"))?;
            Ok((text, "<config>".to_string()))
        }
        _ => anyhow::bail!("unknown config kind {kind}"),
    }
}

/// The options every replay takes, as the CLI's arguments (`out` the temporary solution).
#[allow(clippy::too_many_arguments)]
fn replay_args(
    out: PathBuf,
    smooth: bool,
    outages: Vec<(f64, f64)>,
    start: Option<f64>,
    end: Option<f64>,
    out_rate_hz: Option<f64>,
) -> anyhow::Result<ReplayOptions> {
    let gnss_outage = outages
        .into_iter()
        .map(|(s, d)| format!("{s}:{d}").parse::<Window>())
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| anyhow::anyhow!("gnss_outages: {e}"))?;
    Ok(ReplayOptions {
        smooth,
        gnss_outage,
        start,
        end,
        out_rate: out_rate_hz,
        ..ReplayOptions::quiet_to(out)
    })
}

/// A solution CSV read back as columns: `status` as text, the rest as floats (an empty cell,
/// a value that does not exist yet, as NaN).
struct Columns {
    names: Vec<String>,
    floats: Vec<Vec<f64>>,
    status: Vec<String>,
    status_col: Option<usize>,
}

fn read_solution(path: &Path) -> anyhow::Result<Columns> {
    use std::io::BufRead;
    // Line by line: the columns are the only copy of the solution held in memory.
    let mut lines = std::io::BufReader::new(std::fs::File::open(path)?).lines();
    let names: Vec<String> = lines
        .next()
        .transpose()?
        .unwrap_or_default()
        .split(',')
        .map(str::to_string)
        .collect();
    let status_col = names.iter().position(|n| n == "status");
    let mut floats = vec![Vec::new(); names.len()];
    let mut status = Vec::new();
    for (k, line) in lines.enumerate() {
        let line = line?;
        for (i, cell) in line.split(',').enumerate() {
            if Some(i) == status_col {
                status.push(cell.to_string());
            } else if let Some(col) = floats.get_mut(i) {
                col.push(if cell.is_empty() {
                    f64::NAN
                } else {
                    cell.parse().map_err(|_| {
                        anyhow::anyhow!("solution row {k}: {cell:?} is not a number")
                    })?
                });
            }
        }
    }
    Ok(Columns {
        names,
        floats,
        status,
        status_col,
    })
}

/// The solution's columns for the Python side: each float column handed over as a numpy
/// array that takes the vector as it is (no copy).
fn columns_dict<'py>(py: Python<'py>, c: Columns) -> PyResult<Bound<'py, PyList>> {
    let out = PyList::empty(py);
    let mut status = Some(c.status);
    for (i, (name, values)) in c.names.iter().zip(c.floats).enumerate() {
        if Some(i) == c.status_col {
            out.append((name, PyList::new(py, status.take().unwrap_or_default())?))?;
        } else {
            out.append((name, PyArray1::from_vec(py, values)))?;
        }
    }
    Ok(out)
}

macro_rules! stats_dict {
    ($py:expr, $s:expr, $($f:ident),+ $(,)?) => {{
        let d = PyDict::new($py);
        $( d.set_item(stringify!($f), $s.$f)?; )+
        d
    }};
}

fn summary_dict<'py>(py: Python<'py>, s: &Summary) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let st = &s.stats;
    let stats = stats_dict!(
        py,
        st,
        imu_samples,
        imu_nonfinite,
        imu_duplicates,
        imu_backwards,
        imu_gaps,
        imu_saturated,
        gnss_epochs,
        gnss_pos_used,
        gnss_pos_rejected,
        gnss_vel_used,
        gnss_vel_rejected,
        gnss_bad,
        gnss_quality,
        gnss_stale,
        gnss_resets,
        zupt_used,
        zupt_rejected,
        zaru_used,
        zaru_rejected,
        numerical_rejections,
        covariance_resets,
        mag_used,
        mag_rejected,
        nhc_used,
        nhc_rejected,
        odo_used,
        odo_rejected,
        baro_used,
        baro_rejected,
    );
    d.set_item("stats", stats)?;
    d.set_item("rows", s.rows)?;
    d.set_item("imu_read", s.imu_read)?;
    d.set_item("gnss_in_file", s.gnss_in_file)?;
    d.set_item("gnss_excluded", s.gnss_excluded)?;
    d.set_item("states", s.states)?;
    d.set_item("segments", s.segments.len())?;
    d.set_item("t_first", s.t_first)?;
    d.set_item("t_last", s.t_last)?;
    d.set_item("wall_s", s.wall_s)?;
    d.set_item("aligned", s.alignment.is_some())?;
    d.set_item("realignments", s.realignments.len())?;
    d.set_item("notes", PyList::new(py, &s.notes)?)?;
    d.set_item("warnings", PyList::new(py, s.trouble())?)?;
    let mut text = Vec::new();
    s.print(&mut text)?;
    d.set_item("text", String::from_utf8_lossy(&text).into_owned())?;
    Ok(d)
}

/// Replay IMU, GNSS (and wheel-speed) columns; returns (solution columns, summary).
#[pyfunction]
#[pyo3(signature = (imu, gnss, odo, config_kind, config, smooth, gnss_outages, start, end, out_rate_hz))]
#[allow(clippy::too_many_arguments)]
fn replay_tables<'py>(
    py: Python<'py>,
    imu: Vec<InCol<'py>>,
    gnss: Vec<InCol<'py>>,
    odo: Option<Vec<InCol<'py>>>,
    config_kind: &str,
    config: &str,
    smooth: bool,
    gnss_outages: Vec<(f64, f64)>,
    start: Option<f64>,
    end: Option<f64>,
    out_rate_hz: Option<f64>,
) -> PyResult<(Bound<'py, PyList>, Bound<'py, PyDict>)> {
    let imu = table("imu", &imu)?;
    let gnss = table("gnss", &gnss)?;
    let odo = odo.as_deref().map(|o| table("odo", o)).transpose()?;
    let (kind, value) = (config_kind.to_string(), config.to_string());
    let run = move || -> anyhow::Result<(Columns, Summary)> {
        let (text, name) = config_text(&kind, &value)?;
        let plan = navfuse_config::parse(&text, &name)?;
        let dir = tempfile::tempdir()?;
        let out = dir.path().join("solution.csv");
        let args = replay_args(out.clone(), smooth, gnss_outages, start, end, out_rate_hz)?;
        let summary = navfuse_replay::memory::replay(plan, &imu, &gnss, odo.as_ref(), &args)?;
        Ok((read_solution(&out)?, summary))
    };
    let (cols, summary) = py.detach(run).map_err(py_err)?;
    Ok((columns_dict(py, cols)?, summary_dict(py, &summary)?))
}

/// `navfuse replay LOG`: (solution columns, summary).
#[pyfunction]
#[pyo3(signature = (path, config_kind, config, smooth, gnss_outages, start, end, out_rate_hz, imu_instance))]
#[allow(clippy::too_many_arguments)]
fn replay_log<'py>(
    py: Python<'py>,
    path: PathBuf,
    config_kind: Option<String>,
    config: Option<String>,
    smooth: bool,
    gnss_outages: Vec<(f64, f64)>,
    start: Option<f64>,
    end: Option<f64>,
    out_rate_hz: Option<f64>,
    imu_instance: Option<u32>,
) -> PyResult<(Bound<'py, PyList>, Bound<'py, PyDict>)> {
    let run = move || -> anyhow::Result<(Columns, Summary)> {
        let dir = tempfile::tempdir()?;
        let out = dir.path().join("solution.csv");
        let config = match (config_kind.as_deref(), config) {
            (Some("path"), Some(p)) => Some(PathBuf::from(p)),
            (Some(kind), Some(v)) => {
                let (text, _) = config_text(kind, &v)?;
                let p = dir.path().join("config.toml");
                std::fs::write(&p, text)?;
                Some(p)
            }
            _ => None,
        };
        let args = ReplayOptions {
            logs: vec![path],
            config,
            imu_instance,
            ..replay_args(out.clone(), smooth, gnss_outages, start, end, out_rate_hz)?
        };
        let summary = navfuse_replay::replay(&args)?;
        Ok((read_solution(&out)?, summary))
    };
    let (cols, summary) = py.detach(run).map_err(py_err)?;
    Ok((columns_dict(py, cols)?, summary_dict(py, &summary)?))
}

fn float_cols<'py, const N: usize>(
    py: Python<'py>,
    cols: [(&str, Vec<f64>); N],
) -> PyResult<Bound<'py, PyList>> {
    let out = PyList::empty(py);
    for (name, v) in cols {
        out.append((name, PyArray1::from_vec(py, v)))?;
    }
    Ok(out)
}

/// The samples of a drone log: every IMU instance (rates from the increments), the GNSS
/// fixes and the onboard estimate, each as columns in the CSV vocabulary.
#[pyfunction]
fn read_log<'py>(py: Python<'py>, path: PathBuf) -> PyResult<Bound<'py, PyDict>> {
    let data = py
        .detach(|| navfuse_replay::log::read(&path))
        .map_err(py_err)?;
    let d = PyDict::new(py);
    d.set_item("format", data.format.to_string())?;
    let imus = PyList::empty(py);
    for inst in &data.imu {
        let s = &inst.samples;
        // Increments over dt -> mean rates (NaN where a sample has no interval).
        let rate = |f: fn(&navfuse_core::ImuSample) -> f64| -> Vec<f64> {
            s.iter()
                .map(|x| {
                    if x.dt_s > 0.0 {
                        f(x) / x.dt_s
                    } else {
                        f64::NAN
                    }
                })
                .collect()
        };
        let cols = [
            ("time_s", s.iter().map(|x| x.t_s).collect()),
            ("dt_s", s.iter().map(|x| x.dt_s).collect()),
            ("gyro_x", rate(|x| x.dtheta_b.x)),
            ("gyro_y", rate(|x| x.dtheta_b.y)),
            ("gyro_z", rate(|x| x.dtheta_b.z)),
            ("accel_x", rate(|x| x.dvel_b.x)),
            ("accel_y", rate(|x| x.dvel_b.y)),
            ("accel_z", rate(|x| x.dvel_b.z)),
        ];
        let i = PyDict::new(py);
        i.set_item("id", inst.id)?;
        i.set_item("name", &inst.name)?;
        i.set_item("rate_hz", inst.nominal_rate_hz)?;
        i.set_item("columns", float_cols(py, cols)?)?;
        imus.append(i)?;
    }
    d.set_item("imu", imus)?;
    let g = &data.gnss;
    let opt = |v: Option<f64>| v.unwrap_or(f64::NAN);
    let vel = |v: Option<nalgebra::Vector3<f64>>, i: usize| v.map_or(f64::NAN, |v| v[i]);
    let small = |v: Option<u8>| v.map_or(f64::NAN, f64::from);
    // The GNSS and onboard-estimate tables use the solution's column names (the schema's), so
    // a log's estimate and navfuse's solution line up column for column.
    let height = match data.gnss_height_ref {
        navfuse_logs::HeightRef::Msl => "alt_m",
        navfuse_logs::HeightRef::Ellipsoid => HEIGHT_M.name,
    };
    let gnss = [
        (TIME_S.name, g.iter().map(|x| x.t_s).collect()),
        (LAT_DEG.name, g.iter().map(|x| x.lat_rad / DEG).collect()),
        (LON_DEG.name, g.iter().map(|x| x.lon_rad / DEG).collect()),
        (height, g.iter().map(|x| x.height_m).collect()),
        (
            VEL_N_MPS.name,
            g.iter().map(|x| vel(x.vel_n_mps, 0)).collect(),
        ),
        (
            VEL_E_MPS.name,
            g.iter().map(|x| vel(x.vel_n_mps, 1)).collect(),
        ),
        (
            VEL_D_MPS.name,
            g.iter().map(|x| vel(x.vel_n_mps, 2)).collect(),
        ),
        (
            "fix_type",
            g.iter().map(|x| small(x.fix.fix_type)).collect(),
        ),
        (
            "num_sats",
            g.iter().map(|x| small(x.fix.num_sats)).collect(),
        ),
        ("hdop", g.iter().map(|x| opt(x.fix.hdop)).collect()),
    ];
    d.set_item("gnss", float_cols(py, gnss)?)?;
    let o = &data.onboard;
    let oh = match data.onboard_height_ref {
        navfuse_logs::HeightRef::Msl => "alt_m",
        navfuse_logs::HeightRef::Ellipsoid => HEIGHT_M.name,
    };
    let onboard = [
        (TIME_S.name, o.iter().map(|x| x.t_s).collect()),
        (LAT_DEG.name, o.iter().map(|x| x.lat_rad / DEG).collect()),
        (LON_DEG.name, o.iter().map(|x| x.lon_rad / DEG).collect()),
        (oh, o.iter().map(|x| x.height_m).collect()),
        (
            VEL_N_MPS.name,
            o.iter().map(|x| vel(x.vel_n_mps, 0)).collect(),
        ),
        (
            VEL_E_MPS.name,
            o.iter().map(|x| vel(x.vel_n_mps, 1)).collect(),
        ),
        (
            VEL_D_MPS.name,
            o.iter().map(|x| vel(x.vel_n_mps, 2)).collect(),
        ),
        (
            ROLL_DEG.name,
            o.iter().map(|x| opt(x.roll_rad) / DEG).collect(),
        ),
        (
            PITCH_DEG.name,
            o.iter().map(|x| opt(x.pitch_rad) / DEG).collect(),
        ),
        (
            YAW_DEG.name,
            o.iter().map(|x| opt(x.yaw_rad) / DEG).collect(),
        ),
    ];
    d.set_item("onboard", float_cols(py, onboard)?)?;
    d.set_item("vehicle", data.vehicle.clone())?;
    d.set_item("firmware", data.firmware.clone())?;
    Ok(d)
}

/// `navfuse evaluate --json` of a solution CSV against a reference file: the score as JSON.
#[pyfunction]
#[pyo3(signature = (solution, reference, config=None))]
fn evaluate_files(
    py: Python<'_>,
    solution: PathBuf,
    reference: PathBuf,
    config: Option<PathBuf>,
) -> PyResult<String> {
    py.detach(|| -> anyhow::Result<String> {
        use navfuse_report::score;
        let e = score::evaluate(&score::EvaluateOptions {
            solution,
            reference,
            reference_format: None,
            start_s: None,
            end_s: None,
            gnss_outage: Vec::new(),
            gate_probability: score::gate_probability(config.as_deref())?,
            innovations: None,
        })?;
        let score = e.score;
        Ok(serde_json::to_string(&score)?)
    })
    .map_err(py_err)
}

/// The streaming replay: `push_imu`/`push_gnss` from the caller's loop, `finish` for the
/// solution (see [`navfuse_replay::memory::Stream`]).
#[pyclass(module = "navfuse._navfuse")]
struct Stream {
    inner: Option<navfuse_replay::memory::Stream>,
    dir: Option<tempfile::TempDir>,
}

impl Stream {
    fn inner(&mut self) -> PyResult<&mut navfuse_replay::memory::Stream> {
        self.inner
            .as_mut()
            .ok_or_else(|| NavfuseError::new_err("the navigator is finished: make a new one"))
    }
}

fn vec3(name: &str, v: Vec<f64>) -> PyResult<nalgebra::Vector3<f64>> {
    match v.as_slice() {
        [a, b, c] => Ok(nalgebra::Vector3::new(*a, *b, *c)),
        _ => Err(NavfuseError::new_err(format!(
            "{name}: expected 3 values, got {}",
            v.len()
        ))),
    }
}

#[pymethods]
impl Stream {
    #[new]
    #[pyo3(signature = (config_kind, config, smooth, gnss_outages, start, end, out_rate_hz))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        config_kind: &str,
        config: &str,
        smooth: bool,
        gnss_outages: Vec<(f64, f64)>,
        start: Option<f64>,
        end: Option<f64>,
        out_rate_hz: Option<f64>,
    ) -> PyResult<Self> {
        let run = || -> anyhow::Result<Self> {
            let (text, name) = config_text(config_kind, config)?;
            let plan = navfuse_config::parse(&text, &name)?;
            let dir = tempfile::tempdir()?;
            let out = dir.path().join("solution.csv");
            let args = replay_args(out, smooth, gnss_outages, start, end, out_rate_hz)?;
            Ok(Stream {
                inner: Some(navfuse_replay::memory::Stream::start(plan, &args)?),
                dir: Some(dir),
            })
        };
        run().map_err(py_err)
    }

    /// One IMU row: time (s), gyro (rad/s, 3 values), accel (m/s^2, 3 values).
    fn push_imu(
        &mut self,
        py: Python<'_>,
        t_s: f64,
        gyro: Vec<f64>,
        accel: Vec<f64>,
    ) -> PyResult<()> {
        let (w, f) = (vec3("gyro", gyro)?, vec3("accel", accel)?);
        let s = self.inner()?;
        // A full queue waits for the pipeline thread: without the GIL.
        py.detach(|| s.push_imu(t_s, w, f)).map_err(py_err)
    }

    /// One GNSS epoch (degrees, metres; the optional values None), with the dual-antenna
    /// heading of `gnss.csv` (`heading_deg`, `heading_std_deg`) when it has one.
    #[pyo3(signature = (t_s, lat_deg, lon_deg, height_m, vel_n_mps=None, pos_std_m=None, vel_std_mps=None, fix_type=None, num_sats=None, hdop=None, heading_deg=None, heading_std_deg=None))]
    #[allow(clippy::too_many_arguments)]
    fn push_gnss(
        &mut self,
        py: Python<'_>,
        t_s: f64,
        lat_deg: f64,
        lon_deg: f64,
        height_m: f64,
        vel_n_mps: Option<Vec<f64>>,
        pos_std_m: Option<Vec<f64>>,
        vel_std_mps: Option<Vec<f64>>,
        fix_type: Option<u8>,
        num_sats: Option<u8>,
        hdop: Option<f64>,
        heading_deg: Option<f64>,
        heading_std_deg: Option<f64>,
    ) -> PyResult<()> {
        // The CSV reader's rule for the heading columns, so both inputs agree.
        let heading = navfuse_io::csvfmt::heading(
            heading_deg.map(|h| h * DEG),
            heading_std_deg.map(|s| s * DEG),
        )
        .map_err(|e| NavfuseError::new_err(format!("push_gnss: {e}")))?;
        let g = navfuse_core::GnssSample {
            t_s,
            lat_rad: lat_deg * DEG,
            lon_rad: lon_deg * DEG,
            height_m,
            vel_n_mps: vel_n_mps.map(|v| vec3("vel_n_mps", v)).transpose()?,
            pos_std_m: pos_std_m.map(|v| vec3("pos_std_m", v)).transpose()?,
            vel_std_mps: vel_std_mps.map(|v| vec3("vel_std_mps", v)).transpose()?,
            vel_axes: navfuse_core::VelAxes::Ned,
            fix: navfuse_core::GnssFix {
                fix_type,
                num_sats,
                hdop,
            },
            heading,
        };
        let s = self.inner()?;
        py.detach(|| s.push_gnss(g)).map_err(py_err)
    }

    /// End the input: (solution columns, summary).
    fn finish<'py>(
        &mut self,
        py: Python<'py>,
    ) -> PyResult<(Bound<'py, PyList>, Bound<'py, PyDict>)> {
        let s = self
            .inner
            .take()
            .ok_or_else(|| NavfuseError::new_err("the navigator is finished: make a new one"))?;
        let dir = self.dir.take();
        let run = move || -> anyhow::Result<(Columns, Summary)> {
            let summary = s.finish()?;
            let dir = dir.ok_or_else(|| anyhow::anyhow!("no output directory"))?;
            Ok((read_solution(&dir.path().join("solution.csv"))?, summary))
        };
        let (cols, summary) = py.detach(run).map_err(py_err)?;
        Ok((columns_dict(py, cols)?, summary_dict(py, &summary)?))
    }
}

/// One log of a fleet: the batch replay of one log (`navfuse replay LOG --out-dir DIR`'s
/// work for that log), its solution written to `solution` (Parquet when the name ends in
/// `.parquet`, as the fleet's do): its row of the batch table as a dict (`error` set, the
/// rest None, when the log failed). The GIL is released for the whole replay and write.
#[pyfunction]
#[pyo3(signature = (path, solution, config=None, out_rate_hz=None))]
fn batch_row<'py>(
    py: Python<'py>,
    path: PathBuf,
    solution: PathBuf,
    config: Option<PathBuf>,
    out_rate_hz: Option<f64>,
) -> PyResult<Bound<'py, PyDict>> {
    let log = path.display().to_string();
    let row = py.detach(|| {
        let args = ReplayOptions {
            config,
            out_rate: out_rate_hz,
            ..ReplayOptions::default()
        };
        let row = navfuse_replay::batch::replay_one(&path, solution, "solution", &args);
        navfuse_replay::batch::summary_row(&row)
    });
    // The batch table's row (`navfuse replay LOG... --out-dir`'s summary.parquet), column
    // for column; `solution` is the fleet's own (its Parquet file).
    let d = PyDict::new(py);
    d.set_item("log", &log)?;
    let none = py.None();
    match &row.result {
        Ok(f) => {
            d.set_item("duration_s", f.duration_s)?;
            d.set_item("imu_samples", f.imu_samples)?;
            d.set_item("gnss_used", f.gnss_used)?;
            d.set_item("gnss_rejected", f.gnss_rejected)?;
            d.set_item("gnss_resets", f.gnss_resets)?;
            d.set_item("covariance_resets", f.covariance_resets)?;
            d.set_item("vs_onboard_m", f.vs_onboard_m)?;
            d.set_item("warnings", f.warnings_text())?;
            d.set_item("error", &none)?;
        }
        Err(e) => {
            for k in &navfuse_io::batch_table::COLUMNS[1..8] {
                d.set_item(k, &none)?;
            }
            d.set_item("warnings", "")?;
            d.set_item("error", e)?;
        }
    }
    Ok(d)
}

#[pymodule]
fn _navfuse(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("NavfuseError", m.py().get_type::<NavfuseError>())?;
    m.add_function(wrap_pyfunction!(replay_tables, m)?)?;
    m.add_function(wrap_pyfunction!(replay_log, m)?)?;
    m.add_function(wrap_pyfunction!(read_log, m)?)?;
    m.add_function(wrap_pyfunction!(evaluate_files, m)?)?;
    m.add_class::<Stream>()?;
    m.add_function(wrap_pyfunction!(batch_row, m)?)?;
    // The summary table's columns, from the one list the Rust batch writes.
    m.add("BATCH_COLUMNS", navfuse_io::batch_table::COLUMNS.to_vec())?;
    Ok(())
}
