//! The file as written -> the [`Plan`] in SI: one function per section, each checking its
//! keys through a [`Section`], which names them `section.key` at their own line (from the
//! parser's spans).

use crate::error::{ConfigError, Spans};
use crate::*;

/// Validation of one file.
struct Validator<'a> {
    path: &'a str,
    spans: Spans,
}

/// The keys of one section (`""` for top-level keys): every message names `section.key`
/// and the line where this section sets it.
#[derive(Clone, Copy)]
struct Section<'a> {
    v: &'a Validator<'a>,
    name: &'static str,
}

/// Config text parsed into `file` -> the plan; `path` names the file in messages.
pub(crate) fn plan(file: &ConfigFile, text: &str, path: &str) -> Result<Plan, ConfigError> {
    Validator {
        path,
        spans: Spans::parse(text),
    }
    .plan(file)
}

impl<'a> Section<'a> {
    fn qualified(&self, key: &str) -> String {
        match self.name {
            "" => key.to_string(),
            s => format!("{s}.{key}"),
        }
    }

    /// `key` = `value` is not accepted, because `msg`.
    fn invalid(&self, key: &str, value: impl std::fmt::Debug, msg: &str) -> ConfigError {
        let key = self.qualified(key);
        ConfigError::Invalid {
            path: self.v.path.to_string(),
            at: self.v.spans.at(&key),
            key,
            value: Some(format!("{value:?}")),
            msg: msg.to_string(),
        }
    }

    /// A rule about `key` (which the file may leave out), said in `msg`.
    fn rule(&self, key: &str, msg: String) -> ConfigError {
        ConfigError::rule(self.qualified(key), msg).in_file(self.v.path, Some(&self.v.spans))
    }

    /// A finite value inside `[lo, hi]`.
    fn range(&self, key: &str, v: f64, lo: f64, hi: f64) -> Result<f64, ConfigError> {
        if v.is_finite() && v >= lo && v <= hi {
            Ok(v)
        } else {
            Err(self.invalid(key, v, &format!("accepted range is [{lo}, {hi}]")))
        }
    }

    /// A finite value inside `(0, hi]`.
    fn positive(&self, key: &str, v: f64, hi: f64) -> Result<f64, ConfigError> {
        if v.is_finite() && v > 0.0 && v <= hi {
            Ok(v)
        } else {
            Err(self.invalid(key, v, &format!("accepted range is (0, {hi}]")))
        }
    }

    /// Three finite values inside `[lo, hi]`.
    fn vec3(&self, key: &str, v: [f64; 3], lo: f64, hi: f64) -> Result<Vector3<f64>, ConfigError> {
        for x in v {
            if !(x.is_finite() && x >= lo && x <= hi) {
                return Err(self.invalid(key, v, &format!("each element must be in [{lo}, {hi}]")));
            }
        }
        Ok(Vector3::from(v))
    }

    /// A ZYX Euler rotation in degrees.
    fn rotation(&self, key: &str, v: [f64; 3]) -> Result<UnitQuaternion<f64>, ConfigError> {
        let v = self.vec3(key, v, -360.0, 360.0)?;
        Ok(quat_from_euler(v.x * DEG, v.y * DEG, v.z * DEG))
    }

    /// A source's gate probability: inside (0, 1), else the GNSS gate's.
    fn gate_probability(&self, v: Option<f64>, gnss: f64) -> Result<f64, ConfigError> {
        match v {
            None => Ok(gnss),
            Some(p) if p.is_finite() && p > 0.0 && p < 1.0 => Ok(p),
            Some(p) => Err(self.invalid("gate_probability", p, "accepted range is (0, 1)")),
        }
    }

    /// A drift model from its std, optional correlation time and optional random-walk density.
    #[allow(clippy::too_many_arguments)]
    fn drift(
        &self,
        std_key: &str,
        std: f64,
        tau_key: &str,
        tau: Option<f64>,
        rw_key: &str,
        rw: Option<f64>,
        rw_scale: f64,
    ) -> Result<Drift, ConfigError> {
        match (tau, rw) {
            (Some(_), Some(v)) => Err(self.invalid(rw_key, v, &format!("give either `{tau_key}` (Gauss-Markov) or `{rw_key}` (random walk), not both"))),
            (Some(t), None) => Ok(Drift::GaussMarkov { std, tau_s: self.positive(tau_key, t, 1e9)? }),
            (None, Some(v)) => Ok(Drift::RandomWalk { density: self.range(rw_key, v, 0.0, 1e6)? * rw_scale, std }),
            (None, None) => Err(self.rule(std_key, format!("[{}] `{std_key}` needs `{tau_key}` (Gauss-Markov correlation time, s) or `{rw_key}` (random walk)", self.name))),
        }
    }

    /// A scale-factor state from its std (ppm) and correlation time (default: constant).
    fn scale(
        &self,
        std_key: &str,
        std: Option<f64>,
        tau_key: &str,
        tau: Option<f64>,
    ) -> Result<Option<Drift>, ConfigError> {
        let Some(s) = std else { return Ok(None) };
        let s = self.range(std_key, s, 0.0, 1e5)? * PPM;
        let tau = self.positive(tau_key, tau.unwrap_or(defaults::SCALE_CORR_TIME_S), 1e12)?;
        Ok(Some(Drift::GaussMarkov { std: s, tau_s: tau }))
    }
}

/// What `[imu]` gives beyond the noise model.
struct ImuPart {
    noise: ImuNoise,
    rate_hz: Option<f64>,
    mounting: Option<UnitQuaternion<f64>>,
    calibration: Option<ImuCalibration>,
    gyro_range_radps: Option<f64>,
    accel_range_mps2: Option<f64>,
}

/// What `[gnss]` gives: the aiding, the fix quality limits and the reset time.
struct GnssPart {
    gnss: GnssParams,
    quality: QualityParams,
    reset_after_s: Option<f64>,
}

impl<'a> Validator<'a> {
    fn section(&'a self, name: &'static str) -> Section<'a> {
        Section { v: self, name }
    }

    fn plan(&self, f: &ConfigFile) -> Result<Plan, ConfigError> {
        let imu = self.imu(&f.imu)?;
        let initial = f.initial.as_ref().map(|s| self.initial(s)).transpose()?;
        let GnssPart {
            mut gnss,
            quality,
            reset_after_s,
        } = self.gnss(&f.gnss)?;
        let gate = gnss.gate_probability;
        let mut faults = FaultParams {
            gyro_range_radps: imu.gyro_range_radps,
            accel_range_mps2: imu.accel_range_mps2,
            ..FaultParams::default()
        };
        if let Some(v) = reset_after_s {
            faults.reset_after_s = v;
        }
        let zupt = self.zupt(&f.zupt, gate)?;
        let align = self.align(&f.align)?;
        let nhc = self.nhc(&f.nhc, gate)?;
        let heading = self.heading(&f.gnss.heading, gate)?;
        let mag = self.mag(&f.mag, gate)?;
        let odo = self.odometer(&f.odometer, gate)?;
        let mut cal = self.calibration(&f.calibration)?;
        let baro = self.baro(&f.baro, gate)?;
        if baro.enabled {
            // As the height reference the offset cannot be observed: hold it.
            cal.baro_offset_rw = Some(if baro.height_reference {
                0.0
            } else {
                baro.offset_rw_mps
            });
            gnss.use_height = !baro.height_reference;
        }
        Ok(Plan {
            nav: NavigatorParams {
                odo,
                baro,
                cal,
                nhc,
                mag,
                imu: imu.noise,
                gnss,
                heading,
                zupt,
                quality,
                faults,
                record_innovations: false,
            },
            align,
            mounting: imu.mounting,
            imu_calibration: imu.calibration,
            initial,
            imu_rate_hz: imu.rate_hz,
        })
    }

    /// `[imu]`: the noise model, the rate, the mounting, the sensor ranges and
    /// `[imu.calibration]`.
    fn imu(&self, i: &ImuSection) -> Result<ImuPart, ConfigError> {
        let s = self.section("imu");
        let noise = self.imu_noise(i)?;
        let rate_hz = i
            .rate_hz
            .map(|r| s.positive("rate_hz", r, 100_000.0))
            .transpose()?;
        let mounting = i
            .mounting_rpy_deg
            .map(|v| s.rotation("mounting_rpy_deg", v))
            .transpose()?;
        let calibration = i
            .calibration
            .as_ref()
            .map(|c| self.imu_calibration(c))
            .transpose()?;
        let gyro_range_radps = i
            .gyro_range_dps
            .map(|v| s.positive("gyro_range_dps", v, 1e5))
            .transpose()?
            .map(|v| v * DEG);
        let accel_range_mps2 = i
            .accel_range_mps2
            .map(|v| s.positive("accel_range_mps2", v, 1e5))
            .transpose()?;
        Ok(ImuPart {
            noise,
            rate_hz,
            mounting,
            calibration,
            gyro_range_radps,
            accel_range_mps2,
        })
    }

    /// `[imu]`'s noise: white noise, bias drifts, turn-on bias stds and scale factors.
    fn imu_noise(&self, i: &ImuSection) -> Result<ImuNoise, ConfigError> {
        let s = self.section("imu");
        let arw = s.range(
            "gyro_arw_deg_per_sqrt_h",
            i.gyro_arw_deg_per_sqrt_h,
            0.0,
            100.0,
        )?;
        let vrw = s.range(
            "accel_vrw_mps_per_sqrt_h",
            i.accel_vrw_mps_per_sqrt_h,
            0.0,
            100.0,
        )?;
        let bg_std = s.range("gyro_bias_std_dph", i.gyro_bias_std_dph, 0.0, 1e5)? * DEG_PER_H;
        let gyro_bias = s.drift(
            "gyro_bias_std_dph",
            bg_std,
            "gyro_bias_corr_time_s",
            i.gyro_bias_corr_time_s,
            "gyro_bias_rw_dph_per_sqrt_h",
            i.gyro_bias_rw_dph_per_sqrt_h,
            DEG_PER_H / 60.0,
        )?;
        let ba_std = match (i.accel_bias_std_mgal, i.accel_bias_std_mps2) {
            (Some(m), None) => s.range("accel_bias_std_mgal", m, 0.0, 1e6)? * MGAL,
            (None, Some(v)) => s.range("accel_bias_std_mps2", v, 0.0, 10.0)?,
            (Some(m), Some(_)) => {
                return Err(s.invalid(
                    "accel_bias_std_mgal",
                    m,
                    "give either `accel_bias_std_mgal` or `accel_bias_std_mps2`, not both",
                ))
            }
            (None, None) => {
                return Err(s.rule(
                    "accel_bias_std_mps2",
                    "[imu] needs `accel_bias_std_mgal` or `accel_bias_std_mps2`".into(),
                ))
            }
        };
        let accel_bias = s.drift(
            "accel_bias_std_mps2",
            ba_std,
            "accel_bias_corr_time_s",
            i.accel_bias_corr_time_s,
            "accel_bias_rw_mps2_per_sqrt_h",
            i.accel_bias_rw_mps2_per_sqrt_h,
            1.0 / 60.0,
        )?;
        let gyro_scale = s.scale(
            "gyro_scale_std_ppm",
            i.gyro_scale_std_ppm,
            "gyro_scale_corr_time_s",
            i.gyro_scale_corr_time_s,
        )?;
        let accel_scale = s.scale(
            "accel_scale_std_ppm",
            i.accel_scale_std_ppm,
            "accel_scale_corr_time_s",
            i.accel_scale_corr_time_s,
        )?;
        // The 21-state filter carries both scale blocks; one given alone gets a zero-std twin.
        let none = || {
            Some(Drift::GaussMarkov {
                std: 0.0,
                tau_s: defaults::SCALE_CORR_TIME_S,
            })
        };
        let (gyro_scale, accel_scale) = match (gyro_scale, accel_scale) {
            (Some(g), None) => (Some(g), none()),
            (None, Some(a)) => (none(), Some(a)),
            other => other,
        };
        let gyro_bias_initial_std = i
            .gyro_bias_initial_std_dph
            .map(|v| s.range("gyro_bias_initial_std_dph", v, 0.0, 1e5))
            .transpose()?
            .map(|v| v * DEG_PER_H);
        let accel_bias_initial_std = i
            .accel_bias_initial_std_mps2
            .map(|v| s.range("accel_bias_initial_std_mps2", v, 0.0, 10.0))
            .transpose()?;
        Ok(ImuNoise {
            gyro_arw: arw * DEG_PER_SQRT_H,
            accel_vrw: vrw * MPS_PER_SQRT_H,
            gyro_bias,
            accel_bias,
            gyro_bias_initial_std,
            accel_bias_initial_std,
            gyro_scale,
            accel_scale,
        })
    }

    /// `[gnss]` (without `[gnss.heading]`): the aiding, fix quality and reset.
    fn gnss(&self, g: &GnssSection) -> Result<GnssPart, ConfigError> {
        let s = self.section("gnss");
        let mut gnss = GnssParams::default();
        if let Some(l) = g.lever_arm_m {
            gnss.lever_arm_b = s.vec3("lever_arm_m", l, -100.0, 100.0)?;
        }
        if let Some(v) = g.pos_std_m {
            gnss.pos_std_m = s.vec3("pos_std_m", v, 1e-4, 1e4)?;
        }
        if let Some(v) = g.vel_std_mps {
            gnss.vel_std_mps = s.vec3("vel_std_mps", v, 1e-4, 1e3)?;
        }
        if let Some(u) = g.use_velocity {
            gnss.use_velocity = u;
        }
        if let Some(p) = g.gate_probability {
            if !(p > 0.5 && p < 1.0) {
                return Err(s.invalid("gate_probability", p, "accepted range is (0.5, 1)"));
            }
            gnss.gate_probability = p;
        }
        if let Some(d) = g.delay_s {
            gnss.delay_s = s.range("delay_s", d, 0.0, 2.0)?;
        }
        let mut quality = QualityParams::default();
        if let Some(v) = g.min_fix_type {
            quality.min_fix_type = v;
        }
        if let Some(v) = g.min_sats {
            quality.min_sats = v;
        }
        if let Some(v) = g.max_hdop {
            quality.max_hdop = s.positive("max_hdop", v, 100.0)?;
        }
        if let Some(v) = g.max_pos_std_m {
            quality.max_pos_std_m = s.positive("max_pos_std_m", v, 1e6)?;
        }
        let reset_after_s = g
            .reset_after_s
            .map(|v| s.positive("reset_after_s", v, 1e6))
            .transpose()?;
        Ok(GnssPart {
            gnss,
            quality,
            reset_after_s,
        })
    }

    /// `[zupt]`: the still detector and the zero-velocity and zero-rate updates.
    fn zupt(&self, z: &ZuptSection, gnss_gate: f64) -> Result<ZuptParams, ConfigError> {
        let s = self.section("zupt");
        let mut zupt = ZuptParams::default();
        if let Some(v) = z.enabled {
            zupt.enabled = v;
        }
        if let Some(v) = z.window_s {
            zupt.window_s = s.positive("window_s", v, 60.0)?;
        }
        if let Some(v) = z.accel_std_mps2 {
            zupt.accel_std_mps2 = s.positive("accel_std_mps2", v, 10.0)?;
        }
        if let Some(v) = z.gyro_rate_dps {
            zupt.gyro_rate_radps = s.positive("gyro_rate_dps", v, 100.0)? * DEG;
        }
        if let Some(v) = z.max_speed_mps {
            zupt.max_speed_mps = s.positive("max_speed_mps", v, 10.0)?;
        }
        if let Some(v) = z.vel_std_mps {
            zupt.vel_std_mps = s.positive("vel_std_mps", v, 10.0)?;
        }
        if let Some(v) = z.rate_std_dph {
            zupt.rate_std_radps = s.range("rate_std_dph", v, 0.0, 3600.0)? * DEG_PER_H;
        }
        zupt.gate_probability = s.gate_probability(z.gate_probability, gnss_gate)?;
        Ok(zupt)
    }

    /// `[align]`: the static and in-motion alignment.
    fn align(&self, a: &AlignSection) -> Result<AlignParams, ConfigError> {
        let s = self.section("align");
        let mut align = AlignParams::default();
        if let Some(v) = a.min_static_s {
            align.min_static_s = s.positive("min_static_s", v, 3600.0)?;
        }
        if let Some(v) = a.gyrocompass_max_yaw_std_deg {
            align.gyrocompass_max_yaw_std_rad =
                s.range("gyrocompass_max_yaw_std_deg", v, 0.0, 180.0)? * DEG;
        }
        if let Some(v) = a.yaw_hypotheses {
            if !(1..=72).contains(&v) {
                return Err(s.invalid("yaw_hypotheses", v, "accepted range is [1, 72]"));
            }
            align.hypotheses = v;
        }
        if let Some(v) = a.max_bank_s {
            align.max_bank_s = s.positive("max_bank_s", v, 1e5)?;
        }
        Ok(align)
    }

    /// `[nhc]`: the non-holonomic constraint and the vehicle frame.
    fn nhc(&self, c: &NhcSection, gnss_gate: f64) -> Result<NhcParams, ConfigError> {
        let s = self.section("nhc");
        let mut nhc = NhcParams::default();
        if let Some(v) = c.enabled {
            nhc.enabled = v;
        }
        if let Some(v) = c.mounting_rpy_deg {
            nhc.q_vb = s.rotation("mounting_rpy_deg", v)?;
        }
        if let Some(v) = c.lateral_std_mps {
            nhc.lateral_std_mps = s.positive("lateral_std_mps", v, 10.0)?;
        }
        if let Some(v) = c.vertical_std_mps {
            nhc.vertical_std_mps = s.positive("vertical_std_mps", v, 10.0)?;
        }
        if let Some(v) = c.min_speed_mps {
            nhc.min_speed_mps = s.range("min_speed_mps", v, 0.0, 100.0)?;
        }
        nhc.gate_probability = s.gate_probability(c.gate_probability, gnss_gate)?;
        Ok(nhc)
    }

    /// `[mag]`: magnetometer heading.
    fn mag(&self, m: &MagSection, gnss_gate: f64) -> Result<MagParams, ConfigError> {
        let s = self.section("mag");
        let mut mag = MagParams::default();
        if let Some(v) = m.enabled {
            mag.enabled = v;
        }
        if let Some(v) = m.declination_deg {
            mag.declination_rad = Some(s.range("declination_deg", v, -180.0, 180.0)? * DEG);
        }
        if let Some(v) = m.heading_std_deg {
            mag.heading_std_rad = s.positive("heading_std_deg", v, 180.0)? * DEG;
        }
        mag.gate_probability = s.gate_probability(m.gate_probability, gnss_gate)?;
        Ok(mag)
    }

    /// `[odometer]`: wheel speed.
    fn odometer(&self, o: &OdometerSection, gnss_gate: f64) -> Result<OdoParams, ConfigError> {
        let s = self.section("odometer");
        let mut odo = OdoParams::default();
        if let Some(v) = o.enabled {
            odo.enabled = v;
        }
        if let Some(v) = o.lever_arm_m {
            odo.lever_arm_b = s.vec3("lever_arm_m", v, -100.0, 100.0)?;
        }
        if let Some(v) = o.speed_std_mps {
            odo.speed_std_mps = s.positive("speed_std_mps", v, 10.0)?;
        }
        if let Some(v) = o.scale {
            odo.scale = s.range("scale", v, -0.5, 0.5)?;
        }
        odo.gate_probability = s.gate_probability(o.gate_probability, gnss_gate)?;
        Ok(odo)
    }

    /// `[calibration]`: each estimated calibration state, with its std when switched on.
    fn calibration(&self, c: &CalibrationSection) -> Result<CalibrationParams, ConfigError> {
        let s = self.section("calibration");
        let flag = |on: Option<bool>, std: Option<f64>, key: &str, default: f64, hi: f64| {
            let std = std.map(|v| s.positive(key, v, hi)).transpose()?;
            Ok::<_, ConfigError>(on.unwrap_or(false).then(|| std.unwrap_or(default)))
        };
        use defaults::calibration as d;
        Ok(CalibrationParams {
            lever_arm_std_m: flag(
                c.lever_arm,
                c.lever_arm_std_m,
                "lever_arm_std_m",
                d::LEVER_ARM_STD_M,
                10.0,
            )?,
            time_offset_std_s: flag(
                c.time_offset,
                c.time_offset_std_s,
                "time_offset_std_s",
                d::TIME_OFFSET_STD_S,
                2.0,
            )?,
            odo_scale_std: flag(
                c.odo_scale,
                c.odo_scale_std,
                "odo_scale_std",
                d::ODO_SCALE_STD,
                0.5,
            )?,
            mag_heading_std_rad: flag(
                c.mag_heading,
                c.mag_heading_std_deg,
                "mag_heading_std_deg",
                d::MAG_HEADING_STD_DEG,
                180.0,
            )?
            .map(|v| v * DEG),
            baro_offset_rw: None,
        })
    }

    /// `[baro]`: barometric height (its offset state is set by [`Self::plan`]).
    fn baro(&self, b: &BaroSection, gnss_gate: f64) -> Result<BaroParams, ConfigError> {
        let s = self.section("baro");
        let mut baro = BaroParams::default();
        if let Some(v) = b.enabled {
            baro.enabled = v;
        }
        if let Some(v) = b.std_m {
            baro.std_m = s.positive("std_m", v, 100.0)?;
        }
        if let Some(v) = b.offset_rw_m_per_sqrt_s {
            baro.offset_rw_mps = s.range("offset_rw_m_per_sqrt_s", v, 0.0, 10.0)?;
        }
        if let Some(v) = b.height_reference {
            baro.height_reference = v;
        }
        baro.gate_probability = s.gate_probability(b.gate_probability, gnss_gate)?;
        Ok(baro)
    }

    /// `[gnss.heading]`: the baseline's direction from its yaw or from the two antennas
    /// (one or the other), the fallback std and the gate.
    fn heading(&self, h: &HeadingSection, gnss_gate: f64) -> Result<HeadingParams, ConfigError> {
        let s = self.section("gnss.heading");
        let mut p = HeadingParams::default();
        if let Some(v) = h.enabled {
            p.enabled = v;
        }
        match (h.baseline_yaw_deg, h.antenna1_m, h.antenna2_m) {
            (Some(y), None, None) => {
                let a = s.range("baseline_yaw_deg", y, -360.0, 360.0)? * DEG;
                p.baseline_b = Vector3::new(a.cos(), a.sin(), 0.0);
            }
            (Some(y), _, _) => {
                return Err(s.invalid(
                    "baseline_yaw_deg",
                    y,
                    "give either `baseline_yaw_deg` or `antenna1_m` and `antenna2_m`, not both",
                ))
            }
            (None, Some(a1), Some(a2)) => {
                let a1 = s.vec3("antenna1_m", a1, -100.0, 100.0)?;
                let a2 = s.vec3("antenna2_m", a2, -100.0, 100.0)?;
                let b = a2 - a1;
                // The heading of a baseline within about 6 deg of the vertical means nothing.
                if b.norm() < 0.05 || b.x.hypot(b.y) < 0.1 * b.norm() {
                    return Err(s.invalid(
                        "antenna2_m",
                        [a2.x, a2.y, a2.z],
                        "the antennas must be at least 5 cm apart and the baseline between them not vertical",
                    ));
                }
                p.baseline_b = b.normalize();
            }
            (None, Some(a), None) | (None, None, Some(a)) => {
                let key = if h.antenna1_m.is_some() {
                    "antenna1_m"
                } else {
                    "antenna2_m"
                };
                return Err(s.invalid(key, a, "give both `antenna1_m` and `antenna2_m`"));
            }
            (None, None, None) => {}
        }
        if let Some(v) = h.heading_std_deg {
            p.std_rad = s.positive("heading_std_deg", v, 180.0)? * DEG;
        }
        p.gate_probability = s.gate_probability(h.gate_probability, gnss_gate)?;
        Ok(p)
    }

    /// `[imu.calibration]` in SI, checked: biases and scale factors of a sensor that works
    /// (at most 10 m/s^2, 36,000 deg/h = 10 deg/s, 20%), misalignments small angles (at most
    /// 10 deg) with a zero diagonal. Within those bounds `M` is diagonally dominant, so it
    /// always has an inverse.
    fn imu_calibration(&self, c: &ImuCalibrationSection) -> Result<ImuCalibration, ConfigError> {
        let s = self.section("imu.calibration");
        let zero = [0.0; 3];
        let triad = |bias_key: &str,
                     bias: Option<[f64; 3]>,
                     bias_max: f64,
                     bias_unit: f64,
                     scale_key: &str,
                     scale: Option<[f64; 3]>,
                     mis_key: &str,
                     mis: Option<[[f64; 3]; 3]>|
         -> Result<TriadErrors, ConfigError> {
            let b = s.vec3(bias_key, bias.unwrap_or(zero), -bias_max, bias_max)? * bias_unit;
            let sc = s.vec3(scale_key, scale.unwrap_or(zero), -200_000.0, 200_000.0)? * PPM;
            let mut m = nalgebra::Matrix3::zeros();
            for (r, row) in mis.unwrap_or([zero; 3]).iter().enumerate() {
                for (col, &v) in row.iter().enumerate() {
                    if r == col && v != 0.0 {
                        return Err(s.invalid(
                            mis_key,
                            v,
                            "the diagonal must be 0 (the scale factors are the diagonal)",
                        ));
                    }
                    m[(r, col)] = s.range(mis_key, v, -10.0, 10.0)? * DEG;
                }
            }
            Ok(TriadErrors::from_parts(b, sc, m))
        };
        let accel = triad(
            "accel_bias_mps2",
            c.accel_bias_mps2,
            10.0,
            1.0,
            "accel_scale_ppm",
            c.accel_scale_ppm,
            "accel_misalignment_deg",
            c.accel_misalignment_deg,
        )?;
        let gyro = triad(
            "gyro_bias_dph",
            c.gyro_bias_dph,
            36_000.0,
            DEG_PER_H,
            "gyro_scale_ppm",
            c.gyro_scale_ppm,
            "gyro_misalignment_deg",
            c.gyro_misalignment_deg,
        )?;
        ImuCalibration::new(accel, gyro).ok_or_else(|| {
            s.rule(
                "accel_misalignment_deg",
                "[imu.calibration]: the sensor matrix (scale factors and misalignments) has no \
                 inverse"
                    .into(),
            )
        })
    }

    /// `[initial]`: a known starting state instead of the alignment.
    fn initial(&self, i: &InitialSection) -> Result<(Option<f64>, Initial), ConfigError> {
        let s = self.section("initial");
        let lat = s.range("lat_deg", i.lat_deg, -90.0, 90.0)? * DEG;
        let lon = s.range("lon_deg", i.lon_deg, -180.0, 360.0)? * DEG;
        let h = s.range("height_m", i.height_m, -12_000.0, 1e6)?;
        let v = s.vec3("vel_ned_mps", i.vel_ned_mps, -1e4, 1e4)?;
        let roll = s.range("roll_deg", i.roll_deg, -180.0, 180.0)? * DEG;
        let pitch = s.range("pitch_deg", i.pitch_deg, -90.0, 90.0)? * DEG;
        let yaw = s.range("yaw_deg", i.yaw_deg, -360.0, 360.0)? * DEG;
        let std3 = |key: &str, v: Option<[f64; 3]>, default: [f64; 3], scale: f64| {
            Ok::<_, ConfigError>(s.vec3(key, v.unwrap_or(default), 0.0, 1e7)? * scale)
        };
        let t = i
            .time_s
            .map(|t| s.range("time_s", t, -1e12, 1e12))
            .transpose()?;
        let bias = |key: &str, v: Option<[f64; 3]>, max: f64, unit: f64| {
            Ok::<_, ConfigError>(
                v.map(|b| s.vec3(key, b, -max, max))
                    .transpose()?
                    .map_or(Vector3::zeros(), |b| b * unit),
            )
        };
        use defaults::initial as d;
        Ok((
            t,
            Initial {
                nav: NavState {
                    lat_rad: lat,
                    lon_rad: navfuse_core::wgs84::wrap_pi(lon),
                    height_m: h,
                    v_n: v,
                    q_nb: quat_from_euler(roll, pitch, yaw),
                },
                gyro_bias: bias("gyro_bias_dph", i.gyro_bias_dph, 1e5, DEG_PER_H)?,
                accel_bias: bias("accel_bias_mps2", i.accel_bias_mps2, 10.0, 1.0)?,
                gyro_scale: Vector3::zeros(),
                accel_scale: Vector3::zeros(),
                pos_std_m: std3("pos_std_m", i.pos_std_m, d::POS_STD_M, 1.0)?,
                vel_std_mps: std3("vel_std_mps", i.vel_std_mps, d::VEL_STD_MPS, 1.0)?,
                att_std_rad: std3("att_std_deg", i.att_std_deg, d::ATT_STD_DEG, DEG)?,
                gyro_bias_std: None,
                accel_bias_std: None,
                gyro_scale_std: None,
                accel_scale_std: None,
            },
        ))
    }
}
