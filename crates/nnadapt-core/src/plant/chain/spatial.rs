//! Spatial (6-D) algebra in Featherstone's convention, body coordinates:
//! a motion vector is (ω, v) — angular velocity and the velocity of the
//! point at the frame's origin — and a force vector is (n, f), moment about
//! the origin and force. Vectors are pairs of `Vector3` (no 6 × 6 matrices
//! on the hot path: the block forms below cost a fraction of them).

use nalgebra::{Matrix3, Vector3};

pub type V3 = Vector3<f64>;
pub type M3 = Matrix3<f64>;

/// A 6-D motion or force vector as its two 3-D halves.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Sv {
    pub ang: V3,
    pub lin: V3,
}

impl Sv {
    pub const ZERO: Sv = Sv { ang: V3::new(0.0, 0.0, 0.0), lin: V3::new(0.0, 0.0, 0.0) };

    #[inline(always)]
    pub fn new(ang: V3, lin: V3) -> Self {
        Self { ang, lin }
    }
    #[inline(always)]
    pub fn dot(&self, o: &Sv) -> f64 {
        self.ang.dot(&o.ang) + self.lin.dot(&o.lin)
    }
    #[inline(always)]
    pub fn scale(&self, k: f64) -> Sv {
        Sv::new(self.ang * k, self.lin * k)
    }
    /// Motion cross product v ×ₘ m.
    #[inline(always)]
    pub fn cross_motion(&self, m: &Sv) -> Sv {
        Sv::new(self.ang.cross(&m.ang), self.ang.cross(&m.lin) + self.lin.cross(&m.ang))
    }
    /// Force cross product v ×f f.
    #[inline(always)]
    pub fn cross_force(&self, f: &Sv) -> Sv {
        Sv::new(self.ang.cross(&f.ang) + self.lin.cross(&f.lin), self.ang.cross(&f.lin))
    }
}

impl core::ops::Add for Sv {
    type Output = Sv;
    #[inline(always)]
    fn add(self, o: Sv) -> Sv {
        Sv::new(self.ang + o.ang, self.lin + o.lin)
    }
}
impl core::ops::Sub for Sv {
    type Output = Sv;
    #[inline(always)]
    fn sub(self, o: Sv) -> Sv {
        Sv::new(self.ang - o.ang, self.lin - o.lin)
    }
}
impl core::ops::AddAssign for Sv {
    #[inline(always)]
    fn add_assign(&mut self, o: Sv) {
        self.ang += o.ang;
        self.lin += o.lin;
    }
}

/// The skew matrix [x]× with [x]× y = x × y.
#[inline(always)]
pub fn skew(x: &V3) -> M3 {
    M3::new(0.0, -x.z, x.y, x.z, 0.0, -x.x, -x.y, x.x, 0.0)
}

/// Rotation by `angle` about the unit vector `axis` (Rodrigues).
#[inline(always)]
pub fn axis_angle(axis: &V3, angle: f64) -> M3 {
    let (s, c) = angle.sin_cos();
    let k = skew(axis);
    M3::identity() + k * s + k * k * (1.0 - c)
}

/// URDF's fixed-axis roll–pitch–yaw: R = Rz(yaw) Ry(pitch) Rx(roll).
pub fn rpy(r: [f64; 3]) -> M3 {
    let x = V3::x();
    let y = V3::y();
    let z = V3::z();
    axis_angle(&z, r[2]) * axis_angle(&y, r[1]) * axis_angle(&x, r[0])
}

/// The rotation of the quaternion [w, x, y, z] (any non-zero length: scaled to unit length).
pub fn quat(q: [f64; 4]) -> M3 {
    // Scaled by the largest component first: the squared length of 1e200s would overflow.
    let big = q.iter().fold(0.0_f64, |m, a| m.max(a.abs()));
    let [w, x, y, z] = q.map(|v| v / big);
    let s = 2.0 / (w * w + x * x + y * y + z * z);
    M3::new(
        1.0 - s * (y * y + z * z), s * (x * y - z * w), s * (x * z + y * w),
        s * (x * y + z * w), 1.0 - s * (x * x + z * z), s * (y * z - x * w),
        s * (x * z - y * w), s * (y * z + x * w), 1.0 - s * (x * x + y * y),
    )
}

/// A rigid motion from a parent frame to a child frame: the child's origin
/// at `r` and its axes `Eᵀ` (columns), both in parent coordinates.
/// (Featherstone's X = rot(E) xlt(r).)
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Xform {
    pub e: M3,
    pub r: V3,
}

impl Default for Xform {
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl Xform {
    pub const IDENTITY: Xform = Xform {
        e: M3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0),
        r: V3::new(0.0, 0.0, 0.0),
    };

    /// From the child's pose in the parent: rotation `rot` (child axes in parent coordinates) and origin `pos`.
    #[inline(always)]
    pub fn from_pose(rot: &M3, pos: &V3) -> Self {
        Self { e: rot.transpose(), r: *pos }
    }
    /// The child's axes in parent coordinates.
    #[inline(always)]
    pub fn rot(&self) -> M3 {
        self.e.transpose()
    }
    /// `self` then `next` (parent → self's child → next's child).
    pub fn then(&self, next: &Xform) -> Xform {
        // Poses compose: R = R1 R2, p = p1 + R1 p2.
        let r1 = self.rot();
        Xform::from_pose(&(r1 * next.rot()), &(self.r + r1 * next.r))
    }
    /// A motion vector in parent coordinates, seen in the child's.
    #[inline(always)]
    pub fn apply_motion(&self, m: &Sv) -> Sv {
        Sv::new(self.e * m.ang, self.e * (m.lin - self.r.cross(&m.ang)))
    }
    /// A force in child coordinates, seen in the parent's (Xᵀ f).
    #[inline(always)]
    pub fn force_to_parent(&self, f: &Sv) -> Sv {
        let n = self.e.tr_mul(&f.ang);
        let fl = self.e.tr_mul(&f.lin);
        Sv::new(n + self.r.cross(&fl), fl)
    }
}

/// A spatial rigid-body inertia about the frame's origin: mass m, first
/// moment h = m c, rotational inertia Ī about the origin. Linear in these
/// ten numbers (the standard inertial parameters).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidInertia {
    pub m: f64,
    pub h: V3,
    pub i: M3,
}

impl RigidInertia {
    pub const ZERO: RigidInertia = RigidInertia { m: 0.0, h: V3::new(0.0, 0.0, 0.0), i: M3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0) };

    /// From mass, centre of mass `c` and the inertia `ic` about the centre of mass (same frame).
    pub fn from_com(m: f64, c: &V3, ic: &M3) -> Self {
        let cx = skew(c);
        Self { m, h: c * m, i: ic - cx * cx * m }
    }
    /// A point mass at `c`.
    pub fn point(m: f64, c: &V3) -> Self {
        Self::from_com(m, c, &M3::zeros())
    }
    /// The inertia times a motion vector: a momentum (force-like).
    #[inline(always)]
    pub fn mul(&self, v: &Sv) -> Sv {
        Sv::new(self.i * v.ang + self.h.cross(&v.lin), v.lin * self.m - self.h.cross(&v.ang))
    }
    pub fn add(&self, o: &RigidInertia) -> RigidInertia {
        RigidInertia { m: self.m + o.m, h: self.h + o.h, i: self.i + o.i }
    }
    /// This body (given in a child frame) seen in the parent frame of `x`.
    pub fn to_parent(&self, x: &Xform) -> RigidInertia {
        // Ī about the parent origin: rotate, then shift by p: Σm(|x+p|² − (x+p)(x+p)ᵀ).
        let rot = x.rot();
        let h = rot * self.h;
        let i = rot * self.i * rot.transpose();
        let p = x.r;
        let px = skew(&p);
        let hx = skew(&h);
        RigidInertia { m: self.m, h: h + p * self.m, i: i - (px * hx + hx * px) - px * px * self.m }
    }
    /// The ten parameters in Pinocchio's order: m, h_x, h_y, h_z, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz
    /// (Ī about the body origin).
    pub fn params(&self) -> [f64; 10] {
        let i = &self.i;
        [self.m, self.h.x, self.h.y, self.h.z, i[(0, 0)], i[(0, 1)], i[(1, 1)], i[(0, 2)], i[(1, 2)], i[(2, 2)]]
    }
}

/// A general symmetric spatial inertia [[A, B], [Bᵀ, C]] (the articulated-body inertia of ABA).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inertia6 {
    pub a: M3,
    pub b: M3,
    pub c: M3,
}

impl Default for Inertia6 {
    fn default() -> Self {
        Self { a: M3::zeros(), b: M3::zeros(), c: M3::zeros() }
    }
}

impl Inertia6 {
    #[inline(always)]
    pub fn from_rigid(r: &RigidInertia) -> Self {
        Self { a: r.i, b: skew(&r.h), c: M3::identity() * r.m }
    }
    #[inline(always)]
    pub fn mul(&self, v: &Sv) -> Sv {
        Sv::new(self.a * v.ang + self.b * v.lin, self.b.tr_mul(&v.ang) + self.c * v.lin)
    }
    /// self − u uᵀ / d.
    #[inline(always)]
    pub fn sub_outer(&mut self, u: &Sv, d: f64) {
        let k = 1.0 / d;
        self.a -= u.ang * u.ang.transpose() * k;
        self.b -= u.ang * u.lin.transpose() * k;
        self.c -= u.lin * u.lin.transpose() * k;
    }
    /// Xᵀ I X: this inertia (child coordinates) in the parent's coordinates, added to `acc`.
    #[inline(always)]
    pub fn add_to_parent(&self, x: &Xform, acc: &mut Inertia6) {
        // X = rot(E) · [[1, 0], [−r×, 1]]; rotate the blocks, then shift (see the module notes).
        // A and C are symmetric: [r]× C = −(C [r]×)ᵀ and [r]× C [r]× = −(C [r]×)ᵀ [r]×.
        let e = &x.e;
        let a = rotate_symmetric(&self.a, e);
        let b = e.tr_mul(&(self.b * e));
        let c = rotate_symmetric(&self.c, e);
        let brx = mul_skew(&b, &x.r);
        let crx_t = mul_skew(&c, &x.r).transpose();
        acc.a += a - brx - brx.transpose() + mul_skew(&crx_t, &x.r);
        acc.b += b - crx_t;
        acc.c += c;
    }
}

/// Eᵀ S E for a symmetric S: the upper triangle, mirrored (exactly symmetric).
#[inline(always)]
fn rotate_symmetric(s: &M3, e: &M3) -> M3 {
    let t = s * e;
    let mut out = M3::zeros();
    for j in 0..3 {
        for i in 0..=j {
            let v = e.column(i).dot(&t.column(j));
            out[(i, j)] = v;
            out[(j, i)] = v;
        }
    }
    out
}

/// M [r]×, column by column (a third fewer products than forming [r]× and multiplying).
#[inline(always)]
fn mul_skew(m: &M3, r: &V3) -> M3 {
    let (m0, m1, m2) = (m.column(0), m.column(1), m.column(2));
    M3::from_columns(&[m1 * r[2] - m2 * r[1], m2 * r[0] - m0 * r[2], m0 * r[1] - m1 * r[0]])
}

/// log(E) of a rotation matrix as a rotation vector (axis × angle, the angle in [0, π]),
/// accurate near 0 (the angle from atan2 of the skew part's length and (tr E − 1)/2) and near π
/// (the axis from the symmetric part, where the skew part vanishes).
pub fn log_rotation(e: &M3) -> V3 {
    let skew = V3::new(e[(2, 1)] - e[(1, 2)], e[(0, 2)] - e[(2, 0)], e[(1, 0)] - e[(0, 1)]) / 2.0;
    let (s, c) = (skew.norm(), (e.trace() - 1.0) / 2.0);
    let angle = s.atan2(c);
    if c < -0.99 {
        // (E + Eᵀ)/2 = c I + (1 − c) a aᵀ: the column of the largest diagonal gives a; skew = sin θ a its sign.
        let aat = ((e + e.transpose()) / 2.0 - M3::identity() * c) / (1.0 - c);
        let k = (0..3).max_by(|&i, &j| aat[(i, i)].total_cmp(&aat[(j, j)])).unwrap_or(0);
        let mut a = aat.column(k) / aat[(k, k)].max(f64::MIN_POSITIVE).sqrt();
        if a.dot(&skew) < 0.0 {
            a = -a;
        }
        return a * (angle / a.norm());
    }
    if s < 1e-300 {
        skew
    } else {
        skew * (angle / s)
    }
}

#[cfg(test)]
mod log_tests {
    use super::*;

    /// log inverts the axis-angle map at small, middle and near-π angles.
    #[test]
    fn log_rotation_inverts_axis_angle() {
        let axis = V3::new(0.3, -0.5, 0.8).normalize();
        for angle in [0.0, 1e-9, 0.3, 2.0, 3.1, std::f64::consts::PI - 1e-9, std::f64::consts::PI] {
            let v = log_rotation(&axis_angle(&axis, angle));
            assert!((v.norm() - angle).abs() < 1e-9, "{angle}: {v}");
            if angle > 1e-6 && angle < std::f64::consts::PI - 1e-6 {
                assert!((v / v.norm() - axis).norm() < 1e-9, "{angle}: {v}");
            } else if angle > 1.0 {
                assert!((v / v.norm()).dot(&axis).abs() > 1.0 - 1e-9, "{angle}: {v}");
            }
        }
    }
}
