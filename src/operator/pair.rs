//! Pure per-pair physics: the kernel weight W_ij of a pair from its squared distance.
//!
//! The framework's loops are written once, generic over a [`Shape`]; [`dispatch`] picks the
//! kernel's shape at run time and the loop is compiled for each, so the shape inlines into it
//! (no per-pair match, no power function, no square root for the Gaussian).

use crate::kernel::{Kernel, KernelKind};

/// A kernel's dimensionless shape w as a function of q^2 = r^2 / h^2, zero beyond the support.
pub(crate) trait Shape: Copy + Send + Sync {
    /// w(sqrt(q2)).
    fn w(self, q2: f64) -> f64;

    /// The squared support in units of h: w is 0 from there on.
    fn support2(self) -> f64;

    /// `q2[k] <- w(q2[k])` for a whole row: a branch-free loop the compiler vectorises.
    #[inline(always)]
    fn w_batch(self, q2: &mut [f64]) {
        for v in q2.iter_mut() {
            *v = self.w(*v);
        }
    }

    /// [`Self::w_batch`] inside the AVX2 build of a loop, where a shape may supply an explicit
    /// AVX2 version (bit-identical to `w_batch`).
    ///
    /// # Safety
    /// Only called where the CPU has AVX2.
    #[inline(always)]
    unsafe fn w_batch_wide(self, q2: &mut [f64]) {
        self.w_batch(q2)
    }
}

/// e^x for -708 < x <= 0 without a library call, so loops over it vectorise: x = (64 e + j)
/// ln 2 / 64 + r with |r| <= ln 2 / 128 (k = 64 e + j found by the 1.5 * 2^52 rounding trick),
/// e^r by its Taylor polynomial of degree 5 (truncation below 4e-17 relative),
/// 2^(j/64) from a table and 2^e added to its exponent bits. Within 2 ulp of `f64::exp` on
/// that range. (A longer table and a shorter polynomial: the kernels' loops are bound by
/// their arithmetic, not by the table's gather.)
#[inline(always)]
pub(crate) fn exp_nonpositive(x: f64) -> f64 {
    let kf = x * INV_LN2_64 + ROUND_SHIFT;
    let k = kf - ROUND_SHIFT;
    let r = (x - k * LN2_64_HI) - k * LN2_64_LO;
    let mut p = 1.0 / 120.0;
    p = p * r + 1.0 / 24.0;
    p = p * r + 1.0 / 6.0;
    p = p * r + 0.5;
    p = p * r + 1.0;
    p = p * r + 1.0;
    // k as a two's-complement integer in the low bits of kf; j = k mod 64, and e = k div 64
    // lands in the exponent field as bits 6.. of k shifted to bit 52.
    let ki = kf.to_bits().wrapping_sub(ROUND_SHIFT.to_bits());
    let t = EXP2_64[(ki & 63) as usize];
    let scale = f64::from_bits(t.to_bits().wrapping_add((ki >> 6) << 52));
    p * scale
}

/// 1.5 * 2^52: adding and subtracting it rounds to an integer.
pub(crate) const ROUND_SHIFT: f64 = 6_755_399_441_055_744.0;
/// 64 / ln 2.
pub(crate) const INV_LN2_64: f64 = 92.332_482_616_893_66;
/// ln 2 / 64 in two parts; the high part has its low 21 bits zero, so k * hi is exact.
pub(crate) const LN2_64_HI: f64 = 0.021_660_849_386_535_12 / 2.0;
/// The rest of ln 2 / 64.
pub(crate) const LN2_64_LO: f64 = 5.963_171_653_970_586_6e-12 / 2.0;
/// 2^(j/64), j = 0..64, correctly rounded.
pub(crate) static EXP2_64: [f64; 64] = [
    1.0,
    1.0108892860517005,
    1.0218971486541166,
    1.0330248790212284,
    1.0442737824274138,
    1.0556451783605572,
    1.0671404006768237,
    1.0787607977571199,
    1.0905077326652577,
    1.102382583307841,
    1.1143867425958924,
    1.1265216186082418,
    1.1387886347566916,
    1.1511892299529827,
    1.1637248587775775,
    1.1763969916502812,
    1.189207115002721,
    1.202156731452703,
    1.215247359980469,
    1.22848053610687,
    1.241857812073484,
    1.255380757024691,
    1.2690509571917332,
    1.2828700160787783,
    1.2968395546510096,
    1.3109612115247644,
    1.3252366431597413,
    1.339667524053303,
    1.3542555469368927,
    1.3690024229745905,
    1.383909881963832,
    1.3989796725383112,
    std::f64::consts::SQRT_2,
    1.42961333839197,
    1.4451808069770467,
    1.460917794180647,
    1.4768261459394993,
    1.4929077282912648,
    1.5091644275934228,
    1.5255981507445384,
    1.5422108254079407,
    1.559004400237837,
    1.5759808451078865,
    1.593142151342267,
    1.6104903319492543,
    1.6280274218573478,
    1.645755478153965,
    1.6636765803267364,
    1.681792830507429,
    1.7001063537185235,
    1.718619298122478,
    1.7373338352737062,
    1.7562521603732995,
    1.7753764925265212,
    1.7947090750031072,
    1.8142521755003989,
    1.8340080864093424,
    1.8539791250833855,
    1.8741676341103,
    1.8945759815869656,
    1.9152065613971474,
    1.9360617934922943,
    1.9571441241754002,
    1.978456026387951,
];

macro_rules! shape {
    ($name:ident, |$q2:ident, $s2:ident| $body:expr) => {
        #[derive(Clone, Copy)]
        pub(crate) struct $name {
            support2: f64,
        }
        impl Shape for $name {
            #[inline(always)]
            fn support2(self) -> f64 {
                self.support2
            }
            #[inline(always)]
            fn w(self, $q2: f64) -> f64 {
                let $s2 = self.support2;
                // A select, not a branch: both sides are cheap and side-effect free.
                let v = $body;
                if $q2 < $s2 {
                    v
                } else {
                    0.0
                }
            }
        }
    };
}

/// The Gaussian, exp(-q^2).
#[derive(Clone, Copy)]
pub(crate) struct GaussianShape {
    support2: f64,
}
impl Shape for GaussianShape {
    #[inline(always)]
    fn support2(self) -> f64 {
        self.support2
    }

    #[inline(always)]
    fn w(self, q2: f64) -> f64 {
        let v = exp_nonpositive(-q2);
        // A select, not a branch.
        if q2 < self.support2 {
            v
        } else {
            0.0
        }
    }

    #[inline(always)]
    unsafe fn w_batch_wide(self, q2: &mut [f64]) {
        #[cfg(target_arch = "x86_64")]
        crate::simd::gaussian_batch_avx2(q2, self.support2);
        #[cfg(not(target_arch = "x86_64"))]
        self.w_batch(q2);
    }
}
shape!(CubicShape, |q2, _s2| {
    let q = q2.sqrt();
    if q < 1.0 {
        1.0 - 1.5 * q2 + 0.75 * q2 * q
    } else {
        let t = 2.0 - q;
        0.25 * t * t * t
    }
});
shape!(QuinticShape, |q2, _s2| {
    let q = q2.sqrt();
    let p = |a: f64| {
        if a > 0.0 {
            let a2 = a * a;
            a2 * a2 * a
        } else {
            0.0
        }
    };
    p(3.0 - q) - 6.0 * p(2.0 - q) + 15.0 * p(1.0 - q)
});
shape!(WendlandC2Shape, |q2, _s2| {
    let q = q2.sqrt();
    let t = 1.0 - 0.5 * q;
    let t2 = t * t;
    t2 * t2 * (2.0 * q + 1.0)
});
shape!(WendlandC4Shape, |q2, _s2| {
    let q = q2.sqrt();
    let t = 1.0 - 0.5 * q;
    let t2 = t * t;
    t2 * t2 * t2 * ((35.0 / 12.0) * q2 + 3.0 * q + 1.0)
});
shape!(WendlandC6Shape, |q2, _s2| {
    let q = q2.sqrt();
    let t = 1.0 - 0.5 * q;
    let t2 = t * t;
    let t4 = t2 * t2;
    t4 * t4 * (4.0 * q2 * q + 6.25 * q2 + 4.0 * q + 1.0)
});

/// A loop body generic over the shape.
pub(crate) trait Visit {
    /// What the loop returns.
    type Out;
    /// Runs the loop with shape `s`.
    fn visit<S: Shape>(self, s: S) -> Self::Out;
}

/// Runs `v` with the shape of `kernel`.
pub(crate) fn dispatch<V: Visit>(kernel: &Kernel, v: V) -> V::Out {
    let support2 = kernel.support_over_h() * kernel.support_over_h();
    match kernel.kind() {
        KernelKind::Gaussian => v.visit(GaussianShape { support2 }),
        KernelKind::CubicSpline => v.visit(CubicShape { support2 }),
        KernelKind::QuinticSpline => v.visit(QuinticShape { support2 }),
        KernelKind::WendlandC2 => v.visit(WendlandC2Shape { support2 }),
        KernelKind::WendlandC4 => v.visit(WendlandC4Shape { support2 }),
        KernelKind::WendlandC6 => v.visit(WendlandC6Shape { support2 }),
    }
}

/// Per-particle factors of W_ij = sigma / h^d w(r / h): `norm[i] = sigma / h_i^d` and
/// `inv_h2[i] = 1 / h_i^2`, computed once per configuration.
#[derive(Clone, Debug, Default)]
pub(crate) struct PairFactors {
    pub norm: Vec<f64>,
    pub inv_h2: Vec<f64>,
    /// (norm, inv_h2) when every particle has the same h.
    pub uniform: Option<(f64, f64)>,
}

impl PairFactors {
    /// The factors of smoothing lengths `h` (one h for all when `uniform`), written into
    /// the arrays of earlier factors ([`PairFactors::into_storage`]; empty ones will do).
    pub(crate) fn new_reusing(
        kernel: &Kernel,
        h: &[f64],
        uniform: bool,
        (mut norm, mut inv_h2): (Vec<f64>, Vec<f64>),
    ) -> Self {
        norm.clear();
        norm.extend(h.iter().map(|&h| kernel.norm(h)));
        inv_h2.clear();
        inv_h2.extend(h.iter().map(|&h| 1.0 / (h * h)));
        let uniform = (uniform && !h.is_empty()).then(|| (norm[0], inv_h2[0]));
        PairFactors {
            norm,
            inv_h2,
            uniform,
        }
    }

    /// The two arrays, for [`PairFactors::new_reusing`].
    pub(crate) fn into_storage(self) -> (Vec<f64>, Vec<f64>) {
        (self.norm, self.inv_h2)
    }

    /// W_ij from the squared distance: symmetric in i and j (bitwise), the mean of the two
    /// particles' kernels when their h differ.
    #[inline(always)]
    pub(crate) fn weight<S: Shape>(&self, s: S, i: usize, j: usize, r2: f64) -> f64 {
        match self.uniform {
            Some((n, ih2)) => n * s.w(r2 * ih2),
            None => {
                let (a, b) = (self.inv_h2[i], self.inv_h2[j]);
                if a == b {
                    self.norm[i] * s.w(r2 * a)
                } else {
                    0.5 * (self.norm[i] * s.w(r2 * a) + self.norm[j] * s.w(r2 * b))
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::exp_nonpositive;

    /// Within 2 ulp of the library exp over the whole range the kernels use it on.
    #[test]
    fn fast_exp_matches_std_exp() {
        let mut worst = 0.0f64;
        let n = 200_000;
        for k in 0..=n {
            let x = -700.0 * (k as f64 / n as f64).powi(3);
            let (a, b) = (exp_nonpositive(x), x.exp());
            let ulp = b * f64::EPSILON;
            worst = worst.max((a - b).abs() / ulp);
        }
        assert!(worst <= 2.0, "worst error {worst} ulp");
        assert_eq!(exp_nonpositive(0.0), 1.0);
    }
}
