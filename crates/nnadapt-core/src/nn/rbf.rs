//! Tensor grids of Gaussians, evaluated as products of 1-D factors.
//!
//! A network over inputs (x_1, ..., x_m) with n_k centres on input k has
//! Π n_k Gaussians; the Gaussian at grid point (c_1, ..., c_m) is
//! Π_k exp(−(x_k − c_k)² / (2σ_k²)). So one evaluation needs Σ n_k
//! exponentials, not Π n_k, and the normaliser of a normalised network is the
//! product of the per-input sums. A [`RbfBank`] holds several networks over
//! one state vector; networks that read the same (signal, axis) share its
//! factor, computed once per evaluation.
//!
//! Networks share their tensor products too: a network's activations are the product of
//! its first inputs' grid (a [`Product`] the bank forms once, for every network that starts
//! with those inputs) with its last input's factor. The paper's g_11 and g_22 read the same
//! grid over (q_1, q_2), and f_i extends it by q̇_i.
//!
//! A normalised factor needs one exponential, not one per centre: its centres
//! are equally spaced, so its values are proportional to a recurrence in a single
//! w = exp(−2a·h·|x − c_mid|) (see [`Quad`], docs/method.md §2); the factors are evaluated
//! four at a time for one trajectory, each step of that recurrence one operation on four factors
//! (one at a time for lanes, each step one operation on all lanes).

use nalgebra::{Dim, Dyn};

use crate::fastmath;
use crate::error::ConfigError;
use crate::fastmath::Elementary;
use crate::lanes::LaneReal;
use crate::real::{Mask, Real};

/// A component of the state the controller measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Signal {
    /// Joint position q_i (0-based joint index).
    Q(usize),
    /// Joint velocity q̇_i (0-based joint index).
    Qd(usize),
}

impl Signal {
    /// Index into the measured vector x = [q_1..q_n, q̇_1..q̇_n].
    pub fn index(self, nq: usize) -> usize {
        match self {
            Signal::Q(i) => i,
            Signal::Qd(i) => nq + i,
        }
    }

    /// Parses `q1` / `qd2` (1-based, as in the paper).
    pub fn parse(s: &str, nq: usize) -> Result<Self, String> {
        let (ctor, rest): (fn(usize) -> Signal, &str) = if let Some(r) = s.strip_prefix("qd") {
            (Signal::Qd, r)
        } else if let Some(r) = s.strip_prefix('q') {
            (Signal::Q, r)
        } else {
            return Err(format!("expected a signal q1..q{nq} or qd1..qd{nq}, got {s:?}"));
        };
        match rest.parse::<usize>() {
            Ok(i) if (1..=nq).contains(&i) => Ok(ctor(i - 1)),
            _ => Err(format!("expected a signal q1..q{nq} or qd1..qd{nq}, got {s:?}")),
        }
    }

    pub fn name(self) -> String {
        match self {
            Signal::Q(i) => format!("q{}", i + 1),
            Signal::Qd(i) => format!("qd{}", i + 1),
        }
    }
}

/// The most basis functions one network may have (a budget: 10⁶ weights per
/// network is 8 MB and already ≈ 1 ms per evaluation).
pub const MAX_BASIS: usize = 1_000_000;

/// Centres and width along one input: `centres` points at the midpoints of
/// `centres` equal sub-domains of [min, max], Gaussian standard deviation `width`.
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    pub min: f64,
    pub max: f64,
    pub centres: usize,
    pub width: f64,
}

impl Axis {
    pub fn validate(&self) -> Result<(), ConfigError> {
        if !(self.min.is_finite() && self.max.is_finite() && self.min < self.max) {
            return Err(ConfigError::new("min", format!("expected finite min < max, got [{}, {}]", crate::error::num(self.min), crate::error::num(self.max))));
        }
        if self.centres == 0 {
            return Err(ConfigError::new("centres", "expected at least 1 centre, got 0"));
        }
        if self.centres > MAX_BASIS {
            return Err(ConfigError::new("centres", format!("expected at most {MAX_BASIS} centres, got {}", self.centres)));
        }
        if !(self.width.is_finite() && self.width > 0.0) {
            return Err(ConfigError::new("width", format!("expected a finite width > 0, got {}", crate::error::num(self.width))));
        }
        Ok(())
    }

    /// The sub-domain width (max − min)/centres: the spacing of the centres.
    pub fn spacing(min: f64, max: f64, centres: usize) -> f64 {
        (max - min) / centres as f64
    }

    pub fn centre(&self, j: usize) -> f64 {
        let h = Self::spacing(self.min, self.max, self.centres);
        self.min + (j as f64 + 0.5) * h
    }
}

#[derive(Debug, Clone, PartialEq)]
struct Factor {
    input: usize, // index into x
    centres: Vec<f64>,
    inv_two_var: f64, // 1/(2σ²)
    offset: usize,    // into the factor value buffer
    // Normalised with one exponential: see [`Quad`]. Values up to e^(ah²d_0²) with a sum ≥ 1:
    // far from overflow where ah²d_0² < 644, and the normalised values lose nothing above
    // 1e-308. With 2ah·(max − min) ≤ 1000 as well, w stays above 1e-260 out to 0.1 axis
    // lengths past either end: the far fallback is never taken on the axis. A single centre
    // needs neither.
    fits_one_exp: bool,
}



impl Factor {
    /// The centres, cut to C where C is known at compile time (so the length is a constant;
    /// callers have checked it against [`RbfBank::centres_per_input`]).
    #[inline(always)]
    fn centres_sized<C: Dim>(&self) -> &[f64] {
        match C::try_to_usize() {
            Some(c) => &self.centres[..c],
            None => &self.centres,
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
struct Net {
    factors: Vec<usize>,
    size: usize,
    /// Where its activations lie after an evaluation.
    values: Span,
}

/// A grid of values an evaluation forms, `RbfWorkspace::values[offset..offset + len]`: one
/// factor's (a network of one input, or the left operand of the first product), or a product's.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Span {
    offset: usize,
    len: usize,
}

/// One tensor product `left ⊗ factor` (left slowest), in `RbfWorkspace::values` at `offset`:
/// value m·n + k is left_m · factor_k, so a chain of products gives (v_1·v_2)·v_3 ⋯, the
/// order in which the factors are multiplied left to right.
#[derive(Debug, Clone, PartialEq)]
struct Product {
    left: Span,
    /// The factor's values: `RbfWorkspace::values[right..right + n]`.
    right: usize,
    n: usize,
    offset: usize,
}

/// Up to four normalised factors with the same number of centres n, one exponential each. For
/// a single trajectory they are evaluated together: each step of the recurrence below is one
/// operation on four values (one vector instruction); lanes take them one at a time. With a = 1/(2σ²), spacing h, u = x − mid
/// and d_j = j − (n−1)/2, the exponent of centre j is −a·u² + 2ah·d_j·u − ah²·d_j². Dropping
/// the common factor exp(−a·u² + ah(n−1)|u| − ah²d_0²), which normalisation removes, leaves
/// t_j = Π_{i≤j} w·r_i for u < 0 and t_{n−1−j} for u ≥ 0, with w = exp(−2ah|u|) and
/// r_i = exp(ah²(n − 2i)): t_0 = 1 bounds the sum from below, and t ≤ exp(ah²d_0²) from above,
/// so nothing overflows where that is finite (docs/method.md §2).
#[derive(Debug, Clone, PartialEq)]
struct Quad {
    /// Its factors are `RbfBank::factors[first..first + len]`, their values one block at
    /// `offset` (n values each). A quad of fewer than four repeats its last factor in the unused
    /// slots, whose values a single trajectory forms and never stores.
    first: usize,
    len: usize,
    offset: usize,
    n: usize,
    input: [usize; 4],
    /// (min + max)/2, the middle of the centres.
    mid: [f64; 4],
    /// 2ah.
    two_ah: [f64; 4],
    /// r_i for i = 1 … n − 1, four factors' side by side.
    ratio: Vec<[f64; 4]>,
}

impl Product {
    /// Where `RbfBank::build` may put a product among `len` values: its operands before it, all
    /// of it within them. Checked there for every product; [`Self::operands3`] relies on it.
    fn fits(&self, len: usize) -> bool {
        self.right + self.n <= self.offset
            && self.left.offset + self.left.len <= self.offset
            && self.left.len.checked_mul(self.n).and_then(|l| l.checked_add(self.offset)).is_some_and(|end| end <= len)
    }

    /// A product of a three-centre factor (n = 3), in a bank's values (at least its
    /// `nvalues + nproducts`): (left, the factor's three values, the rows of the product). No
    /// bounds check per product: they were made once, in `RbfBank::build` ([`Self::fits`]).
    #[inline(always)]
    fn operands3<'v, R: Real>(&self, values: &'v mut [R]) -> (&'v [R], [R; 3], &'v mut [[R; 3]]) {
        assert!(self.n == 3);
        debug_assert!(self.fits(values.len()));
        let base = values.as_mut_ptr();
        // SAFETY: `fits` holds for the bank's values, which `values` holds: the three ranges lie
        // in it, the rows after the other two and apart from them; all three pointers come from one.
        unsafe {
            let left = core::slice::from_raw_parts(base.add(self.left.offset), self.left.len);
            let right = *base.add(self.right).cast::<[R; 3]>();
            let out = core::slice::from_raw_parts_mut(base.add(self.offset).cast::<[R; 3]>(), self.left.len);
            (left, right, out)
        }
    }
}

/// Several RBF networks over one measured vector, sharing their 1-D factors.
#[derive(Debug, Clone, PartialEq)]
pub struct RbfBank {
    factors: Vec<Factor>,
    nets: Vec<Net>,
    /// In evaluation order: every product's left operand comes before it.
    products: Vec<Product>,
    nproducts: usize,
    /// The factors in fours, for one exponential per factor (`one_exp`).
    quads: Vec<Quad>,
    normalized: bool,
    nvalues: usize,
    /// C when every factor has C centres (the paper's: 3).
    centres: Option<usize>,
    /// Normalised, and every factor fit for the recurrence (see `build`): one exponential per
    /// factor. One factor that is not sends the whole bank to one exponential per centre.
    one_exp: bool,
}

/// Buffers for one bank evaluation; made by [`RbfBank::make_workspace`] (one trajectory)
/// or [`RbfBank::make_workspace_r`] (R: several in lanes).
#[derive(Debug, Clone)]
pub struct RbfWorkspace<R = f64> {
    /// 1-D factor values, all factors back to back (normalised per factor if the bank is),
    /// then the tensor products of the bank's grids, back to back: one buffer, so that a
    /// network's activations are one slice wherever they lie.
    values: Vec<R>,
    /// One quad's t_j, four factors side by side (j < the most centres of a factor; lanes use
    /// the first slot only).
    quad: Vec<[R; 4]>,
}

impl RbfBank {
    /// Builds a bank. `nets[k]` lists the inputs of network k as
    /// (index into x, axis); equal pairs share a factor.
    pub fn build(nets: &[Vec<(usize, Axis)>], normalized: bool) -> Result<Self, ConfigError> {
        let mut factors: Vec<Factor> = Vec::new();
        let mut keys: Vec<(usize, Axis)> = Vec::new();
        // Each factor's (mid, 2ah, r_1 … r_{n−1}), for its quad.
        let mut quad_terms: Vec<(f64, f64, Vec<f64>)> = Vec::new();
        let mut out_nets = Vec::with_capacity(nets.len());
        let mut nvalues = 0;
        for (k, inputs) in nets.iter().enumerate() {
            if inputs.is_empty() {
                return Err(ConfigError::new(format!("[{k}]"), "a network needs at least one input"));
            }
            let mut idx = Vec::with_capacity(inputs.len());
            let mut size = 1usize;
            for (input, axis) in inputs {
                axis.validate()?;
                let pos = match keys.iter().position(|(i, a)| i == input && a == axis) {
                    Some(p) => p,
                    None => {
                        keys.push((*input, axis.clone()));
                        let a = 1.0 / (2.0 * axis.width * axis.width);
                        let h = Axis::spacing(axis.min, axis.max, axis.centres);
                        let half = (axis.centres - 1) as f64 / 2.0;
                        factors.push(Factor {
                            input: *input,
                            centres: (0..axis.centres).map(|j| axis.centre(j)).collect(),
                            inv_two_var: a,
                            offset: nvalues,
                            fits_one_exp: axis.centres == 1
                                || (a * h * h * half * half < 644.0 && 2.0 * a * h * (axis.max - axis.min) <= 1000.0),
                        });
                        quad_terms.push((0.5 * (axis.min + axis.max), 2.0 * a * h, (1..axis.centres).map(|i| (a * h * h * (axis.centres as f64 - 2.0 * i as f64)).exp()).collect::<Vec<_>>()));
                        nvalues += axis.centres;
                        factors.len() - 1
                    }
                };
                idx.push(pos);
                // Checked: a product that wrapped would silently give an empty network.
                size = size.checked_mul(axis.centres).filter(|&n| n <= MAX_BASIS).ok_or_else(|| {
                    ConfigError::new(
                        format!("[{k}]"),
                        format!("the grid has more than {MAX_BASIS} basis functions (the product of its inputs' centres); use fewer centres or inputs"),
                    )
                })?;
            }
            out_nets.push(Net { factors: idx, size, values: Span { offset: 0, len: 0 } });
        }
        // Each network's grid as a chain of products from its first input, shared where
        // networks start with the same inputs (the same factors in the same order).
        let mut products: Vec<Product> = Vec::new();
        let mut nproducts = 0;
        for net in &mut out_nets {
            let first = &factors[net.factors[0]];
            let mut grid = Span { offset: first.offset, len: first.centres.len() };
            for &fi in &net.factors[1..] {
                let f = &factors[fi];
                let len = grid.len * f.centres.len();
                let offset = match products.iter().find(|p| p.left == grid && p.right == f.offset) {
                    Some(p) => p.offset,
                    None => {
                        products.push(Product { left: grid, right: f.offset, n: f.centres.len(), offset: nvalues + nproducts });
                        nproducts += len;
                        nvalues + nproducts - len
                    }
                };
                grid = Span { offset, len };
            }
            net.values = grid;
        }
        // What `Product::operands3` relies on (true by construction; checked once, here).
        assert!(products.iter().all(|p| p.fits(nvalues + nproducts)), "a tensor product outside the bank's values");
        let centres = factors.first().map(|f| f.centres.len()).filter(|&c| factors.iter().all(|f| f.centres.len() == c));
        let one_exp = normalized && factors.iter().all(|f| f.fits_one_exp);
        // Consecutive factors with as many centres, four at a time.
        let mut quads: Vec<Quad> = Vec::new();
        let mut start = 0;
        while start < factors.len() {
            let n = factors[start].centres.len();
            let len = factors[start..].iter().take(4).take_while(|f| f.centres.len() == n).count();
            let slot = |k: usize| start + k.min(len - 1);
            quads.push(Quad {
                first: start,
                len,
                offset: factors[start].offset,
                n,
                input: std::array::from_fn(|k| factors[slot(k)].input),
                mid: std::array::from_fn(|k| quad_terms[slot(k)].0),
                two_ah: std::array::from_fn(|k| quad_terms[slot(k)].1),
                ratio: (0..n - 1).map(|i| std::array::from_fn(|k| quad_terms[slot(k)].2[i])).collect(),
            });
            start += len;
        }
        Ok(Self { factors, nets: out_nets, products, nproducts, quads, normalized, nvalues, centres, one_exp })
    }

    pub fn make_workspace(&self) -> RbfWorkspace {
        self.make_workspace_r()
    }

    /// [`Self::make_workspace`] for values of type R (lanes).
    pub fn make_workspace_r<R: Real>(&self) -> RbfWorkspace<R> {
        let most = self.quads.iter().map(|q| q.n).max().unwrap_or(0);
        RbfWorkspace { values: vec![R::splat(0.0); self.nvalues + self.nproducts], quad: vec![[R::splat(0.0); 4]; most] }
    }

    pub fn len(&self) -> usize {
        self.nets.len()
    }

    pub fn is_empty(&self) -> bool {
        self.nets.is_empty()
    }

    /// Number of basis functions of network k.
    pub fn size(&self, k: usize) -> usize {
        self.nets[k].size
    }

    /// C when every input of every network has C centres: then [`Self::eval_factors_sized`]
    /// may be called with `Const<C>`.
    pub fn centres_per_input(&self) -> Option<usize> {
        self.centres
    }

    /// Whether `C` may serve this bank: `Dyn`, or every input's centre count (a wrong
    /// `Const<C>` falls back to `Dyn`: it costs speed, not correctness).
    #[inline(always)]
    fn sized_for<C: Dim>(&self) -> bool {
        C::try_to_usize().is_none_or(|c| Some(c) == self.centres)
    }

    /// Number of values the bank's tensor products hold: each grid over a network's leading
    /// inputs once, however many networks start with those inputs.
    pub fn n_product_values(&self) -> usize {
        self.nproducts
    }

    /// Number of exponentials per evaluation of the whole bank: one per factor
    /// when normalised, one per centre and factor otherwise.
    pub fn n_exponentials(&self) -> usize {
        if self.one_exp { self.factors.len() } else { self.nvalues }
    }

    /// Evaluates every factor at x. Call once per x, before [`Self::eval_net`].
    /// For a normalised bank each factor is divided by its sum: the sum over a
    /// tensor grid is the product of the per-factor sums, so the products
    /// formed by `eval_net` come out normalised with no further pass.
    #[inline]
    pub fn eval_factors(&self, x: &[f64], ws: &mut RbfWorkspace) {
        self.eval_factors_sized::<Dyn, f64>(x, ws);
    }

    /// [`Self::eval_factors`] with C centres per input known at compile time
    /// (`Const<C>`; only where [`Self::centres_per_input`] is `Some(C)`) or not (`Dyn`):
    /// one algorithm, with fixed trip counts where the sizes are known (nalgebra's idea).
    #[inline(always)]
    pub fn eval_factors_sized<C: Dim, R: LaneReal>(&self, x: &[R], ws: &mut RbfWorkspace<R>) {
        if self.sized_for::<C>() {
            self.factors_with::<C, R>(x, ws);
            self.products_with::<C, R>(ws);
        } else {
            self.factors_with::<Dyn, R>(x, ws);
            self.products_with::<Dyn, R>(ws);
        }
    }

    /// The networks' tensor products from the factor values, each once, in order (a
    /// product's left operand is a factor or an earlier product).
    #[inline(always)]
    fn products_with<C: Dim, R: LaneReal>(&self, ws: &mut RbfWorkspace<R>) {
        let values = &mut ws.values[..self.nvalues + self.nproducts];
        for p in &self.products {
            // With C known, every factor has C values: the inner loop has a constant trip count.
            let n = C::try_to_usize().unwrap_or(p.n);
            if p.n == 3 {
                // Three centres (the paper's): the factor's values held in registers, the
                // product row by row or twelve at a time (`LaneReal::outer3`).
                let (left, right, out) = p.operands3(values);
                R::outer3(left, right, out);
                continue;
            }
            // Both operands come before the product (factors first, then products in order).
            let (done, rest) = values.split_at_mut(p.offset);
            let right = &done[p.right..p.right + n];
            let left = &done[p.left.offset..p.left.offset + p.left.len];
            let out = &mut rest[..left.len() * n];
            for (row, &a) in out.chunks_exact_mut(n).zip(left) {
                for (o, &b) in row.iter_mut().zip(right) {
                    *o = a * b;
                }
            }
        }
    }

    /// The activations of network k (length `size(k)`, first input slowest) after
    /// [`Self::eval_factors`]: the tensor product of its factors, normalised if the bank is.
    #[inline(always)]
    pub fn net_values<'w, R: Real>(&self, k: usize, ws: &'w RbfWorkspace<R>) -> &'w [R] {
        let Span { offset, len } = self.nets[k].values;
        &ws.values[offset..offset + len]
    }

    #[inline(always)]
    fn factors_with<C: Dim, R: Elementary>(&self, x: &[R], ws: &mut RbfWorkspace<R>) {
        if self.one_exp {
            return self.factors_one_exp::<C, R>(x, ws);
        }
        let v = &mut ws.values[..self.nvalues];
        for f in &self.factors {
            let xi = x[f.input];
            let centres = f.centres_sized::<C>();
            for (z, c) in v[f.offset..f.offset + centres.len()].iter_mut().zip(centres) {
                let d = xi - R::splat(*c);
                *z = -d * d * R::splat(f.inv_two_var);
            }
        }
        // One flat loop over every value, so the exponentials vectorise.
        R::exp_in_place(v);
        if self.normalized {
            for f in &self.factors {
                let vals = &mut v[f.offset..f.offset + f.centres_sized::<C>().len()];
                let s = vals.iter().fold(R::splat(-0.0), |a, b| a + *b);
                let far = !s.gt(R::splat(1e-280));
                if far.any() {
                    // Lane by lane: the far ones redone, the others divided below as usual.
                    for k in (0..R::LANES).filter(|&k| far.test(k)) {
                        R::with_lane(vals, k, |vk| normalise_far(&f.centres, f.inv_two_var, x[f.input].lane(k), vk));
                    }
                }
                let inv = R::select(far, R::splat(1.0), R::splat(1.0) / s);
                for z in vals.iter_mut() {
                    *z *= inv;
                }
            }
        }
    }

    /// Normalised factors, one exponential each: four at a time ([`Quad`]) for a single
    /// trajectory, one at a time for lanes.
    #[inline(always)]
    fn factors_one_exp<C: Dim, R: Elementary>(&self, x: &[R], ws: &mut RbfWorkspace<R>) {
        for quad in &self.quads {
            if R::LANES == 1 {
                self.one_exp_group::<C, R, 4>(quad, [0, 1, 2, 3], x, ws);
            } else {
                // Each operation is already a whole vector of lanes. Written four factors wide, the
                // compiler vectorised some of it across the factors instead, in half-width registers
                // with transposes between (packs of 8: docs/performance.md, "Where a pack of 8 goes").
                for k in 0..quad.len {
                    self.one_exp_group::<C, R, 1>(quad, [k], x, ws);
                }
            }
        }
    }

    /// The normalised values of a quad's factors at `slots` (K of them, side by side). Every
    /// step is written out for the K factors: straight-line code that is one vector operation
    /// for a single trajectory's four (one per factor for lanes). The same operations per value
    /// whatever K, so the same bits.
    #[inline(always)]
    fn one_exp_group<C: Dim, R: Elementary, const K: usize>(&self, quad: &Quad, slots: [usize; K], x: &[R], ws: &mut RbfWorkspace<R>) {
        // The two ways it is called (the block written below relies on it).
        const { assert!(K == 1 || K == 4) };
        debug_assert!(if K == 1 { slots[0] < quad.len } else { (0..K).all(|j| slots[j] == j) });
        // With C known, every factor has C centres: constant trip counts.
        let n = C::try_to_usize().unwrap_or(quad.n);
        // Loops, not `map`: `map` is a function of its own that need not be inlined.
        let (mut xs, mut mid) = ([R::splat(0.0); K], [R::splat(0.0); K]);
        for j in 0..K {
            (xs[j], mid[j]) = (x[quad.input[slots[j]]], R::splat(quad.mid[slots[j]]));
        }
        // By value: the exponents never go through memory (with K = 4, four narrow stores read back
        // by one wide load stall the exponential: docs/performance.md, "Values through registers"). u − u is +0 for
        // a finite u and NaN otherwise: a non-finite input gives NaN values.
        let mut w = [R::splat(0.0); K];
        for j in 0..K {
            let u = xs[j] - mid[j];
            w[j] = -(u.abs() * R::splat(quad.two_ah[slots[j]])) + (u - u);
        }
        let w = R::expn(w);
        // t_j in order. The seed is 1, or NaN where w is (a non-finite input), so that a single
        // centre gives NaN there too.
        let t = &mut ws.quad[..n];
        let one = R::splat(1.0);
        let mut tj = [one; K];
        for j in 0..K {
            tj[j] = one + (w[j] - w[j]);
        }
        t[0][..K].copy_from_slice(&tj);
        for (tz, r) in t[1..].iter_mut().zip(&quad.ratio[..n - 1]) {
            for j in 0..K {
                tj[j] *= w[j] * R::splat(r[slots[j]]);
            }
            tz[..K].copy_from_slice(&tj);
        }
        // Mirrored where u ≥ 0.
        let mut right = [xs[0].ge(mid[0]); K];
        for j in 1..K {
            right[j] = xs[j].ge(mid[j]);
        }
        for i in 0..n / 2 {
            let (lo, hi) = (t[i], t[n - 1 - i]);
            for j in 0..K {
                t[i][j] = R::select(right[j], hi[j], lo[j]);
                t[n - 1 - i][j] = R::select(right[j], lo[j], hi[j]);
            }
        }
        // Where w < 1e-260 (|x − mid| > 598.7/(2ah): past the axis, 1,254 rad on the paper's
        // position axes) the products w·r_j could pass through subnormals: those lanes take
        // one exponential per centre, below. A single centre needs no w.
        let tiny = R::splat(if n > 1 { 1e-260 } else { 0.0 });
        let mut far = [w[0].lt(tiny); K];
        for j in 1..K {
            far[j] = w[j].lt(tiny);
        }
        let mut s = [R::splat(-0.0); K];
        for tz in t.iter() {
            for j in 0..K {
                s[j] += tz[j];
            }
        }
        let mut inv = [one; K];
        for j in 0..K {
            inv[j] = R::select(far[j], one, one / s[j]);
        }
        for tz in t.iter_mut() {
            for j in 0..K {
                tz[j] *= inv[j];
            }
        }
        // The quad's factors are consecutive, so are their values: one block, factor by factor.
        // K = 1: factor slots[0] < quad.len alone; K = 4: slots 0..4, of which the quad's len are
        // stored (`quad.len.min(K)` here made 3a 5 % slower: docs/performance.md, "Where a pack of 8 goes").
        let len = if K == 1 { 1 } else { quad.len };
        let block = &mut ws.values[quad.offset + slots[0] * n..quad.offset + (slots[0] + len) * n];
        for (j, vals) in block.chunks_exact_mut(n).enumerate() {
            for (z, tz) in vals.iter_mut().zip(t.iter()) {
                *z = tz[j];
            }
        }
        if far[1..].iter().fold(far[0], |a, b| a | *b).any() {
            for (j, vals) in block.chunks_exact_mut(n).enumerate() {
                let f = &self.factors[quad.first + slots[j]];
                for l in (0..R::LANES).filter(|&l| far[j].test(l)) {
                    R::with_lane(vals, l, |vl| normalise_far(&f.centres, f.inv_two_var, xs[j].lane(l), vl));
                }
            }
        }
    }

    /// Writes the activations of network k (length `size(k)`, first input
    /// slowest): a copy of [`Self::net_values`].
    #[inline]
    pub fn eval_net(&self, k: usize, ws: &RbfWorkspace, out: &mut [f64]) {
        let v = self.net_values(k, ws);
        out[..v.len()].copy_from_slice(v);
    }

    /// Reference evaluation of network k: one exponential per basis function,
    /// summed directly (normalised: exponents shifted so the largest is 0, which
    /// keeps every value a normal number where it matters). For tests; allocates.
    pub fn eval_net_direct(&self, k: usize, x: &[f64]) -> Vec<f64> {
        let net = &self.nets[k];
        let mut out = Vec::with_capacity(net.size);
        let mut exponents = Vec::with_capacity(net.size);
        for flat in 0..net.size {
            // Decode the grid index, first input slowest.
            let mut rem = flat;
            let mut exponent = 0.0;
            for &fi in net.factors.iter().rev() {
                let f = &self.factors[fi];
                let j = rem % f.centres.len();
                rem /= f.centres.len();
                let d = x[f.input] - f.centres[j];
                exponent += d * d * f.inv_two_var;
            }
            exponents.push(exponent);
        }
        let shift = if self.normalized { exponents.iter().copied().fold(f64::INFINITY, f64::min) } else { 0.0 };
        out.extend(exponents.iter().map(|e| (-(e - shift)).exp()));
        if self.normalized {
            let s: f64 = out.iter().sum();
            out.iter_mut().for_each(|v| *v /= s);
        }
        out
    }
}

/// Far from every centre all factors underflow: redo this one with the
/// exponents shifted so the largest is 0 (the same normalised values).
#[cold]
#[inline(never)]
pub(crate) fn normalise_far(centres: &[f64], inv_two_var: f64, xi: f64, vals: &mut [f64]) {
    let top = centres.iter().map(|c| -(xi - c) * (xi - c) * inv_two_var).fold(f64::NEG_INFINITY, f64::max);
    for (val, c) in vals.iter_mut().zip(centres) {
        *val = fastmath::exp(-(xi - c) * (xi - c) * inv_two_var - top);
    }
    let s: f64 = vals.iter().sum();
    vals.iter_mut().for_each(|z| *z /= s);
}
