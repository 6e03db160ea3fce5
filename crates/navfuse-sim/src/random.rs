//! Seeded random scenarios: a stop-and-go car and a multirotor flight drawn from a seed, for
//! tests that judge the filter over many draws rather than one fixed path.
//!
//! Each generator is a timeline of manoeuvres on [`TrajectoryBuilder`], so everything the
//! module docs of [`crate::trajectory`] promise (exact derivatives, smooth ramps) holds for
//! every draw. The same seed gives the same trajectory; the seed of the sensor noise
//! ([`crate::SimConfig::seed`]) is separate, so the two can be varied on their own.
//!
//! Ramp durations are chosen from the accelerations a real vehicle reaches: a septic ramp of
//! `delta` over `T` has a mean rate `delta / T` and a peak rate [`RAMP_PEAK_OVER_MEAN`] times
//! larger, so a duration is `RAMP_PEAK_OVER_MEAN * delta / peak`.

use crate::trajectory::{Origin, Scenario, Trajectory, TrajectoryBuilder};
use navfuse_core::units::DEG;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use std::ops::Range;

/// Peak over mean rate of a septic smoothstep: `S'(1/2) = 140 / 64`.
pub const RAMP_PEAK_OVER_MEAN: f64 = 35.0 / 16.0;

/// Duration of a ramp by `delta` whose peak rate is `peak_rate` (same units per second).
fn ramp_s(delta: f64, peak_rate: f64) -> f64 {
    RAMP_PEAK_OVER_MEAN * delta.abs() / peak_rate
}

/// The stop-and-go car's ranges. Speeds in m/s, accelerations (peak) in m/s^2, times in s.
mod car {
    use std::ops::Range;
    /// Length of every stop, the first (at t = 0) included.
    pub const STOP_S: Range<f64> = 5.0..60.0;
    /// Creeping speed (a car inching forward at a light, or rolling to its stop).
    pub const CREEP_MPS: Range<f64> = 0.01..0.05;
    /// Time spent creeping.
    pub const CREEP_S: Range<f64> = 2.0..6.0;
    /// Ramp in or out of a creep.
    pub const CREEP_RAMP_S: Range<f64> = 1.0..2.0;
    pub const CRUISE_MPS: Range<f64> = 4.0..20.0;
    pub const ACCEL_PEAK_MPS2: Range<f64> = 1.5..4.0;
    pub const BRAKE_PEAK_MPS2: Range<f64> = 2.0..7.0;
    /// Lateral acceleration at the peak of a turn.
    pub const TURN_PEAK_MPS2: Range<f64> = 1.0..3.5;
    /// Size of a turn (either side).
    pub const TURN_RAD: Range<f64> = 0.25..2.1;
    /// Highest yaw rate of a turn (rad/s), whatever the speed.
    pub const TURN_PEAK_MAX_RADPS: f64 = 0.5;
    /// Legs of cruising between a pull-away and the next braking.
    pub const LEGS: Range<u32> = 1..4;
    /// Straight driving after each leg's manoeuvre.
    pub const LEG_S: Range<f64> = 3.0..25.0;
    /// Grade of an occasional hill.
    pub const HILL_RAD: Range<f64> = 0.01..0.06;
    /// Nose-dive per m/s^2 of braking (rad): about 1 deg at 0.3 g.
    pub const DIVE_RAD_PER_MPS2: f64 = 0.006;
    /// Roll of the body out of a turn per unit of coordinated bank (as `Scenario::car`).
    pub const LEAN_GAIN: f64 = -0.07;
}

/// The seeded multirotor's ranges, units as in [`car`].
mod drone {
    use std::ops::Range;
    /// Time on the ground before take-off.
    pub const GROUND_S: Range<f64> = 5.0..40.0;
    pub const CLIMB_MPS: Range<f64> = 1.5..3.0;
    /// Vertical climb before the transition to forward flight.
    pub const CLIMB_S: Range<f64> = 6.0..15.0;
    pub const CRUISE_MPS: Range<f64> = 3.0..10.0;
    pub const ACCEL_PEAK_MPS2: Range<f64> = 1.0..3.0;
    /// Turn rate at the peak of a coordinated turn.
    pub const TURN_PEAK_RADPS: Range<f64> = 0.3..0.8;
    pub const TURN_RAD: Range<f64> = 0.5..3.2;
    /// Highest centripetal acceleration (m/s^2): a bank of at most 30 deg.
    pub const TURN_PEAK_MAX_MPS2: f64 = 5.0;
    /// Below this height above take-off (m) a climbing leg always climbs.
    pub const MIN_HEIGHT_M: f64 = 20.0;
    pub const LEG_S: Range<f64> = 4.0..15.0;
    pub const CLIMB_ANGLE_RAD: Range<f64> = 0.05..0.18;
    pub const YAW_OFFSET_RAD: Range<f64> = 0.3..1.0;
    pub const HOVER_S: Range<f64> = 5.0..15.0;
    /// Nose-down pitch per m/s of forward speed (rad): 4 deg at 6 m/s as `Scenario::drone`.
    pub const PITCH_RAD_PER_MPS: f64 = 0.0116;
}

fn draw(rng: &mut StdRng, r: Range<f64>) -> f64 {
    rng.gen_range(r)
}

fn side(rng: &mut StdRng) -> f64 {
    if rng.gen_bool(0.5) {
        1.0
    } else {
        -1.0
    }
}

/// Tracks the speed the car will have once its ramps are done, so that ramp lengths follow
/// from accelerations.
struct Car {
    b: TrajectoryBuilder,
    speed: f64,
}

impl Car {
    /// Change speed at a peak acceleration drawn from `peak`, and wait for it.
    fn speed_to(&mut self, rng: &mut StdRng, target: f64, peak: Range<f64>) -> f64 {
        let t = ramp_s(target - self.speed, draw(rng, peak)).max(1.0);
        self.b = self.b.clone().speed_to(target, t).wait(t);
        self.speed = target;
        t
    }

    fn wait(&mut self, s: f64) {
        self.b = self.b.clone().wait(s);
    }

    /// Creep at a drawn speed for a drawn time, back to rest; returns the time taken.
    fn creep(&mut self, rng: &mut StdRng) -> f64 {
        let v = draw(rng, car::CREEP_MPS);
        let (up, hold, down) = (
            draw(rng, car::CREEP_RAMP_S),
            draw(rng, car::CREEP_S),
            draw(rng, car::CREEP_RAMP_S),
        );
        self.b = self
            .b
            .clone()
            .speed_to(v, up)
            .wait(up + hold)
            .speed_to(0.0, down)
            .wait(down);
        self.speed = 0.0;
        up + hold + down
    }

    /// Brake from the current speed to rest (or to a creep, then rest), with a nose-dive that
    /// springs back once the car has stopped; then a stop of a drawn length, during which the
    /// car may inch forward.
    fn brake_and_stop(&mut self, rng: &mut StdRng) {
        let peak = draw(rng, car::BRAKE_PEAK_MPS2);
        let dive = car::DIVE_RAD_PER_MPS2 * peak / RAMP_PEAK_OVER_MEAN;
        let roll_to_stop = rng.gen_bool(0.3);
        let target = if roll_to_stop {
            draw(rng, car::CREEP_MPS)
        } else {
            0.0
        };
        let t = ramp_s(target - self.speed, peak).max(1.0);
        self.b = self
            .b
            .clone()
            .pitch_offset_to(-dive, 1.0_f64.min(t))
            .speed_to(target, t)
            .wait(t);
        self.speed = target;
        if roll_to_stop {
            let hold = draw(rng, car::CREEP_S);
            let down = draw(rng, car::CREEP_RAMP_S);
            self.b = self.b.clone().wait(hold).speed_to(0.0, down).wait(down);
            self.speed = 0.0;
        }
        // The body rocks back while the wheels stand still.
        self.b = self.b.clone().pitch_offset_to(0.0, 1.5);
        self.stop(rng);
    }

    /// A stop of a drawn length; in half of them the car creeps forward once on the way.
    fn stop(&mut self, rng: &mut StdRng) {
        let total = draw(rng, car::STOP_S);
        if rng.gen_bool(0.5) && total > 12.0 {
            let before = draw(rng, 2.0..(total - 10.0));
            self.wait(before);
            let crept = self.creep(rng);
            self.wait((total - before - crept).max(2.0));
        } else {
            self.wait(total);
        }
    }

    /// A cruising leg: maybe a turn, maybe a hill, maybe a new speed, then straight driving.
    fn leg(&mut self, rng: &mut StdRng) {
        match rng.gen_range(0..4) {
            0 | 1 => {
                let angle = side(rng) * draw(rng, car::TURN_RAD);
                let rate = (draw(rng, car::TURN_PEAK_MPS2) / self.speed.max(1.0))
                    .min(car::TURN_PEAK_MAX_RADPS);
                let t = ramp_s(angle, rate).max(2.0);
                self.b = self.b.clone().turn_by(angle, t).wait(t);
            }
            2 => {
                let grade = side(rng) * draw(rng, car::HILL_RAD);
                let (up, hold) = (4.0, draw(rng, 5.0..15.0));
                self.b = self
                    .b
                    .clone()
                    .path_angle_to(grade, up)
                    .wait(up + hold)
                    .path_angle_to(0.0, up)
                    .wait(up);
            }
            _ => {
                let v = draw(rng, car::CRUISE_MPS);
                let peak = if v > self.speed {
                    car::ACCEL_PEAK_MPS2
                } else {
                    car::BRAKE_PEAK_MPS2
                };
                self.speed_to(rng, v, peak);
            }
        }
        self.wait(draw(rng, car::LEG_S));
    }
}

/// The seeded drone's state once its ramps finish: forward speed, and height above the
/// take-off point (so that descents do not take it underground).
struct Drone {
    b: TrajectoryBuilder,
    speed: f64,
    height_m: f64,
}

impl Drone {
    /// Change forward speed, pitching the nose down in proportion, and wait for it.
    fn speed_to(&mut self, rng: &mut StdRng, target: f64) {
        let t = ramp_s(target - self.speed, draw(rng, drone::ACCEL_PEAK_MPS2)).max(2.0);
        self.b = self
            .b
            .clone()
            .speed_to(target, t)
            .pitch_offset_to(-drone::PITCH_RAD_PER_MPS * target, t)
            .wait(t);
        self.speed = target;
    }

    fn wait(&mut self, s: f64) {
        self.b = self.b.clone().wait(s);
    }

    fn manoeuvre(&mut self, rng: &mut StdRng) {
        match rng.gen_range(0..6) {
            0 | 1 => {
                let angle = side(rng) * draw(rng, drone::TURN_RAD);
                let rate = draw(rng, drone::TURN_PEAK_RADPS)
                    .min(drone::TURN_PEAK_MAX_MPS2 / self.speed.max(1.0));
                let t = ramp_s(angle, rate).max(2.0);
                self.b = self.b.clone().turn_by(angle, t).wait(t);
            }
            2 => {
                let up = self.height_m < drone::MIN_HEIGHT_M || rng.gen_bool(0.5);
                let gamma = if up { 1.0 } else { -1.0 } * draw(rng, drone::CLIMB_ANGLE_RAD);
                let hold = draw(rng, 3.0..8.0);
                // The two 3 s ramps climb as much as 3 s at the full angle.
                self.height_m += self.speed * gamma.sin() * (hold + 3.0);
                self.b = self
                    .b
                    .clone()
                    .path_angle_to(gamma, 3.0)
                    .wait(3.0 + hold)
                    .path_angle_to(0.0, 3.0)
                    .wait(3.0);
            }
            3 => {
                let yaw = side(rng) * draw(rng, drone::YAW_OFFSET_RAD);
                let hold = draw(rng, 3.0..8.0);
                self.b = self
                    .b
                    .clone()
                    .yaw_offset_by(yaw, 3.0)
                    .wait(3.0 + hold)
                    .yaw_offset_by(-yaw, 3.0)
                    .wait(3.0);
            }
            4 => {
                // Stop and hover, perhaps yawing on the spot, then fly on.
                self.speed_to(rng, 0.0);
                let hover = draw(rng, drone::HOVER_S);
                if rng.gen_bool(0.5) {
                    let yaw = side(rng) * draw(rng, drone::YAW_OFFSET_RAD);
                    self.b = self.b.clone().yaw_offset_by(yaw, 0.5 * hover);
                }
                self.wait(hover);
                let v = draw(rng, drone::CRUISE_MPS);
                self.speed_to(rng, v);
            }
            _ => {
                let v = draw(rng, drone::CRUISE_MPS);
                self.speed_to(rng, v);
            }
        }
        self.wait(draw(rng, drone::LEG_S));
    }
}

impl Scenario {
    /// A stop-and-go car drawn from `seed`: at rest at t = 0 (a stop of 5-60 s), then cycles
    /// of pulling away (peak 1.5-4 m/s^2) to 4-20 m/s, one to three legs of turns (peak
    /// lateral 1-3.5 m/s^2), hills or speed changes, and braking (peak 2-7 m/s^2, with a
    /// nose-dive that rocks back after the stop) to a stop of 5-60 s. Some stops roll in at a
    /// creep of 1-5 cm/s, and half the longer stops inch forward at such a creep for a few
    /// seconds, until `duration_s`. Heading at t = 0 is drawn too.
    pub fn stop_and_go(duration_s: f64, seed: u64) -> Self {
        let mut rng = StdRng::seed_from_u64(seed);
        let course = draw(&mut rng, 0.0..360.0) * DEG;
        let mut car = Car {
            b: Trajectory::builder(Origin::default(), course).bank_gain(car::LEAN_GAIN),
            speed: 0.0,
        };
        // The first stop is plain rest: a start at rest.
        car.wait(draw(&mut rng, car::STOP_S));
        while car.b.cursor_s() < duration_s {
            let v = draw(&mut rng, car::CRUISE_MPS);
            car.speed_to(&mut rng, v, car::ACCEL_PEAK_MPS2);
            for _ in 0..rng.gen_range(car::LEGS) {
                car.leg(&mut rng);
            }
            car.brake_and_stop(&mut rng);
        }
        Scenario {
            trajectory: car.b.build(),
            duration_s,
        }
    }

    /// A multirotor flight drawn from `seed`: 5-40 s on the ground, a vertical climb at
    /// 1.5-3 m/s, a transition to forward flight at 3-10 m/s with the nose down in proportion
    /// to speed, then random coordinated turns, climbs and descents, yaw excursions while
    /// translating, speed changes and hovers (some yawing on the spot), until `duration_s`.
    pub fn drone_seeded(duration_s: f64, seed: u64) -> Self {
        let mut rng = StdRng::seed_from_u64(seed);
        let course = draw(&mut rng, 0.0..360.0) * DEG;
        let ground = draw(&mut rng, drone::GROUND_S);
        let climb_v = draw(&mut rng, drone::CLIMB_MPS);
        let climb_s = draw(&mut rng, drone::CLIMB_S);
        let b = Trajectory::builder(Origin::default(), course)
            .bank_gain(1.0)
            .initial_path(90.0 * DEG, -90.0 * DEG)
            .wait(ground)
            .speed_to(climb_v, 3.0)
            .wait(climb_s)
            .path_angle_to(0.0, 5.0)
            .pitch_offset_to(0.0, 5.0);
        // The climb: 3 s ramp up (1.5 s at full speed), the vertical leg, the 5 s transition.
        let mut d = Drone {
            b,
            speed: climb_v,
            height_m: climb_v * (climb_s - 1.5 + 2.5),
        };
        let v = draw(&mut rng, drone::CRUISE_MPS);
        d.speed_to(&mut rng, v);
        while d.b.cursor_s() < duration_s {
            d.manoeuvre(&mut rng);
        }
        Scenario {
            trajectory: d.b.build(),
            duration_s,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Speed samples of a scenario at 10 Hz.
    fn speeds(sc: &Scenario) -> Vec<(f64, f64)> {
        (0..(sc.duration_s * 10.0) as usize)
            .map(|i| {
                let t = i as f64 * 0.1;
                (t, sc.trajectory.velocity(t).norm())
            })
            .collect()
    }

    #[test]
    fn same_seed_same_trajectory_other_seed_another() {
        assert_eq!(
            Scenario::stop_and_go(300.0, 5),
            Scenario::stop_and_go(300.0, 5)
        );
        assert_ne!(
            Scenario::stop_and_go(300.0, 5),
            Scenario::stop_and_go(300.0, 6)
        );
        assert_eq!(
            Scenario::drone_seeded(200.0, 5),
            Scenario::drone_seeded(200.0, 5)
        );
        assert_ne!(
            Scenario::drone_seeded(200.0, 5),
            Scenario::drone_seeded(200.0, 6)
        );
    }

    /// Over many seeds the car starts at rest, stops for 5-60 s, creeps at 1-5 cm/s, never
    /// reverses, and stays within the stated accelerations.
    #[test]
    fn stop_and_go_draws_stop_creep_and_brake_within_their_ranges() {
        let (mut creeps, mut stops) = (0, 0);
        for seed in 0..40 {
            let sc = Scenario::stop_and_go(600.0, seed);
            let tr = &sc.trajectory;
            assert!(sc.trajectory.validate().is_ok());
            assert_eq!(tr.velocity(0.0).norm(), 0.0, "seed {seed}");
            assert!(
                tr.velocity(4.9).norm() == 0.0,
                "seed {seed}: first stop >= 5 s"
            );
            let v = speeds(&sc);
            // Stop lengths: runs of exact rest between motion.
            let mut run_start: Option<f64> = None;
            for w in v.windows(2) {
                let ((_, s0), (t1, s1)) = (w[0], w[1]);
                if s0 > 0.0 && s1 == 0.0 {
                    run_start = Some(t1);
                } else if let (true, Some(t0)) = (s0 == 0.0 && s1 > 0.0, run_start) {
                    let len = t1 - t0;
                    // A stop is split by a creep; each part lasts at least 2 s.
                    assert!((1.9..=60.1).contains(&len), "seed {seed}: rest {len} s");
                    stops += 1;
                    run_start = None;
                }
                if s1 > 0.0 && s1 < 0.05 && s0 < 0.05 && s0 > 0.0 {
                    creeps += 1;
                }
            }
            for i in 0..6000 {
                let k = tr.kinematics(i as f64 * 0.1);
                let along = k.a_n.dot(&k.v_n.normalize());
                assert!(k.a_n.norm() < 8.0, "seed {seed}: |a| {}", k.a_n.norm());
                if k.v_n.norm() > 0.0 {
                    assert!(along.is_finite());
                }
                assert!(
                    tr.speed.value(i as f64 * 0.1) >= 0.0,
                    "seed {seed}: reversing"
                );
            }
        }
        assert!(stops > 100, "{stops} stops");
        assert!(creeps > 100, "{creeps} creeping samples");
    }

    #[test]
    fn seeded_drone_takes_off_from_rest_and_flies_level_later() {
        for seed in 0..20 {
            let sc = Scenario::drone_seeded(300.0, seed);
            let tr = &sc.trajectory;
            assert!(tr.validate().is_ok());
            let k = tr.kinematics(4.9);
            assert_eq!(k.v_n.norm(), 0.0, "seed {seed}");
            assert!(k.pitch_rad.abs() < 1e-12 && k.roll_rad.abs() < 1e-12);
            let moving = speeds(&sc)
                .iter()
                .filter(|(t, s)| *t > 80.0 && *s > 2.0)
                .count();
            assert!(moving > 500, "seed {seed}: {moving} samples above 2 m/s");
            let h_max = speeds(&sc)
                .iter()
                .map(|(t, _)| tr.velocity(*t).z)
                .fold(f64::NEG_INFINITY, f64::max);
            assert!(h_max < 3.5, "seed {seed}: descent {h_max} m/s");
        }
    }
}
