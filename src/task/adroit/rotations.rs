//! The rotation conventions of the ADROIT reference tasks (gymnasium-robotics `rotations.py`,
//! mj_envs `quatmath.py`, both transforms3d-derived): Euler angles `[a, b, c]` (rad) in their
//! "xyz" rotating-frame convention, quaternions ordered (w, x, y, z), row-major 3 × 3 matrices.
//! The pen's target orientation and the hammer's observed Euler angles use exactly these
//! formulas; a library's Euler convention would give other numbers.

/// Machine epsilon of f64, the reference's `_FLOAT_EPS`.
const FLOAT_EPS: f64 = f64::EPSILON;
/// The reference's gimbal-lock threshold `_EPS4`.
const EPS4: f64 = 4.0 * FLOAT_EPS;

/// Quaternion (w, x, y, z) of Euler angles `[a, b, c]` (rad) in the reference convention.
pub fn euler_to_quat(euler: [f64; 3]) -> [f64; 4] {
    let (ai, aj, ak) = (euler[2] / 2.0, -euler[1] / 2.0, euler[0] / 2.0);
    let (si, sj, sk) = (ai.sin(), aj.sin(), ak.sin());
    let (ci, cj, ck) = (ai.cos(), aj.cos(), ak.cos());
    let (cc, cs) = (ci * ck, ci * sk);
    let (sc, ss) = (si * ck, si * sk);
    [
        cj * cc + sj * ss,
        cj * cs - sj * sc,
        -(cj * ss + sj * cc),
        cj * sc - sj * cs,
    ]
}

/// Rotation matrix (row-major) of a quaternion (w, x, y, z), normalized on the way; the
/// identity for a quaternion of (near) zero norm.
pub fn quat_to_mat(quat: [f64; 4]) -> [[f64; 3]; 3] {
    let [w, x, y, z] = quat;
    let norm_sq = w * w + x * x + y * y + z * z;
    if norm_sq <= FLOAT_EPS {
        return [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    }
    let s = 2.0 / norm_sq;
    let (xs, ys, zs) = (x * s, y * s, z * s);
    let (wx, wy, wz) = (w * xs, w * ys, w * zs);
    let (xx, xy, xz) = (x * xs, x * ys, x * zs);
    let (yy, yz, zz) = (y * ys, y * zs, z * zs);
    [
        [1.0 - (yy + zz), xy - wz, xz + wy],
        [xy + wz, 1.0 - (xx + zz), yz - wx],
        [xz - wy, yz + wx, 1.0 - (xx + yy)],
    ]
}

/// Euler angles `[a, b, c]` (rad) of a rotation matrix, the inverse of [`euler_to_quat`]
/// followed by [`quat_to_mat`] away from gimbal lock; at gimbal lock (`cos b ≤ 4 eps`) `a` is
/// set to 0, as the reference does.
pub fn mat_to_euler(mat: [[f64; 3]; 3]) -> [f64; 3] {
    let cy = (mat[2][2] * mat[2][2] + mat[1][2] * mat[1][2]).sqrt();
    if cy > EPS4 {
        [
            -mat[1][2].atan2(mat[2][2]),
            -(-mat[0][2]).atan2(cy),
            -mat[0][1].atan2(mat[0][0]),
        ]
    } else {
        [0.0, -(-mat[0][2]).atan2(cy), -(-mat[1][0]).atan2(mat[1][1])]
    }
}

/// Euler angles (rad) of a quaternion (w, x, y, z): [`mat_to_euler`] of [`quat_to_mat`].
pub fn quat_to_euler(quat: [f64; 4]) -> [f64; 3] {
    mat_to_euler(quat_to_mat(quat))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn euler_round_trips_away_from_gimbal_lock() {
        for euler in [[0.3, -0.7, 0.2], [-1.0, 1.0, 0.0], [0.9, 0.1, -2.5]] {
            let back = quat_to_euler(euler_to_quat(euler));
            for k in 0..3 {
                assert!((back[k] - euler[k]).abs() < 1e-12, "{euler:?} -> {back:?}");
            }
        }
    }

    /// Values printed by gymnasium-robotics 1.4.2's `rotations.euler2quat` / `quat2euler`.
    #[test]
    fn matches_the_reference_implementation() {
        let close = |a: &[f64], b: &[f64]| a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-14);
        assert!(close(
            &euler_to_quat([0.4, -0.3, 1.1]),
            &[
                0.8416666236221626,
                0.09091621275834291,
                -0.22753605014821535,
                0.4812056554334095
            ]
        ));
        assert!(close(
            &euler_to_quat([-0.8, 0.6, 0.0]),
            &[
                0.879923176281257,
                -0.3720255519422596,
                0.2721921352954314,
                -0.11508098899676866
            ]
        ));
        let q = [0.9, 0.1, -0.3, 0.2];
        let n = q.iter().map(|v: &f64| v * v).sum::<f64>().sqrt();
        assert!(close(
            &quat_to_euler(q.map(|v| v / n)),
            &[0.38050637711236485, -0.5542618344523281, 0.5467888408892473]
        ));
    }

    #[test]
    fn quaternions_are_unit_and_rotate_like_their_matrix() {
        let q = euler_to_quat([0.4, -0.3, 1.1]);
        let norm: f64 = q.iter().map(|v| v * v).sum();
        assert!((norm - 1.0).abs() < 1e-14);
        let m = quat_to_mat(q);
        // Orthonormal rows.
        for i in 0..3 {
            for j in 0..3 {
                let dot: f64 = (0..3).map(|k| m[i][k] * m[j][k]).sum();
                assert!((dot - if i == j { 1.0 } else { 0.0 }).abs() < 1e-14);
            }
        }
    }
}
