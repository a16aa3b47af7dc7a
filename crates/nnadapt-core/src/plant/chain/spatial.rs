//! Spatial (6-D) algebra in Featherstone's convention, in a frame's coordinates (a body's, or
//! the world's for the articulated-body algorithm):
//! a motion vector is (ω, v) — angular velocity and the velocity of the
//! point at the frame's origin — and a force vector is (n, f), moment about
//! the origin and force. Vectors are pairs of `Vector3`; rigid inertias and
//! transforms keep their 3 × 3 block forms (a fraction of a 6 × 6's work), and
//! only the articulated-body inertia, a general symmetric 6 × 6, is stored whole.

use nalgebra::{Matrix3, Vector3};

use crate::real::{F64s, Real};

/// The number type of the spatial algebra: f64, or trajectories in lanes ([`Real`]), with
/// what nalgebra's fixed-size vectors and matrices ask of their elements. nalgebra's
/// operations are generic code, the same for every such type, so lane k of a 4-lane
/// body has the bits of the f64 body (docs/performance.md, "Trajectories in lanes").
pub trait SpatialReal: Real + num_traits::Zero + num_traits::One {}
impl<T: Real + num_traits::Zero + num_traits::One> SpatialReal for T {}

impl<const N: usize> num_traits::Zero for F64s<N>
where
    F64s<N>: Real,
{
    #[inline(always)]
    fn zero() -> Self {
        Self::splat(0.0)
    }
    fn is_zero(&self) -> bool {
        self.0.iter().all(|v| *v == 0.0)
    }
}
impl<const N: usize> num_traits::One for F64s<N>
where
    F64s<N>: Real,
{
    #[inline(always)]
    fn one() -> Self {
        Self::splat(1.0)
    }
}

pub type V3<R = f64> = Vector3<R>;
pub type M3<R = f64> = Matrix3<R>;

/// f64 vectors and matrices (a model's constants) as R values.
#[inline(always)]
pub fn v3_r<R: SpatialReal>(v: &V3) -> V3<R> {
    v.map(R::splat)
}
#[inline(always)]
pub fn m3_r<R: SpatialReal>(m: &M3) -> M3<R> {
    m.map(R::splat)
}

// 3 × 3 products written out in nalgebra's order (`gemv`: y = a₀x₀, then y += a_j x_j
// column by column; `tr_mul`: the columns' dot products, (p₀ + p₁) + p₂), so that the f64
// path keeps nalgebra's bits while lane values, which nalgebra's generic products
// leave outlined (and so without AVX2), inline into the loop.

/// a x.
#[inline(always)]
pub fn mv<R: SpatialReal>(a: &M3<R>, x: &V3<R>) -> V3<R> {
    V3::new(
        a[(0, 0)] * x[0] + a[(0, 1)] * x[1] + a[(0, 2)] * x[2],
        a[(1, 0)] * x[0] + a[(1, 1)] * x[1] + a[(1, 2)] * x[2],
        a[(2, 0)] * x[0] + a[(2, 1)] * x[1] + a[(2, 2)] * x[2],
    )
}

/// aᵀ x.
#[inline(always)]
pub fn tmv<R: SpatialReal>(a: &M3<R>, x: &V3<R>) -> V3<R> {
    V3::new(
        a[(0, 0)] * x[0] + a[(1, 0)] * x[1] + a[(2, 0)] * x[2],
        a[(0, 1)] * x[0] + a[(1, 1)] * x[1] + a[(2, 1)] * x[2],
        a[(0, 2)] * x[0] + a[(1, 2)] * x[1] + a[(2, 2)] * x[2],
    )
}

/// a bᵀ.
#[inline(always)]
pub fn mmt<R: SpatialReal>(a: &M3<R>, b: &M3<R>) -> M3<R> {
    mm(a, &b.transpose())
}

/// a b, column by column.
#[inline(always)]
pub fn mm<R: SpatialReal>(a: &M3<R>, b: &M3<R>) -> M3<R> {
    let mut out = M3::zeros();
    for j in 0..3 {
        let y = mv(a, &V3::new(b[(0, j)], b[(1, j)], b[(2, j)]));
        (out[(0, j)], out[(1, j)], out[(2, j)]) = (y[0], y[1], y[2]);
    }
    out
}

/// aᵀ b.
#[inline(always)]
pub fn tmm<R: SpatialReal>(a: &M3<R>, b: &M3<R>) -> M3<R> {
    let mut out = M3::zeros();
    for j in 0..3 {
        let y = tmv(a, &V3::new(b[(0, j)], b[(1, j)], b[(2, j)]));
        (out[(0, j)], out[(1, j)], out[(2, j)]) = (y[0], y[1], y[2]);
    }
    out
}

/// A 6-D motion or force vector as its two 3-D halves.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sv<R = f64> {
    pub ang: V3<R>,
    pub lin: V3<R>,
}

impl Sv {
    pub const ZERO: Sv = Sv { ang: V3::new(0.0, 0.0, 0.0), lin: V3::new(0.0, 0.0, 0.0) };
}

impl<R: SpatialReal> Default for Sv<R> {
    fn default() -> Self {
        Self::zero()
    }
}

impl<R: SpatialReal> Sv<R> {
    #[inline(always)]
    pub fn new(ang: V3<R>, lin: V3<R>) -> Self {
        Self { ang, lin }
    }
    #[inline(always)]
    pub fn zero() -> Self {
        Self { ang: V3::zeros(), lin: V3::zeros() }
    }
    /// An f64 vector (a model's constant) in every lane.
    #[inline(always)]
    pub fn splat(v: &Sv) -> Self {
        Self { ang: v3_r(&v.ang), lin: v3_r(&v.lin) }
    }
    #[inline(always)]
    pub fn dot(&self, o: &Sv<R>) -> R {
        self.ang.dot(&o.ang) + self.lin.dot(&o.lin)
    }
    #[inline(always)]
    pub fn scale(&self, k: R) -> Sv<R> {
        Sv::new(self.ang * k, self.lin * k)
    }
    /// Motion cross product v ×ₘ m.
    #[inline(always)]
    pub fn cross_motion(&self, m: &Sv<R>) -> Sv<R> {
        Sv::new(self.ang.cross(&m.ang), self.ang.cross(&m.lin) + self.lin.cross(&m.ang))
    }
    /// Force cross product v ×f f.
    #[inline(always)]
    pub fn cross_force(&self, f: &Sv<R>) -> Sv<R> {
        Sv::new(self.ang.cross(&f.ang) + self.lin.cross(&f.lin), self.ang.cross(&f.lin))
    }
}

impl<R: SpatialReal> core::ops::Add for Sv<R> {
    type Output = Sv<R>;
    #[inline(always)]
    fn add(self, o: Sv<R>) -> Sv<R> {
        Sv::new(self.ang + o.ang, self.lin + o.lin)
    }
}
impl<R: SpatialReal> core::ops::Sub for Sv<R> {
    type Output = Sv<R>;
    #[inline(always)]
    fn sub(self, o: Sv<R>) -> Sv<R> {
        Sv::new(self.ang - o.ang, self.lin - o.lin)
    }
}
impl<R: SpatialReal> core::ops::AddAssign for Sv<R> {
    #[inline(always)]
    fn add_assign(&mut self, o: Sv<R>) {
        self.ang += o.ang;
        self.lin += o.lin;
    }
}

/// k where `a` is the unit vector e_k exactly (a joint axis along a frame axis), else None.
/// Products by such an axis's zeros and one change no value (only, where a result is zero, the
/// sign of that zero), so the kinematics and the articulated-body algorithm leave them out.
#[inline(always)]
pub fn unit_axis(a: &V3) -> Option<usize> {
    (0..3).find(|&k| a[k] == 1.0 && a[(k + 1) % 3] == 0.0 && a[(k + 2) % 3] == 0.0)
}

/// The skew matrix [x]× with [x]× y = x × y.
#[inline(always)]
pub fn skew<R: SpatialReal>(x: &V3<R>) -> M3<R> {
    let z = R::zero();
    M3::new(z, -x.z, x.y, x.z, z, -x.x, -x.y, x.x, z)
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
pub struct Xform<R = f64> {
    pub e: M3<R>,
    pub r: V3<R>,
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
}

impl<R: SpatialReal> Xform<R> {
    /// A motion vector in parent coordinates, seen in the child's.
    #[inline(always)]
    pub fn apply_motion(&self, m: &Sv<R>) -> Sv<R> {
        Sv::new(mv(&self.e, &m.ang), mv(&self.e, &(m.lin - self.r.cross(&m.ang))))
    }
    /// A force in child coordinates, seen in the parent's (Xᵀ f).
    #[inline(always)]
    pub fn force_to_parent(&self, f: &Sv<R>) -> Sv<R> {
        let n = tmv(&self.e, &f.ang);
        let fl = tmv(&self.e, &f.lin);
        Sv::new(n + self.r.cross(&fl), fl)
    }
}

/// A spatial rigid-body inertia about the frame's origin: mass m, first
/// moment h = m c, rotational inertia Ī about the origin. Linear in these
/// ten numbers (the standard inertial parameters).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidInertia<R = f64> {
    pub m: R,
    pub h: V3<R>,
    pub i: M3<R>,
}

impl<R: SpatialReal> RigidInertia<R> {
    /// The inertia times a motion vector: a momentum (force-like).
    #[inline(always)]
    pub fn mul(&self, v: &Sv<R>) -> Sv<R> {
        Sv::new(mv(&self.i, &v.ang) + self.h.cross(&v.lin), v.lin * self.m - self.h.cross(&v.ang))
    }
    /// This body's inertia (about its frame's origin, in its axes) about the world's origin in the
    /// world's axes, the frame's axes being `rot` (columns) and its origin `pos` in world coordinates.
    #[inline(always)]
    pub fn in_world(&self, rot: &M3<R>, pos: &V3<R>) -> RigidInertia<R> {
        let h = mv(rot, &self.h);
        let i = rotate_symmetric(&self.i, &rot.transpose());
        // Shifted by p: Ī − (h pᵀ + p hᵀ) − m p pᵀ + (2 p·h + m |p|²) 1 (as `to_parent`, written out).
        let (p, m) = (pos, self.m);
        let diag = p.dot(&h) * R::splat(2.0) + p.dot(p) * m;
        let mut out = M3::zeros();
        for c in 0..3 {
            for r in 0..=c {
                let mut v = i[(r, c)] - (h[r] * p[c] + p[r] * h[c]) - p[r] * p[c] * m;
                if r == c {
                    v += diag;
                }
                out[(r, c)] = v;
                out[(c, r)] = v;
            }
        }
        RigidInertia { m, h: h + p * m, i: out }
    }
    /// Lane k of the lanes' inertias (`from_fn` of each number).
    pub fn from_lanes(of: impl Fn(usize) -> RigidInertia) -> Self {
        let each: Vec<RigidInertia> = (0..R::LANES).map(of).collect();
        RigidInertia {
            m: R::from_fn(|k| each[k].m),
            h: V3::from_fn(|r, _| R::from_fn(|k| each[k].h[r])),
            i: M3::from_fn(|r, c| R::from_fn(|k| each[k].i[(r, c)])),
        }
    }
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

/// A general symmetric spatial inertia [[A, B], [Bᵀ, C]] (the articulated-body inertia of ABA),
/// stored as its six columns of six: a product by a vector is then six columns scaled and added,
/// and an update or a sum runs down whole columns (four and two values wide for one trajectory),
/// where the three 3 × 3 blocks kept the compiler to threes (docs/performance.md, "The ABA's dependency chain shortened").
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inertia6<R = f64> {
    pub col: [[R; 6]; 6],
}

impl<R: SpatialReal> Default for Inertia6<R> {
    fn default() -> Self {
        Self { col: [[R::zero(); 6]; 6] }
    }
}

/// A spatial vector as its six values (angular first).
#[inline(always)]
fn six<R: SpatialReal>(v: &Sv<R>) -> [R; 6] {
    [v.ang[0], v.ang[1], v.ang[2], v.lin[0], v.lin[1], v.lin[2]]
}

impl<R: SpatialReal> Inertia6<R> {
    /// From the blocks A, B, C.
    #[inline(always)]
    pub fn from_blocks(a: &M3<R>, b: &M3<R>, c: &M3<R>) -> Self {
        let mut col = [[R::zero(); 6]; 6];
        for j in 0..3 {
            for r in 0..3 {
                (col[j][r], col[j][r + 3]) = (a[(r, j)], b[(j, r)]);
                (col[j + 3][r], col[j + 3][r + 3]) = (b[(r, j)], c[(r, j)]);
            }
        }
        Self { col }
    }
    /// The blocks A, B, C.
    #[inline(always)]
    pub fn blocks(&self) -> (M3<R>, M3<R>, M3<R>) {
        let c = &self.col;
        (M3::from_fn(|r, j| c[j][r]), M3::from_fn(|r, j| c[j + 3][r]), M3::from_fn(|r, j| c[j + 3][r + 3]))
    }
    #[inline(always)]
    pub fn from_rigid(r: &RigidInertia<R>) -> Self {
        Self::from_blocks(&r.i, &skew(&r.h), &(M3::identity() * r.m))
    }
    /// Σ_j column j · x_j over the columns `from..6`.
    #[inline(always)]
    fn mul_cols(&self, x: &[R; 6], from: usize) -> Sv<R> {
        let mut y = [R::zero(); 6];
        for r in 0..6 {
            y[r] = self.col[from][r] * x[from];
        }
        for j in from + 1..6 {
            for r in 0..6 {
                y[r] += self.col[j][r] * x[j];
            }
        }
        Sv::new(V3::new(y[0], y[1], y[2]), V3::new(y[3], y[4], y[5]))
    }
    #[inline(always)]
    pub fn mul(&self, v: &Sv<R>) -> Sv<R> {
        self.mul_cols(&six(v), 0)
    }
    /// The inertia times (0, lin) (a prismatic joint's motion subspace).
    #[inline(always)]
    pub fn mul_linear(&self, lin: &V3<R>) -> Sv<R> {
        let z = R::zero();
        self.mul_cols(&[z, z, z, lin[0], lin[1], lin[2]], 3)
    }
    /// self ← self + o.
    #[inline(always)]
    pub fn add(&mut self, o: &Inertia6<R>) {
        for j in 0..6 {
            for r in 0..6 {
                self.col[j][r] += o.col[j][r];
            }
        }
    }
    /// self − u uᵀ k, column by column (column j less (k u_j) u).
    #[inline(always)]
    pub fn sub_outer(&mut self, u: &Sv<R>, k: R) {
        let u = six(u);
        for j in 0..6 {
            let kj = u[j] * k;
            for r in 0..6 {
                self.col[j][r] -= u[r] * kj;
            }
        }
    }
    /// Xᵀ I X: this inertia (child coordinates) in the parent's coordinates, added to `acc`.
    #[inline(always)]
    pub fn add_to_parent(&self, x: &Xform<R>, acc: &mut Inertia6<R>) {
        // X = rot(E) · [[1, 0], [−r×, 1]]; rotate the blocks, then shift (see the module notes).
        // A and C are symmetric: [r]× C = −(C [r]×)ᵀ and [r]× C [r]× = −(C [r]×)ᵀ [r]×.
        let (sa, sb, sc) = self.blocks();
        let e = &x.e;
        let a = rotate_symmetric(&sa, e);
        let b = tmm(e, &mm(&sb, e));
        let c = rotate_symmetric(&sc, e);
        let brx = mul_skew(&b, &x.r);
        let crx_t = mul_skew(&c, &x.r).transpose();
        acc.add(&Inertia6::from_blocks(&(a - brx - brx.transpose() + mul_skew(&crx_t, &x.r)), &(b - crx_t), &c));
    }
}

/// Eᵀ S E for a symmetric S: the upper triangle, mirrored (exactly symmetric).
#[inline(always)]
fn rotate_symmetric<R: SpatialReal>(s: &M3<R>, e: &M3<R>) -> M3<R> {
    let t = mm(s, e);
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
fn mul_skew<R: SpatialReal>(m: &M3<R>, r: &V3<R>) -> M3<R> {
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

#[cfg(test)]
mod inertia6_tests {
    use super::*;

    /// The column form is the block matrix [[A, B], [Bᵀ, C]]: its blocks come back exactly, its product
    /// and its rank-one update are the block formulas', and a rigid body's is the rigid inertia's product.
    #[test]
    fn columns_are_the_block_matrix() {
        let mut next = crate::test_rng::uniform(7);
        for _ in 0..200 {
            let m3 = |f: &mut dyn FnMut() -> f64| M3::from_fn(|_, _| f());
            let (a0, b, c0) = (m3(&mut next), m3(&mut next), m3(&mut next));
            let (a, c) = (a0 + a0.transpose(), c0 + c0.transpose());
            let i6 = Inertia6::from_blocks(&a, &b, &c);
            assert_eq!(i6.blocks(), (a, b, c));
            let v = Sv::new(V3::from_fn(|_, _| next()), V3::from_fn(|_, _| next()));
            let want = Sv::new(a * v.ang + b * v.lin, b.transpose() * v.ang + c * v.lin);
            let got = i6.mul(&v);
            assert!((got.ang - want.ang).norm() + (got.lin - want.lin).norm() < 1e-14, "{got:?} {want:?}");
            let lin = i6.mul_linear(&v.lin);
            assert!((lin.ang - b * v.lin).norm() + (lin.lin - c * v.lin).norm() < 1e-14);
            let k = next();
            let mut upd = i6;
            upd.sub_outer(&v, k);
            let (ua, ub, uc) = upd.blocks();
            let close = |x: M3, y: M3| (x - y).norm() < 1e-14;
            assert!(close(ua, a - v.ang * v.ang.transpose() * k) && close(ub, b - v.ang * v.lin.transpose() * k) && close(uc, c - v.lin * v.lin.transpose() * k));
            let rigid = RigidInertia::from_com(1.0 + next().abs(), &V3::from_fn(|_, _| next()), &(M3::identity() * 0.1));
            let (r6, rv) = (Inertia6::from_rigid(&rigid).mul(&v), rigid.mul(&v));
            assert!((r6.ang - rv.ang).norm() + (r6.lin - rv.lin).norm() < 1e-14);
        }
    }
}
