//! Filter benchmarks: `cargo bench -p navfuse-filter`. Figures are reported, never asserted.
//!
//! The replay benches read ../shared/data/kfgins-track into memory once and run the filter
//! alone over it (no parsing, no output); without the data they are skipped.

use nalgebra::{SMatrix, Vector3};
use navfuse_core::rotation::quat_from_euler;
use navfuse_core::strapdown::{mechanise, Increment};
use navfuse_core::{GnssSample, ImuSample, NavState, Sample, VelAxes};
use navfuse_filter::model::{Decay, NoiseDensity, Scratch, Transition};
use navfuse_filter::{Drift, Engine, GnssParams, ImuNoise, Initial, NavigatorParams, OutputRate};
use std::sync::OnceLock;

fn main() {
    divan::main();
}

fn state() -> NavState {
    NavState {
        lat_rad: 0.53,
        lon_rad: 2.0,
        height_m: 21.0,
        v_n: Vector3::new(12.0, -3.0, 0.1),
        q_nb: quat_from_euler(0.01, -0.03, 3.0),
    }
}

#[divan::bench]
fn mechanisation_step(b: divan::Bencher) {
    let inc = Increment {
        dtheta_b: Vector3::new(1e-5, -2e-5, 3e-4),
        dvel_b: Vector3::new(0.01, 0.002, -0.049),
        dt_s: 0.005,
    };
    let s = state();
    b.bench(|| mechanise(divan::black_box(&s), Some(&inc), divan::black_box(&inc)));
}

fn decay() -> Decay {
    Decay {
        bg: 1e-4,
        ba: 1e-4,
        sg: 1e-4,
        sa: 1e-4,
    }
}

fn noise() -> NoiseDensity {
    NoiseDensity {
        vel: 1e-6,
        att: 1e-12,
        bg: 1e-16,
        ba: 1e-12,
        sg: 1e-14,
        sa: 1e-14,
        baro: 1e-4,
    }
}

/// Building `Phi` alone (environment, attitude matrix and the nonzero blocks).
#[divan::bench]
fn transition_new(b: divan::Bencher) {
    let (f_b, w_b) = (
        Vector3::new(0.2, 0.1, -9.8),
        Vector3::new(0.001, -0.002, 0.05),
    );
    let s = state();
    let d = decay();
    b.bench(|| Transition::new(divan::black_box(&s), &f_b, &w_b, &d, 0.005));
}

/// `P <- Phi P Phi^T + Qd` alone, for a fixed `Phi` (the covariance_propagation benches
/// include building `Phi`).
fn propagate_only<const N: usize>(b: divan::Bencher) {
    let q = noise();
    let (f_b, w_b) = (
        Vector3::new(0.2, 0.1, -9.8),
        Vector3::new(0.001, -0.002, 0.05),
    );
    let t = Transition::new(&state(), &f_b, &w_b, &decay(), 0.005);
    let mut p = SMatrix::<f64, N, N>::identity() * 1e-4;
    let mut scratch = Scratch::<N>::default();
    b.bench_local(|| divan::black_box(&t).propagate(&mut p, &mut scratch, &q, 0.005));
}

#[divan::bench]
fn propagation_only_15(b: divan::Bencher) {
    propagate_only::<15>(b);
}

#[divan::bench]
fn propagation_only_21(b: divan::Bencher) {
    propagate_only::<21>(b);
}

/// With the calibration block (21 + 7).
#[divan::bench]
fn propagation_only_28(b: divan::Bencher) {
    propagate_only::<28>(b);
}

fn propagate<const N: usize>(b: divan::Bencher) {
    let decay = decay();
    let q = noise();
    let f_b = Vector3::new(0.2, 0.1, -9.8);
    let w_b = Vector3::new(0.001, -0.002, 0.05);
    let mut p = SMatrix::<f64, N, N>::identity() * 1e-4;
    let mut scratch = Scratch::<N>::default();
    let s = state();
    b.bench_local(|| {
        let t = Transition::new(divan::black_box(&s), &f_b, &w_b, &decay, 0.005);
        t.propagate(&mut p, &mut scratch, &q, 0.005);
    });
}

#[divan::bench]
fn covariance_propagation_15(b: divan::Bencher) {
    propagate::<15>(b);
}

#[divan::bench]
fn covariance_propagation_21(b: divan::Bencher) {
    propagate::<21>(b);
}

#[divan::bench]
fn covariance_propagation_28(b: divan::Bencher) {
    propagate::<28>(b);
}

fn leador(scale: bool) -> ImuNoise {
    use navfuse_core::units::*;
    let gm = |std: f64| Drift::GaussMarkov {
        std,
        tau_s: 14_400.0,
    };
    ImuNoise {
        gyro_arw: 0.003 * DEG_PER_SQRT_H,
        accel_vrw: 0.03 * MPS_PER_SQRT_H,
        gyro_bias: gm(0.027 * DEG_PER_H),
        accel_bias: gm(15.0 * MGAL),
        gyro_bias_initial_std: None,
        accel_bias_initial_std: None,
        gyro_scale: scale.then(|| gm(300.0 * PPM)),
        accel_scale: scale.then(|| gm(300.0 * PPM)),
    }
}

fn initial() -> Initial {
    use navfuse_core::units::DEG;
    Initial {
        nav: NavState {
            lat_rad: 30.4447858349 * DEG,
            lon_rad: 114.4718661070 * DEG,
            height_m: 21.0969,
            v_n: Vector3::new(-0.00028, 0.00095, 0.00002),
            q_nb: quat_from_euler(0.85421502 * DEG, -2.03480295 * DEG, 175.93570773 * DEG),
        },
        gyro_bias: Vector3::zeros(),
        accel_bias: Vector3::zeros(),
        gyro_scale: Vector3::zeros(),
        accel_scale: Vector3::zeros(),
        pos_std_m: Vector3::new(0.005, 0.004, 0.008),
        vel_std_mps: Vector3::new(0.003, 0.004, 0.004),
        att_std_rad: Vector3::new(0.003, 0.003, 0.023) * DEG,
        gyro_bias_std: None,
        accel_bias_std: None,
        gyro_scale_std: None,
        accel_scale_std: None,
    }
}

fn params(scale: bool) -> NavigatorParams {
    let gnss = GnssParams {
        lever_arm_b: Vector3::new(0.136, -0.301, -0.184),
        ..GnssParams::default()
    };
    NavigatorParams {
        imu: leador(scale),
        gnss,
        zupt: Default::default(),
        quality: Default::default(),
        faults: Default::default(),
        mag: Default::default(),
        heading: Default::default(),
        nhc: Default::default(),
        odo: Default::default(),
        baro: Default::default(),
        cal: Default::default(),
        record_innovations: false,
    }
}

#[divan::bench]
fn gnss_position_velocity_update(b: divan::Bencher) {
    let p = params(true);
    let mut f = navfuse_filter::Eskf::<21>::new(&initial(), &p.imu, 0.0).expect("21 states");
    let mut g = GnssSample {
        t_s: 0.0,
        lat_rad: f.nav.lat_rad,
        lon_rad: f.nav.lon_rad,
        height_m: f.nav.height_m,
        pos_std_m: Some(Vector3::new(0.01, 0.01, 0.02)),
        vel_n_mps: Some(f.nav.v_n),
        vel_std_mps: Some(Vector3::repeat(0.01)),
        vel_axes: VelAxes::Ned,
        fix: Default::default(),
        heading: None,
    };
    b.bench_local(|| {
        g.height_m += 1e-9;
        let a = navfuse_filter::gnss::update_position(&mut f, &g, &p.gnss, f64::INFINITY);
        let v = navfuse_filter::gnss::update_velocity(&mut f, &g, &p.gnss, |_| f64::INFINITY);
        (a.nis, v.map(|v| v.nis()))
    });
}

/// kfgins-track from 456300 on, in memory.
fn kfgins() -> Option<&'static Vec<Sample>> {
    static DATA: OnceLock<Option<Vec<Sample>>> = OnceLock::new();
    DATA.get_or_init(|| {
        let d = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../../shared/data/kfgins-track");
        if !d.is_dir() {
            eprintln!("skipped: ../shared/data not found");
            return None;
        }
        let imu: Vec<ImuSample> = navfuse_io::kfgins::ImuReader::open(&d.join("IMU-synth.txt.gz"))
            .ok()?
            .filter_map(Result::ok)
            .filter(|s| s.t_s >= 456_300.0)
            .collect();
        let (gnss, _) = navfuse_io::kfgins::read_gnss(&d.join("GNSS-synth.txt")).ok()?;
        let gnss = gnss.into_iter().filter(|g| g.t_s >= 456_300.0).collect();
        let merged: Vec<Sample> = navfuse_io::Merged::new(imu.into_iter().map(Ok), gnss)
            .filter_map(Result::ok)
            .collect();
        Some(merged)
    })
    .as_ref()
}

fn replay<const N: usize>(b: divan::Bencher, scale: bool) {
    let Some(data) = kfgins() else { return };
    let n_imu = data.iter().filter(|s| matches!(s, Sample::Imu(_))).count();
    let p = params(scale);
    b.counter(divan::counter::ItemsCount::new(n_imu))
        .bench_local(|| {
            let mut e = Engine::<N>::new(
                &p,
                Default::default(),
                Some(&initial()),
                OutputRate::Hz(10.0),
            )
            .expect("engine");
            let mut rows = 0usize;
            for s in data {
                e.push(*s, &mut |_| rows += 1);
            }
            e.finish(&mut |_| rows += 1);
            rows
        });
}

/// The error-state filter alone over kfgins-track: predict every IMU interval (split at GNSS
/// epochs) and the gated GNSS position update, without the navigator's work around it
/// (still detection and zero-velocity updates, time-fault and saturation checks, health
/// check, output rows). Set against `kfgins_replay_15` it shows what that work costs.
fn eskf_only<const N: usize>(b: divan::Bencher, scale: bool) {
    let Some(data) = kfgins() else { return };
    let n_imu = data.iter().filter(|s| matches!(s, Sample::Imu(_))).count();
    let p = params(scale);
    let gate = navfuse_filter::chi2::chi2_quantile(p.gnss.gate_probability, 3);
    b.counter(divan::counter::ItemsCount::new(n_imu))
        .bench_local(|| {
            let mut f = navfuse_filter::Eskf::<N>::new(&initial(), &p.imu, 0.0).expect("eskf");
            let mut started = false;
            let mut pending: Option<GnssSample> = None;
            let mut used = 0usize;
            for s in data {
                match s {
                    Sample::Gnss(g) => pending = Some(*g),
                    Sample::Imu(s) if !started => {
                        started = true;
                        f.t_s = s.t_s;
                    }
                    Sample::Imu(s) => {
                        let mut s = *s;
                        s.dt_s = s.t_s - f.t_s;
                        match pending.take() {
                            Some(g) if g.t_s > f.t_s && g.t_s <= s.t_s => {
                                let rest = if g.t_s < s.t_s - 1e-9 {
                                    let (a, rest) = s.split_at(g.t_s);
                                    f.predict(&a);
                                    Some(rest)
                                } else {
                                    f.predict(&s);
                                    None
                                };
                                let u = navfuse_filter::gnss::update_position(
                                    &mut f, &g, &p.gnss, gate,
                                );
                                used += usize::from(u.accepted());
                                if let Some(rest) = rest {
                                    f.predict(&rest);
                                }
                            }
                            g => {
                                pending = g.filter(|g| g.t_s > s.t_s);
                                f.predict(&s);
                            }
                        }
                    }
                    _ => {}
                }
            }
            used
        });
}

/// 15 states, filter alone (items = IMU samples).
#[divan::bench(sample_count = 3, sample_size = 1)]
fn kfgins_eskf_only_15(b: divan::Bencher) {
    eskf_only::<15>(b, false);
}

/// 21 states, filter alone.
#[divan::bench(sample_count = 3, sample_size = 1)]
fn kfgins_eskf_only_21(b: divan::Bencher) {
    eskf_only::<21>(b, true);
}

/// The whole 56-minute kfgins-track through the 15-state filter (items = IMU samples).
#[divan::bench(sample_count = 3, sample_size = 1)]
fn kfgins_replay_15(b: divan::Bencher) {
    replay::<15>(b, false);
}

/// The same with scale-factor states (21).
#[divan::bench(sample_count = 3, sample_size = 1)]
fn kfgins_replay_21(b: divan::Bencher) {
    replay::<21>(b, true);
}
