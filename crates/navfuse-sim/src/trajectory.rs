//! Analytic truth trajectories.
//!
//! Motion is defined by smooth functions of time with closed-form derivatives, so velocity,
//! acceleration, attitude and body rates are exact at any instant:
//!
//! * velocity `v_n = s * [cos(gamma) cos(psi), cos(gamma) sin(psi), -sin(gamma)]` from speed
//!   `s`, course `psi` (direction of travel from north, rad) and flight-path angle `gamma`
//!   (positive up);
//! * attitude (ZYX Euler of `c_nb`): yaw = `psi + yaw_offset`, pitch = `gamma + pitch_offset`,
//!   roll = `roll + atan(bank_gain * s * psi' / g0)`, so the body points along its velocity
//!   unless an offset says otherwise, and `bank_gain = 1` gives a coordinated turn.
//!
//! Only position is integrated numerically (by the simulator), because the geodetic position
//! equations have no closed form along such a path.

use crate::profile::Profile;
use crate::SimError;
use nalgebra::{Matrix3, Rotation3, Vector3};
use navfuse_core::units::DEG;

/// Standard gravity used only to turn `bank_gain` into a bank angle (m/s^2).
const G0: f64 = 9.806_65;

/// Geodetic start position of a trajectory.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Origin {
    pub lat_rad: f64,
    pub lon_rad: f64,
    pub height_m: f64,
}

impl Origin {
    /// Build from degrees, for readability at call sites.
    pub fn from_deg(lat_deg: f64, lon_deg: f64, height_m: f64) -> Self {
        Origin {
            lat_rad: lat_deg * DEG,
            lon_rad: lon_deg * DEG,
            height_m,
        }
    }
}

impl Default for Origin {
    /// 37.4 N, 122.1 W, 30 m: the start of the reference gnss-ins-sim car set.
    fn default() -> Self {
        Origin::from_deg(37.4, -122.1, 30.0)
    }
}

/// A truth trajectory starting at time 0. See the module docs for how the profiles combine.
#[derive(Clone, Debug, PartialEq)]
pub struct Trajectory {
    /// Position at time 0.
    pub origin: Origin,
    /// Speed along the velocity direction (m/s); negative means reversing.
    pub speed: Profile,
    /// Course: direction of horizontal travel, clockwise from north (rad).
    pub course: Profile,
    /// Flight-path angle, positive climbing (rad). Keep it away from +-90 deg while moving
    /// unless `pitch_offset` cancels it (the course is undefined in vertical flight).
    pub path_angle: Profile,
    /// Roll independent of turning (rad).
    pub roll: Profile,
    /// Body pitch minus path angle (rad).
    pub pitch_offset: Profile,
    /// Body yaw minus course (rad): crabbing, or a multirotor yawing while it translates.
    pub yaw_offset: Profile,
    /// Roll added per unit of coordinated bank: `atan(bank_gain * s * psi' / g0)`. 1 for an
    /// aircraft, about -0.07 for a car leaning out of a turn, 0 for none.
    pub bank_gain: f64,
}

/// Everything about the motion at one instant that does not depend on position.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Kinematics {
    /// Velocity relative to Earth in NED (m/s).
    pub v_n: Vector3<f64>,
    /// Time derivative of `v_n` (m/s^2), the NED-frame rate of change (not an inertial
    /// acceleration).
    pub a_n: Vector3<f64>,
    pub roll_rad: f64,
    pub pitch_rad: f64,
    /// Yaw, unwrapped (rad).
    pub yaw_rad: f64,
    /// Body rate relative to NED, in body (rad/s).
    pub omega_nb_b: Vector3<f64>,
    /// Body -> NED rotation.
    pub c_nb: Matrix3<f64>,
}

impl Trajectory {
    /// At rest at `origin` with the given attitude (rad) for ever.
    pub fn stationary(origin: Origin, roll: f64, pitch: f64, yaw: f64) -> Self {
        Trajectory {
            origin,
            speed: Profile::constant(0.0),
            course: Profile::constant(yaw),
            path_angle: Profile::constant(pitch),
            roll: Profile::constant(roll),
            pitch_offset: Profile::constant(0.0),
            yaw_offset: Profile::constant(0.0),
            bank_gain: 0.0,
        }
    }

    /// Start a manoeuvre-by-manoeuvre description at rest, level, heading `course` (rad).
    pub fn builder(origin: Origin, course: f64) -> TrajectoryBuilder {
        TrajectoryBuilder {
            traj: Trajectory::stationary(origin, 0.0, 0.0, course),
            cursor_s: 0.0,
        }
    }

    /// Velocity in NED (m/s) at `t`; the cheap subset of [`Trajectory::kinematics`] that
    /// position integration needs.
    #[inline]
    pub fn velocity(&self, t: f64) -> Vector3<f64> {
        let s = self.speed.value(t);
        let (sp, cp) = self.course.value(t).sin_cos();
        let (sg, cg) = self.path_angle.value(t).sin_cos();
        Vector3::new(s * cg * cp, s * cg * sp, -s * sg)
    }

    /// Exact velocity, acceleration, attitude and body rate at `t`.
    pub fn kinematics(&self, t: f64) -> Kinematics {
        let (s, sd, _) = self.speed.eval(t);
        let (psi, psid, psidd) = self.course.eval(t);
        let (gam, gamd, _) = self.path_angle.eval(t);
        let (sp, cp) = psi.sin_cos();
        let (sg, cg) = gam.sin_cos();
        let u = Vector3::new(cg * cp, cg * sp, -sg);
        let du = Vector3::new(
            -sg * gamd * cp - cg * sp * psid,
            -sg * gamd * sp + cg * cp * psid,
            -cg * gamd,
        );
        let v_n = s * u;
        let a_n = sd * u + s * du;

        // Attitude and its Euler rates.
        let (r0, r0d, _) = self.roll.eval(t);
        let q = self.bank_gain * s * psid / G0;
        let qd = self.bank_gain * (sd * psid + s * psidd) / G0;
        let roll = r0 + q.atan();
        let rolld = r0d + qd / (1.0 + q * q);
        let (po, pod, _) = self.pitch_offset.eval(t);
        let pitch = gam + po;
        let pitchd = gamd + pod;
        let (yo, yod, _) = self.yaw_offset.eval(t);
        let yaw = psi + yo;
        let yawd = psid + yod;

        // ZYX Euler rates to body rate: omega = [phi', 0, 0] + Rx^T [0, theta', 0]
        // + Rx^T Ry^T [0, 0, psi'].
        let (sr, cr) = roll.sin_cos();
        let (st, ct) = pitch.sin_cos();
        let omega_nb_b = Vector3::new(
            rolld - yawd * st,
            pitchd * cr + yawd * sr * ct,
            -pitchd * sr + yawd * cr * ct,
        );
        let c_nb = Rotation3::from_euler_angles(roll, pitch, yaw).into_inner();
        Kinematics {
            v_n,
            a_n,
            roll_rad: roll,
            pitch_rad: pitch,
            yaw_rad: yaw,
            omega_nb_b,
            c_nb,
        }
    }

    /// Sorted, de-duplicated times where some profile is not analytic (ramp ends).
    pub fn knots(&self) -> Vec<f64> {
        let mut k: Vec<f64> = [
            &self.speed,
            &self.course,
            &self.path_angle,
            &self.roll,
            &self.pitch_offset,
            &self.yaw_offset,
        ]
        .iter()
        .flat_map(|p| p.knots())
        .collect();
        k.sort_by(f64::total_cmp);
        k.dedup();
        k
    }

    /// Check every profile and the origin.
    pub fn validate(&self) -> Result<(), SimError> {
        self.speed.validate("trajectory.speed")?;
        self.course.validate("trajectory.course")?;
        self.path_angle.validate("trajectory.path_angle")?;
        self.roll.validate("trajectory.roll")?;
        self.pitch_offset.validate("trajectory.pitch_offset")?;
        self.yaw_offset.validate("trajectory.yaw_offset")?;
        for (what, value) in [
            ("trajectory.bank_gain", self.bank_gain),
            ("trajectory.origin.lat_rad", self.origin.lat_rad),
            ("trajectory.origin.lon_rad", self.origin.lon_rad),
            ("trajectory.origin.height_m", self.origin.height_m),
        ] {
            if !value.is_finite() {
                return Err(SimError::NotFinite { what, value });
            }
        }
        Ok(())
    }
}

/// Describes a trajectory as a timeline of manoeuvres.
///
/// Manoeuvre methods start a transition at the cursor and do *not* move it, so several can run
/// at once; [`TrajectoryBuilder::wait`] moves the cursor. `*_to` methods ramp from the value
/// the channel will have after its earlier ramps; `*_by` methods ramp by a relative amount.
#[derive(Clone, Debug)]
pub struct TrajectoryBuilder {
    traj: Trajectory,
    cursor_s: f64,
}

impl TrajectoryBuilder {
    /// Current cursor time (s).
    pub fn cursor_s(&self) -> f64 {
        self.cursor_s
    }

    /// Advance the cursor by `duration_s`.
    pub fn wait(mut self, duration_s: f64) -> Self {
        self.cursor_s += duration_s;
        self
    }

    fn to(p: &mut Profile, at: f64, target: f64, duration_s: f64) {
        let delta = target - p.final_value();
        p.ramps.push(crate::profile::Ramp {
            start_s: at,
            duration_s,
            delta,
        });
    }

    fn by(p: &mut Profile, at: f64, delta: f64, duration_s: f64) {
        p.ramps.push(crate::profile::Ramp {
            start_s: at,
            duration_s,
            delta,
        });
    }

    /// Change speed to `speed_mps` over `duration_s`.
    pub fn speed_to(mut self, speed_mps: f64, duration_s: f64) -> Self {
        Self::to(&mut self.traj.speed, self.cursor_s, speed_mps, duration_s);
        self
    }

    /// Turn the course by `delta_rad` (positive right) over `duration_s`.
    pub fn turn_by(mut self, delta_rad: f64, duration_s: f64) -> Self {
        Self::by(&mut self.traj.course, self.cursor_s, delta_rad, duration_s);
        self
    }

    /// Change the flight-path angle to `gamma_rad` over `duration_s`.
    pub fn path_angle_to(mut self, gamma_rad: f64, duration_s: f64) -> Self {
        Self::to(
            &mut self.traj.path_angle,
            self.cursor_s,
            gamma_rad,
            duration_s,
        );
        self
    }

    /// Change the independent roll to `roll_rad` over `duration_s`.
    pub fn roll_to(mut self, roll_rad: f64, duration_s: f64) -> Self {
        Self::to(&mut self.traj.roll, self.cursor_s, roll_rad, duration_s);
        self
    }

    /// Change the pitch offset to `offset_rad` over `duration_s`.
    pub fn pitch_offset_to(mut self, offset_rad: f64, duration_s: f64) -> Self {
        Self::to(
            &mut self.traj.pitch_offset,
            self.cursor_s,
            offset_rad,
            duration_s,
        );
        self
    }

    /// Yaw the body by `delta_rad` relative to the course over `duration_s`.
    pub fn yaw_offset_by(mut self, delta_rad: f64, duration_s: f64) -> Self {
        Self::by(
            &mut self.traj.yaw_offset,
            self.cursor_s,
            delta_rad,
            duration_s,
        );
        self
    }

    /// Set the coordinated-bank gain (see [`Trajectory::bank_gain`]).
    pub fn bank_gain(mut self, gain: f64) -> Self {
        self.traj.bank_gain = gain;
        self
    }

    /// Give the initial flight-path angle and pitch offset directly (e.g. a multirotor that
    /// will climb vertically: path angle 90 deg, pitch offset -90 deg).
    pub fn initial_path(mut self, path_angle_rad: f64, pitch_offset_rad: f64) -> Self {
        self.traj.path_angle.initial = path_angle_rad;
        self.traj.pitch_offset.initial = pitch_offset_rad;
        self
    }

    /// Finish; the cursor position is not part of the trajectory.
    pub fn build(self) -> Trajectory {
        self.traj
    }
}

/// A trajectory and how long to simulate it.
#[derive(Clone, Debug, PartialEq)]
pub struct Scenario {
    pub trajectory: Trajectory,
    pub duration_s: f64,
}

/// Attitudes (roll, pitch, yaw in deg, cumulative: 405 is 45 after a full turn) of
/// [`Scenario::multi_position`]: the six faces up and down and six poses halfway between two
/// faces (x-y, y-z and x-z, both signs), which the accelerometer's cross-axis terms need.
/// Each move turns about a horizontal axis (roll moves about body x; pitch moves at roll 90
/// and 270 about body z, at roll 180 about body y), four of them a full turn more than the
/// pose change needs: the gyro's scale error shows in proportion to the angle turned.
pub const MULTI_POSITION_POSES_DEG: [(f64, f64, f64); 12] = [
    (0.0, 0.0, 0.0),
    (405.0, 0.0, 15.0),
    (450.0, 0.0, 30.0),
    (450.0, 405.0, 30.0),
    (450.0, 448.0, 30.0),
    (540.0, 405.0, 0.0),
    (540.0, 0.0, -20.0),
    (585.0, 0.0, -40.0),
    (630.0, 0.0, -60.0),
    (630.0, -405.0, -30.0),
    (630.0, -448.0, 0.0),
    (720.0, -405.0, 20.0),
];

impl Scenario {
    /// A multi-position calibration recording: the IMU rests `pose_s` in each attitude of
    /// [`MULTI_POSITION_POSES_DEG`] and turns from one to the next in `move_s`, at the default
    /// origin, never translating.
    pub fn multi_position(pose_s: f64, move_s: f64) -> Self {
        let mut b = Trajectory::builder(Origin::default(), 0.0);
        let mut yaw = 0.0;
        for (k, &(r, p, y)) in MULTI_POSITION_POSES_DEG.iter().enumerate() {
            if k > 0 {
                b = b
                    .roll_to(r * DEG, move_s)
                    .pitch_offset_to(p * DEG, move_s)
                    .yaw_offset_by((y - yaw) * DEG, move_s)
                    .wait(move_s);
                yaw = y;
            }
            b = b.wait(pose_s);
        }
        let duration_s = b.cursor_s();
        Scenario {
            trajectory: b.build(),
            duration_s,
        }
    }

    /// At rest, level, heading north at the default origin.
    pub fn static_(duration_s: f64) -> Self {
        Scenario {
            trajectory: Trajectory::stationary(Origin::default(), 0.0, 0.0, 0.0),
            duration_s,
        }
    }

    /// A car drive: 60 s static (for alignment), then a repeating block of about 140 s with
    /// acceleration to 12 m/s, a 90 deg right turn, a 3 deg hill up and down, a faster leg
    /// with a 120 deg left turn, an S-bend and a full stop, until `duration_s`. The car leans
    /// slightly out of turns.
    pub fn car(duration_s: f64) -> Self {
        let mut b = Trajectory::builder(Origin::default(), 30.0 * DEG)
            .bank_gain(-0.07)
            .wait(60.0);
        while b.cursor_s() < duration_s {
            b = b
                .speed_to(12.0, 8.0)
                .wait(18.0)
                .turn_by(90.0 * DEG, 10.0)
                .wait(20.0)
                .path_angle_to(3.0 * DEG, 4.0)
                .wait(14.0)
                .path_angle_to(-3.0 * DEG, 8.0)
                .wait(16.0)
                .path_angle_to(0.0, 4.0)
                .speed_to(18.0, 6.0)
                .wait(10.0)
                .turn_by(-120.0 * DEG, 15.0)
                .wait(20.0)
                .turn_by(45.0 * DEG, 5.0)
                .wait(5.0)
                .turn_by(-45.0 * DEG, 5.0)
                .wait(10.0)
                .speed_to(0.0, 9.0)
                .wait(19.0);
        }
        Scenario {
            trajectory: b.build(),
            duration_s,
        }
    }

    /// A multirotor flight: 30 s on the ground, a vertical climb to about 25 m, transition to
    /// 6 m/s forward flight nose-down, then repeating blocks of coordinated (banked) 90 deg
    /// turns, a climbing leg, a yaw excursion while translating and a 360 deg orbit, until
    /// `duration_s`.
    pub fn drone(duration_s: f64) -> Self {
        let mut b = Trajectory::builder(Origin::default(), 0.0)
            .bank_gain(1.0)
            .initial_path(90.0 * DEG, -90.0 * DEG)
            .wait(30.0)
            .speed_to(2.5, 3.0)
            .wait(10.0)
            .path_angle_to(0.0, 5.0)
            .pitch_offset_to(-4.0 * DEG, 5.0)
            .speed_to(6.0, 5.0)
            .wait(10.0);
        while b.cursor_s() < duration_s {
            b = b
                .turn_by(90.0 * DEG, 4.0)
                .wait(14.0)
                .path_angle_to(8.0 * DEG, 3.0)
                .wait(8.0)
                .path_angle_to(0.0, 3.0)
                .yaw_offset_by(45.0 * DEG, 3.0)
                .wait(8.0)
                .yaw_offset_by(-45.0 * DEG, 3.0)
                .turn_by(90.0 * DEG, 4.0)
                .wait(10.0)
                .turn_by(360.0 * DEG, 30.0)
                .wait(35.0)
                .turn_by(-90.0 * DEG, 4.0)
                .wait(10.0);
        }
        Scenario {
            trajectory: b.build(),
            duration_s,
        }
    }

    /// Move the start position.
    pub fn at(mut self, origin: Origin) -> Self {
        self.trajectory.origin = origin;
        self
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use navfuse_core::rotation::skew;

    /// Body rates and acceleration agree with finite differences of attitude and velocity.
    #[test]
    fn analytic_derivatives_match_finite_differences() {
        let mut scenarios = vec![Scenario::car(400.0), Scenario::drone(200.0)];
        for seed in [3, 1_000_003] {
            scenarios.push(Scenario::stop_and_go(600.0, seed));
            scenarios.push(Scenario::drone_seeded(300.0, seed));
        }
        for sc in scenarios {
            let tr = &sc.trajectory;
            let h = 1e-5;
            for i in 0..(sc.duration_s / 0.4937) as usize {
                let t = 0.5 + i as f64 * 0.4937;
                if t > sc.duration_s {
                    break;
                }
                let k = tr.kinematics(t);
                let kp = tr.kinematics(t + h);
                let km = tr.kinematics(t - h);
                let fd_a = (kp.v_n - km.v_n) / (2.0 * h);
                assert!((fd_a - k.a_n).norm() < 1e-7, "t {t}: {} vs {}", fd_a, k.a_n);
                // c_nb' = c_nb [omega_nb_b x]
                let dc = (kp.c_nb - km.c_nb) / (2.0 * h);
                let om = k.c_nb.transpose() * dc;
                let fd_w = Vector3::new(om[(2, 1)], om[(0, 2)], om[(1, 0)]);
                assert!(
                    (fd_w - k.omega_nb_b).norm() < 1e-8,
                    "t {t}: {} vs {}",
                    fd_w,
                    k.omega_nb_b
                );
                assert!((skew(&fd_w) - 0.5 * (om - om.transpose())).norm() < 1e-8);
                assert!((tr.velocity(t) - k.v_n).norm() < 1e-12);
            }
        }
    }

    #[test]
    fn drone_climbs_level_then_flies_nose_down() {
        let tr = Scenario::drone(120.0).trajectory;
        let k = tr.kinematics(36.0);
        assert!(k.pitch_rad.abs() < 1e-15, "pitch {}", k.pitch_rad);
        assert!(k.v_n.z < -2.0, "climbing: {}", k.v_n);
        let k = tr.kinematics(55.0);
        assert!((k.pitch_rad + 4.0 * DEG).abs() < 1e-12);
        assert!(k.v_n.z.abs() < 1e-12 && (k.v_n.norm() - 6.0).abs() < 1e-12);
    }
}
