//! Known-answer tests: predict/update cycles of both filters worked out by hand (exact
//! fractions in the comments). Every number is a short dyadic or small-denominator fraction,
//! so f64 reproduces it to the last few ulps.

use nalgebra::{Matrix2, Matrix3, Vector2, Vector3};
use navfuse_baseline::{SeedKf3, SpeedKf2};

const TOL: f64 = 1e-12;

fn close3(got: &Matrix3<f64>, want: [[f64; 3]; 3], what: &str) {
    for i in 0..3 {
        for j in 0..3 {
            assert!(
                (got[(i, j)] - want[i][j]).abs() < TOL,
                "{what}[{i}][{j}] = {}, want {}\n{got}",
                got[(i, j)],
                want[i][j]
            );
        }
    }
}

fn close2(got: &Matrix2<f64>, want: [[f64; 2]; 2], what: &str) {
    for i in 0..2 {
        for j in 0..2 {
            assert!(
                (got[(i, j)] - want[i][j]).abs() < TOL,
                "{what}[{i}][{j}] = {}, want {}\n{got}",
                got[(i, j)],
                want[i][j]
            );
        }
    }
}

fn close(got: f64, want: f64, what: &str) {
    assert!((got - want).abs() < TOL, "{what} = {got}, want {want}");
}

/// 3-state filter, x0 = 0, P0 = I, Q = 0, R = 1.
///
/// Cycle 1, dt = 1, z = 1.
///   F = [[1, 1, 1/2], [0, 1, 1], [0, 0, 1]]; x- = F 0 = 0.
///   P- = F I F^T = F F^T, entry (i, j) = row_i(F) . row_j(F):
///     r0.r0 = 1 + 1 + 1/4 = 9/4, r0.r1 = 1 + 1/2 = 3/2, r0.r2 = 1/2,
///     r1.r1 = 2, r1.r2 = 1, r2.r2 = 1
///     P- = [[9/4, 3/2, 1/2], [3/2, 2, 1], [1/2, 1, 1]].
///   S = P-[2][2] + R = 2; K = P- col 2 / S = [1/4, 1/2, 1/2]; y = 1 - 0 = 1.
///   x+ = [1/4, 1/2, 1/2].
///   P+ = P- - K (row 2 of P-) = P- - K [1/2, 1, 1]:
///     row 0: [9/4 - 1/8, 3/2 - 1/4, 1/2 - 1/4] = [17/8, 5/4, 1/4]
///     row 1: [3/2 - 1/4, 2 - 1/2, 1 - 1/2]     = [5/4, 3/2, 1/2]
///     row 2: [1/2 - 1/4, 1 - 1/2, 1 - 1/2]     = [1/4, 1/2, 1/2]
///
/// Cycle 2, dt = 1, z = 2.
///   x- = F x+ = [1/4 + 1/2 + 1/4, 1/2 + 1/2, 1/2] = [1, 1, 1/2].
///   F P+ (row i of F times P+):
///     row 0: [17/8 + 5/4 + 1/8, 5/4 + 3/2 + 1/4, 1/4 + 1/2 + 1/4] = [7/2, 3, 1]
///     row 1: [5/4 + 1/4, 3/2 + 1/2, 1/2 + 1/2]                    = [3/2, 2, 1]
///     row 2: [1/4, 1/2, 1/2]
///   P- = (F P+) F^T, entry (i, j) = row_i(F P+) . row_j(F):
///     (0,0) = 7/2 + 3 + 1/2 = 7, (0,1) = 3 + 1 = 4, (0,2) = 1,
///     (1,1) = 2 + 1 = 3, (1,2) = 1, (2,2) = 1/2
///     P- = [[7, 4, 1], [4, 3, 1], [1, 1, 1/2]].
///   S = 1/2 + 1 = 3/2; K = [1, 1, 1/2] / (3/2) = [2/3, 2/3, 1/3]; y = 2 - 1/2 = 3/2.
///   x+ = [1 + 1, 1 + 1, 1/2 + 1/2] = [2, 2, 1].
///   P+ = P- - K [1, 1, 1/2]:
///     row 0: [7 - 2/3, 4 - 2/3, 1 - 1/3]       = [19/3, 10/3, 2/3]
///     row 1: [4 - 2/3, 3 - 2/3, 1 - 1/3]       = [10/3, 7/3, 2/3]
///     row 2: [1 - 1/3, 1 - 1/3, 1/2 - 1/6]     = [2/3, 2/3, 1/3]
///
/// Cycle 3, dt = 1/2, z = 2.
///   F = [[1, 1/2, 1/8], [0, 1, 1/2], [0, 0, 1]].
///   x- = [2 + 1 + 1/8, 2 + 1/2, 1] = [25/8, 5/2, 1].
///   F P+:
///     row 0: [19/3 + 5/3 + 1/12, 10/3 + 7/6 + 1/12, 2/3 + 1/3 + 1/24] = [97/12, 55/12, 25/24]
///     row 1: [10/3 + 1/3, 7/3 + 1/3, 2/3 + 1/6]                       = [11/3, 8/3, 5/6]
///     row 2: [2/3, 2/3, 1/3]
///   P- = (F P+) F^T:
///     (0,0) = 97/12 + 55/24 + 25/192 = (1552 + 440 + 25)/192 = 2017/192
///     (0,1) = 55/12 + 25/48 = 245/48,  (0,2) = 25/24
///     (1,1) = 8/3 + 5/12 = 37/12,      (1,2) = 5/6,     (2,2) = 1/3
///   S = 1/3 + 1 = 4/3; K = [25/24, 5/6, 1/3] * 3/4 = [25/32, 5/8, 1/4]; y = 2 - 1 = 1.
///   x+ = [25/8 + 25/32, 5/2 + 5/8, 1 + 1/4] = [125/32, 25/8, 5/4].
///   P+ = P- - K [25/24, 5/6, 1/3]:
///     (0,0) = 2017/192 - 625/768 = (8068 - 625)/768 = 7443/768 = 2481/256
///     (0,1) = 245/48 - 125/192 = 855/192 = 285/64,  (0,2) = 25/24 - 25/96 = 25/32
///     (1,1) = 37/12 - 25/48 = 123/48 = 41/16,       (1,2) = 5/6 - 5/24 = 5/8
///     (2,2) = 1/3 - 1/12 = 1/4
#[test]
fn seed_kf3_three_cycles_by_hand() {
    let mut kf = SeedKf3::new(Vector3::zeros(), Matrix3::identity(), Matrix3::zeros(), 1.0);

    kf.predict(1.0).expect("predict 1");
    close3(
        kf.covariance(),
        [[9.0 / 4.0, 1.5, 0.5], [1.5, 2.0, 1.0], [0.5, 1.0, 1.0]],
        "P-1",
    );
    let inn = kf.update(1.0).expect("update 1");
    close(inn.innovation, 1.0, "y1");
    close(inn.innovation_var, 2.0, "S1");
    close(inn.test_ratio, 0.5, "y1^2/S1");
    assert_eq!(*kf.state(), Vector3::new(0.25, 0.5, 0.5));
    close3(
        kf.covariance(),
        [[17.0 / 8.0, 1.25, 0.25], [1.25, 1.5, 0.5], [0.25, 0.5, 0.5]],
        "P+1",
    );

    kf.predict(1.0).expect("predict 2");
    assert_eq!(*kf.state(), Vector3::new(1.0, 1.0, 0.5));
    close3(
        kf.covariance(),
        [[7.0, 4.0, 1.0], [4.0, 3.0, 1.0], [1.0, 1.0, 0.5]],
        "P-2",
    );
    let inn = kf.update(2.0).expect("update 2");
    close(inn.innovation, 1.5, "y2");
    close(inn.innovation_var, 1.5, "S2");
    close(kf.distance_m(), 2.0, "d+2");
    close(kf.velocity_mps(), 2.0, "v+2");
    close(kf.accel_mps2(), 1.0, "a+2");
    close3(
        kf.covariance(),
        [
            [19.0 / 3.0, 10.0 / 3.0, 2.0 / 3.0],
            [10.0 / 3.0, 7.0 / 3.0, 2.0 / 3.0],
            [2.0 / 3.0, 2.0 / 3.0, 1.0 / 3.0],
        ],
        "P+2",
    );

    kf.predict(0.5).expect("predict 3");
    close(kf.distance_m(), 25.0 / 8.0, "d-3");
    close(kf.velocity_mps(), 2.5, "v-3");
    close(kf.accel_mps2(), 1.0, "a-3");
    close3(
        kf.covariance(),
        [
            [2017.0 / 192.0, 245.0 / 48.0, 25.0 / 24.0],
            [245.0 / 48.0, 37.0 / 12.0, 5.0 / 6.0],
            [25.0 / 24.0, 5.0 / 6.0, 1.0 / 3.0],
        ],
        "P-3",
    );
    let inn = kf.update(2.0).expect("update 3");
    close(inn.innovation, 1.0, "y3");
    close(inn.innovation_var, 4.0 / 3.0, "S3");
    close(kf.distance_m(), 125.0 / 32.0, "d+3");
    close(kf.velocity_mps(), 25.0 / 8.0, "v+3");
    close(kf.accel_mps2(), 1.25, "a+3");
    close3(
        kf.covariance(),
        [
            [2481.0 / 256.0, 285.0 / 64.0, 25.0 / 32.0],
            [285.0 / 64.0, 41.0 / 16.0, 5.0 / 8.0],
            [25.0 / 32.0, 5.0 / 8.0, 0.25],
        ],
        "P+3",
    );
}

/// 3-state filter with process noise, x0 = 0, P0 = I, Q = I/2, R = 1, dt = 1.
///
/// Cycle 1, z = 1: P- = F F^T + I/2 = [[11/4, 3/2, 1/2], [3/2, 5/2, 1], [1/2, 1, 3/2]].
///   S = 3/2 + 1 = 5/2; K = [1/2, 1, 3/2] / (5/2) = [1/5, 2/5, 3/5]; y = 1.
///   x+ = [1/5, 2/5, 3/5].
///   P+ = P- - K [1/2, 1, 3/2]:
///     row 0: [11/4 - 1/10, 3/2 - 1/5, 1/2 - 3/10] = [53/20, 13/10, 1/5]
///     row 1: [3/2 - 1/5, 5/2 - 2/5, 1 - 3/5]      = [13/10, 21/10, 2/5]
///     row 2: [1/2 - 3/10, 1 - 3/5, 3/2 - 9/10]    = [1/5, 2/5, 3/5]
#[test]
fn seed_kf3_process_noise_is_added_once_per_step() {
    let mut kf = SeedKf3::new(
        Vector3::zeros(),
        Matrix3::identity(),
        Matrix3::identity() * 0.5,
        1.0,
    );
    kf.predict(1.0).expect("predict");
    close3(
        kf.covariance(),
        [[11.0 / 4.0, 1.5, 0.5], [1.5, 2.5, 1.0], [0.5, 1.0, 1.5]],
        "P-1",
    );
    let inn = kf.update(1.0).expect("update");
    close(inn.innovation_var, 2.5, "S1");
    close(kf.distance_m(), 0.2, "d+1");
    close(kf.velocity_mps(), 0.4, "v+1");
    close(kf.accel_mps2(), 0.6, "a+1");
    close3(
        kf.covariance(),
        [[53.0 / 20.0, 1.3, 0.2], [1.3, 2.1, 0.4], [0.2, 0.4, 0.6]],
        "P+1",
    );
}

/// 2-state filter, x0 = 0, P0 = I, Q = I, R = 1, dt = 1; F = [[1, 1], [0, 1]].
///
/// Cycle 1, z = 2.
///   x- = 0. F P F^T = F F^T = [[1 + 1, 1], [1, 1]] = [[2, 1], [1, 1]];
///   P- = [[2, 1], [1, 1]] + I = [[3, 1], [1, 2]].
///   S = 2 + 1 = 3; K = [1, 2] / 3 = [1/3, 2/3]; y = 2.
///   x+ = [2/3, 4/3].
///   P+ = P- - K [1, 2] = [[3 - 1/3, 1 - 2/3], [1 - 2/3, 2 - 4/3]] = [[8/3, 1/3], [1/3, 2/3]].
///
/// Cycle 2, z = 4.
///   x- = [2/3 + 4/3, 4/3] = [2, 4/3].
///   F P+ F^T = [[a + 2b + c, b + c], [b + c, c]] with a = 8/3, b = 1/3, c = 2/3
///            = [[4, 1], [1, 2/3]];  P- = [[5, 1], [1, 5/3]].
///   S = 5/3 + 1 = 8/3; K = [1, 5/3] / (8/3) = [3/8, 5/8]; y = 4 - 4/3 = 8/3.
///   x+ = [2 + 1, 4/3 + 5/3] = [3, 3].
///   P+ = P- - K [1, 5/3] = [[5 - 3/8, 1 - 5/8], [1 - 5/8, 5/3 - 25/24]]
///      = [[37/8, 3/8], [3/8, 5/8]].
///
/// Cycle 3, z = 4.
///   x- = [3 + 3, 3] = [6, 3].
///   F P+ F^T with a = 37/8, b = 3/8, c = 5/8: [[37/8 + 6/8 + 5/8, 3/8 + 5/8], [1, 5/8]]
///            = [[6, 1], [1, 5/8]];
///   P- = [[7, 1], [1, 13/8]].
///   S = 13/8 + 1 = 21/8; K = [1, 13/8] * 8/21 = [8/21, 13/21]; y = 4 - 3 = 1.
///   x+ = [6 + 8/21, 3 + 13/21] = [134/21, 76/21].
///   P+ = P- - K [1, 13/8] = [[7 - 8/21, 1 - 13/21], [1 - 13/21, 13/8 - 169/168]]
///      = [[139/21, 8/21], [8/21, 13/21]].
#[test]
fn speed_kf2_three_cycles_by_hand() {
    let mut kf = SpeedKf2::new(
        Vector2::zeros(),
        Matrix2::identity(),
        Matrix2::identity(),
        1.0,
    );

    kf.predict(1.0).expect("predict 1");
    close2(kf.covariance(), [[3.0, 1.0], [1.0, 2.0]], "P-1");
    let inn = kf.update(2.0).expect("update 1");
    close(inn.innovation, 2.0, "y1");
    close(inn.innovation_var, 3.0, "S1");
    close(kf.distance_m(), 2.0 / 3.0, "d+1");
    close(kf.speed_mps(), 4.0 / 3.0, "s+1");
    close2(
        kf.covariance(),
        [[8.0 / 3.0, 1.0 / 3.0], [1.0 / 3.0, 2.0 / 3.0]],
        "P+1",
    );

    kf.predict(1.0).expect("predict 2");
    close(kf.distance_m(), 2.0, "d-2");
    close(kf.speed_mps(), 4.0 / 3.0, "s-2");
    close2(kf.covariance(), [[5.0, 1.0], [1.0, 5.0 / 3.0]], "P-2");
    let inn = kf.update(4.0).expect("update 2");
    close(inn.innovation, 8.0 / 3.0, "y2");
    close(inn.innovation_var, 8.0 / 3.0, "S2");
    close(kf.distance_m(), 3.0, "d+2");
    close(kf.speed_mps(), 3.0, "s+2");
    close2(
        kf.covariance(),
        [[37.0 / 8.0, 3.0 / 8.0], [3.0 / 8.0, 5.0 / 8.0]],
        "P+2",
    );

    kf.predict(1.0).expect("predict 3");
    assert_eq!(*kf.state(), Vector2::new(6.0, 3.0));
    close2(kf.covariance(), [[7.0, 1.0], [1.0, 13.0 / 8.0]], "P-3");
    let inn = kf.update(4.0).expect("update 3");
    close(inn.innovation, 1.0, "y3");
    close(inn.innovation_var, 21.0 / 8.0, "S3");
    close(kf.distance_m(), 134.0 / 21.0, "d+3");
    close(kf.speed_mps(), 76.0 / 21.0, "s+3");
    close2(
        kf.covariance(),
        [[139.0 / 21.0, 8.0 / 21.0], [8.0 / 21.0, 13.0 / 21.0]],
        "P+3",
    );
}

#[test]
fn transition_matrices_are_the_studys() {
    let f = SeedKf3::transition(0.2);
    close3(
        &f,
        [[1.0, 0.2, 0.02], [0.0, 1.0, 0.2], [0.0, 0.0, 1.0]],
        "F3",
    );
    close2(&SpeedKf2::transition(0.2), [[1.0, 0.2], [0.0, 1.0]], "F2");
}
