//! The values a config file may leave out, in its own units, for the keys whose defaults
//! belong to the config rather than to the filter. The aiding sections' defaults (`[gnss]`,
//! `[zupt]`, `[nhc]`, `[mag]`, `[odometer]`, `[baro]`, `[gnss.heading]`, `[align]`) are the
//! filter's own, in SI: the `Default` of each `navfuse_filter::params` type, which the
//! config starts from and changes only where the file says so. No default is written twice.

/// `[imu]` when the file has none (or only `[imu.calibration]`): a consumer MEMS unit.
pub mod imu {
    pub const GYRO_ARW_DEG_PER_SQRT_H: f64 = 0.3;
    pub const ACCEL_VRW_MPS_PER_SQRT_H: f64 = 0.1;
    pub const GYRO_BIAS_STD_DPH: f64 = 10.0;
    pub const GYRO_BIAS_CORR_TIME_S: f64 = 100.0;
    pub const ACCEL_BIAS_STD_MPS2: f64 = 0.05;
    pub const ACCEL_BIAS_CORR_TIME_S: f64 = 100.0;
}

/// `[imu] *_scale_corr_time_s` when a scale std is given without one: a constant scale
/// factor (a Gauss-Markov process this slow does not drift within any run).
pub const SCALE_CORR_TIME_S: f64 = 1e9;

/// `[initial]` stds when the section leaves them out.
pub mod initial {
    pub const POS_STD_M: [f64; 3] = [1.0, 1.0, 1.0];
    pub const VEL_STD_MPS: [f64; 3] = [0.1, 0.1, 0.1];
    /// Roll, pitch, yaw.
    pub const ATT_STD_DEG: [f64; 3] = [1.0, 1.0, 5.0];
}

/// `[calibration]`: the initial std of each state switched on without its `_std` key.
pub mod calibration {
    pub const LEVER_ARM_STD_M: f64 = 0.5;
    pub const TIME_OFFSET_STD_S: f64 = 0.1;
    pub const ODO_SCALE_STD: f64 = 0.05;
    pub const MAG_HEADING_STD_DEG: f64 = 10.0;
}

#[cfg(test)]
mod tests {
    /// The template's header states the built-in `[imu]` defaults in words: they must be
    /// these (the numbers are written twice, so a test keeps them one).
    #[test]
    fn the_template_states_the_builtin_imu_defaults() {
        let t = include_str!("../../../configs/template.toml");
        let header: String = t.lines().take_while(|l| l.starts_with('#')).collect();
        use super::imu::*;
        for stated in [
            format!("gyro ARW {GYRO_ARW_DEG_PER_SQRT_H} deg/sqrt(h)"),
            format!("accel VRW {ACCEL_VRW_MPS_PER_SQRT_H} m/s/sqrt(h)"),
            format!("biases {GYRO_BIAS_STD_DPH} deg/h and {ACCEL_BIAS_STD_MPS2} m/s^2"),
            format!("correlation times {GYRO_BIAS_CORR_TIME_S} s"),
        ] {
            assert!(header.contains(&stated), "{stated:?} not in {header:?}");
        }
        assert_eq!(
            GYRO_BIAS_CORR_TIME_S, ACCEL_BIAS_CORR_TIME_S,
            "stated as one"
        );
    }
}
