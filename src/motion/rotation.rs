//! Rotation maths for BVH motion, in f64.
//!
//! Conventions:
//! - Euler angles are in **degrees**, listed in the joint's channel order, and **intrinsic**:
//!   channels "Zrotation Xrotation Yrotation" with angles `[z, x, y]` mean
//!   `R = Rz(z) * Rx(x) * Ry(y)` (column vectors, `v_parent = R * v_child`).
//! - Rotation vectors (exponential map) are in **radians**: axis * angle.
//!
//! We do the decomposition ourselves (from the rotation matrix) rather than relying on glam's
//! Euler helpers, so that every one of the 6 Tait–Bryan orders is handled by one code path that is
//! tested against explicit matrix products.

use glam::{DMat3, DQuat, DVec3};
use std::f64::consts::PI;

/// A coordinate axis.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Axis {
    X,
    Y,
    Z,
}

impl Axis {
    /// 0 for X, 1 for Y, 2 for Z.
    pub fn index(self) -> usize {
        match self {
            Axis::X => 0,
            Axis::Y => 1,
            Axis::Z => 2,
        }
    }

    /// The unit vector along this axis.
    pub fn unit(self) -> DVec3 {
        match self {
            Axis::X => DVec3::X,
            Axis::Y => DVec3::Y,
            Axis::Z => DVec3::Z,
        }
    }

    /// "X", "Y" or "Z".
    pub fn name(self) -> &'static str {
        match self {
            Axis::X => "X",
            Axis::Y => "Y",
            Axis::Z => "Z",
        }
    }
}

/// True when `order` names three distinct axes (a Tait–Bryan order).
pub fn is_valid_order(order: [Axis; 3]) -> bool {
    order[0] != order[1] && order[1] != order[2] && order[0] != order[2]
}

/// The elementary rotation about `axis` by `angle_deg` degrees.
pub fn axis_quat(axis: Axis, angle_deg: f64) -> DQuat {
    DQuat::from_axis_angle(axis.unit(), angle_deg.to_radians())
}

/// Intrinsic Euler angles (degrees, in channel order) to a unit quaternion:
/// `R = R_{order[0]}(a[0]) * R_{order[1]}(a[1]) * R_{order[2]}(a[2])`.
///
/// `order` may repeat an axis (the product is still well defined), but [`quat_to_euler`] only
/// inverts Tait–Bryan orders (three distinct axes).
pub fn euler_to_quat(angles_deg: [f64; 3], order: [Axis; 3]) -> DQuat {
    let q = axis_quat(order[0], angles_deg[0])
        * axis_quat(order[1], angles_deg[1])
        * axis_quat(order[2], angles_deg[2]);
    q.normalize()
}

/// Element (row `r`, column `c`) of a glam (column-major) matrix.
#[inline]
fn el(m: &DMat3, r: usize, c: usize) -> f64 {
    m.col(c)[r]
}

/// Rotation matrix to intrinsic Euler angles (degrees, in `order`), the inverse of the product in
/// [`euler_to_quat`]. The middle angle lies in [-90, 90], the outer two in (-180, 180].
/// At gimbal lock (middle angle = ±90) the last angle is set to 0.
///
/// If `order` repeats an axis (not a Tait–Bryan order) this returns `[NaN; 3]`; callers get the
/// order from [`crate::motion::bvh::Bvh::rotation_order`], which only returns distinct axes.
pub fn mat_to_euler(m: &DMat3, order: [Axis; 3]) -> [f64; 3] {
    if !is_valid_order(order) {
        return [f64::NAN; 3];
    }
    let (i, j, k) = (order[0].index(), order[1].index(), order[2].index());
    // s = +1 for cyclic orders (XYZ, YZX, ZXY), -1 otherwise: e_i x e_j = s e_k.
    let s = if (j + 3 - i) % 3 == 1 { 1.0 } else { -1.0 };
    // R[i][k] = s * sin(b)
    let sb = (s * el(m, i, k)).clamp(-1.0, 1.0);
    let cb = (el(m, i, i).powi(2) + el(m, i, j).powi(2)).sqrt();
    let b = sb.atan2(cb);
    let (a, c);
    if cb > 1e-10 {
        a = (-s * el(m, j, k)).atan2(el(m, k, k));
        c = (-s * el(m, i, j)).atan2(el(m, i, i));
    } else {
        // Gimbal lock: R = Ri(a) Rj(b) with c = 0; column j of R is Ri(a) e_j.
        a = (s * el(m, k, j)).atan2(el(m, j, j));
        c = 0.0;
    }
    [a.to_degrees(), b.to_degrees(), c.to_degrees()]
}

/// Quaternion to intrinsic Euler angles (degrees, in `order`); see [`mat_to_euler`].
pub fn quat_to_euler(q: DQuat, order: [Axis; 3]) -> [f64; 3] {
    let m = DMat3::from_quat(q.normalize());
    mat_to_euler(&m, order)
}

/// Quaternion to rotation vector (radians). The quaternion is canonicalised first (w >= 0), so
/// the result has norm in [0, pi].
pub fn quat_to_expmap(q: DQuat) -> [f64; 3] {
    let mut q = q.normalize();
    if q.w < 0.0 {
        q = -q;
    }
    let v = DVec3::new(q.x, q.y, q.z);
    let s = v.length();
    if s < 1e-12 {
        // sin(theta/2) ~ theta/2
        let r = v * 2.0;
        return [r.x, r.y, r.z];
    }
    let angle = 2.0 * s.atan2(q.w);
    let r = v / s * angle;
    [r.x, r.y, r.z]
}

/// Rotation vector (radians, any norm) to unit quaternion.
pub fn expmap_to_quat(v: [f64; 3]) -> DQuat {
    let v = DVec3::from_array(v);
    let theta = v.length();
    if !theta.is_finite() {
        return DQuat::IDENTITY;
    }
    if theta < 1e-12 {
        let h = v * 0.5;
        return DQuat::from_xyzw(h.x, h.y, h.z, 1.0).normalize();
    }
    DQuat::from_axis_angle(v / theta, theta)
}

/// Euler angles (degrees, `order`) to a rotation vector (radians, norm <= pi).
pub fn euler_to_expmap(angles_deg: [f64; 3], order: [Axis; 3]) -> [f64; 3] {
    quat_to_expmap(euler_to_quat(angles_deg, order))
}

/// Rotation vector (radians) to Euler angles (degrees, `order`).
pub fn expmap_to_euler(v: [f64; 3], order: [Axis; 3]) -> [f64; 3] {
    quat_to_euler(expmap_to_quat(v), order)
}

/// The representative of the rotation `v` (radians) closest to `prev`, among
/// `v/|v| * (|v| + 2*pi*n)` for integer n (negative n flips the axis: e.g. n = -1 gives
/// angle `2*pi - |v|` about `-v/|v|`).
pub fn closest_equivalent_expmap(v: [f64; 3], prev: [f64; 3]) -> [f64; 3] {
    let vv = DVec3::from_array(v);
    let pv = DVec3::from_array(prev);
    let theta = vv.length();
    let two_pi = 2.0 * PI;
    if !theta.is_finite() || !pv.is_finite() {
        return v;
    }
    if theta < 1e-12 {
        // Identity: the candidates are u * 2*pi*n for any unit u; the closest to prev lies along prev.
        let pl = pv.length();
        let n = (pl / two_pi).round();
        if n == 0.0 || pl < 1e-12 {
            return v;
        }
        let r = pv / pl * (two_pi * n);
        return [r.x, r.y, r.z];
    }
    let axis = vv / theta;
    let p = pv.dot(axis);
    let n = ((p - theta) / two_pi).round();
    let r = axis * (theta + two_pi * n);
    [r.x, r.y, r.z]
}

/// Unroll a sequence of rotation vectors in place so that consecutive frames do not jump between
/// equivalent representations: each frame after the first is replaced by its equivalent
/// representative (see [`closest_equivalent_expmap`]) closest to the (already unrolled) previous
/// frame. The rotations are unchanged.
pub fn unroll_expmaps(seq: &mut [[f64; 3]]) {
    for t in 1..seq.len() {
        let prev = seq[t - 1];
        seq[t] = closest_equivalent_expmap(seq[t], prev);
    }
}

/// Mirror intrinsic Euler angles across the YZ plane (X axis reflected): the X angle is kept and
/// the Y and Z angles are negated, whatever the order. (Conjugating by diag(-1, 1, 1) leaves Rx
/// unchanged and inverts Ry and Rz, factor by factor.)
pub fn mirror_euler(angles_deg: [f64; 3], order: [Axis; 3]) -> [f64; 3] {
    let mut out = angles_deg;
    for (a, ax) in out.iter_mut().zip(order) {
        if ax != Axis::X {
            *a = -*a;
        }
    }
    out
}

/// Mirror a rotation across the YZ plane: `M R M` with `M = diag(-1, 1, 1)`.
pub fn mirror_quat(q: DQuat) -> DQuat {
    DQuat::from_xyzw(q.x, -q.y, -q.z, q.w)
}

/// The angle (degrees) of the relative rotation between `a` and `b`, in [0, 180].
pub fn rotation_distance_deg(a: DQuat, b: DQuat) -> f64 {
    let d = a.normalize().dot(b.normalize()).abs().min(1.0);
    // angle = 2*acos(|dot|); use atan2 form for accuracy near 0.
    let rel = a.normalize().conjugate() * b.normalize();
    let v = DVec3::new(rel.x, rel.y, rel.z).length();
    let ang = 2.0 * v.atan2(d);
    ang.to_degrees()
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::EulerRot;

    const ORDERS: [[Axis; 3]; 6] = [
        [Axis::X, Axis::Y, Axis::Z],
        [Axis::X, Axis::Z, Axis::Y],
        [Axis::Y, Axis::X, Axis::Z],
        [Axis::Y, Axis::Z, Axis::X],
        [Axis::Z, Axis::X, Axis::Y],
        [Axis::Z, Axis::Y, Axis::X],
    ];

    fn explicit(axis: Axis, deg: f64) -> DMat3 {
        let (s, c) = deg.to_radians().sin_cos();
        // Rows written out; DMat3::from_cols takes columns, so transpose the row form.
        let rows = match axis {
            Axis::X => [[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]],
            Axis::Y => [[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]],
            Axis::Z => [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]],
        };
        DMat3::from_cols_array_2d(&rows).transpose()
    }

    fn max_diff(a: &DMat3, b: &DMat3) -> f64 {
        (0..3)
            .flat_map(|r| (0..3).map(move |c| (r, c)))
            .map(|(r, c)| (el(a, r, c) - el(b, r, c)).abs())
            .fold(0.0, f64::max)
    }

    fn glam_rot(order: [Axis; 3]) -> EulerRot {
        match order {
            [Axis::X, Axis::Y, Axis::Z] => EulerRot::XYZ,
            [Axis::X, Axis::Z, Axis::Y] => EulerRot::XZY,
            [Axis::Y, Axis::X, Axis::Z] => EulerRot::YXZ,
            [Axis::Y, Axis::Z, Axis::X] => EulerRot::YZX,
            [Axis::Z, Axis::X, Axis::Y] => EulerRot::ZXY,
            _ => EulerRot::ZYX,
        }
    }

    #[test]
    fn six_orders_match_explicit_products_and_invert() {
        let samples = [
            [10.0, 20.0, 30.0],
            [-170.0, 45.0, 120.0],
            [89.0, -89.5, 3.0],
            [0.0, 90.0, 0.0],
            [33.0, -90.0, 12.0],
            [179.9, 0.1, -179.9],
        ];
        for order in ORDERS {
            for a in samples {
                let m =
                    explicit(order[0], a[0]) * explicit(order[1], a[1]) * explicit(order[2], a[2]);
                let q = euler_to_quat(a, order);
                assert!(
                    max_diff(&DMat3::from_quat(q), &m) < 1e-12,
                    "{order:?} {a:?}"
                );
                // glam's intrinsic EulerRot agrees with the explicit product.
                let g = DQuat::from_euler(
                    glam_rot(order),
                    a[0].to_radians(),
                    a[1].to_radians(),
                    a[2].to_radians(),
                );
                assert!(
                    max_diff(&DMat3::from_quat(g), &m) < 1e-12,
                    "glam {order:?} {a:?}"
                );
                let back = quat_to_euler(q, order);
                let q2 = euler_to_quat(back, order);
                assert!(
                    rotation_distance_deg(q, q2) < 1e-6,
                    "{order:?} {a:?} -> {back:?}"
                );
            }
        }
    }

    #[test]
    fn expmap_roundtrip_and_canonical() {
        for order in ORDERS {
            for a in [
                [10.0, 20.0, 30.0],
                [-170.0, 80.0, 170.0],
                [0.0, 0.0, 0.0],
                [180.0, 0.0, 0.0],
            ] {
                let q = euler_to_quat(a, order);
                let v = quat_to_expmap(q);
                assert!(DVec3::from_array(v).length() <= PI + 1e-12);
                assert!(rotation_distance_deg(q, expmap_to_quat(v)) < 1e-9);
                assert!(rotation_distance_deg(q, -q) < 1e-9);
            }
        }
    }

    #[test]
    fn unroll_picks_closest() {
        // Rotation about Z going 170 -> 190 degrees: canonical form flips at 180.
        let mut seq: Vec<[f64; 3]> = (0..5)
            .map(|i| quat_to_expmap(axis_quat(Axis::Z, 170.0 + 5.0 * i as f64)))
            .collect();
        assert!(seq[4][2] < 0.0);
        unroll_expmaps(&mut seq);
        for w in seq.windows(2) {
            let d = DVec3::from_array(w[1]) - DVec3::from_array(w[0]);
            assert!(d.length() < 0.1, "{w:?}");
        }
        assert!((seq[4][2] - 190f64.to_radians()).abs() < 1e-9);
    }

    #[test]
    fn mirror_euler_matches_conjugation() {
        for order in ORDERS {
            let a = [12.0, -34.0, 56.0];
            let m = mirror_euler(a, order);
            let q1 = euler_to_quat(m, order);
            let q2 = mirror_quat(euler_to_quat(a, order));
            assert!(rotation_distance_deg(q1, q2) < 1e-9);
        }
    }
}
