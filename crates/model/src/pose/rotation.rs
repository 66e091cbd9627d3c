//! Rotations as axis-angle vectors (axis times angle, radians) and matrices, for the pose
//! (`super`), through glam's quaternions.

use glam::{DMat3, DQuat, DVec3};

/// The rotation of axis-angle `w` (its axis times its angle, radians).
pub fn rotation_matrix(w: [f64; 3]) -> DMat3 {
    DMat3::from_quat(DQuat::from_scaled_axis(DVec3::from(w)))
}

/// The axis-angle of rotation `r` (angle in [0, pi]).
pub fn rotation_vector(r: &DMat3) -> [f64; 3] {
    let q = DQuat::from_mat3(r);
    // q and -q are one rotation; the one with w >= 0 has the angle at most pi.
    let q = if q.w < 0.0 { -q } else { q };
    q.to_scaled_axis().to_array()
}
