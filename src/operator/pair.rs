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

    /// `q2[k] <- w(q2[k])` for a whole row: a branch-free loop the compiler vectorises.
    #[inline(always)]
    fn w_batch(self, q2: &mut [f64]) {
        for v in q2.iter_mut() {
            *v = self.w(*v);
        }
    }
}

/// e^x for -708 < x <= 0 without a library call, so loops over it vectorise: x = k ln 2 + r
/// with |r| <= ln 2 / 2 and k found by the 1.5 * 2^52 rounding trick, e^r by its Taylor
/// polynomial of degree 12 (truncation below 2e-16 relative), 2^k assembled in the exponent
/// bits. Within 2 ulp of `f64::exp` on that range.
#[inline(always)]
pub(crate) fn exp_nonpositive(x: f64) -> f64 {
    const SHIFT: f64 = 6_755_399_441_055_744.0; // 1.5 * 2^52
    const LN2_HI: f64 = 6.931_471_803_691_238e-1;
    const LN2_LO: f64 = 1.908_214_929_270_587_7e-10;
    let kf = x * std::f64::consts::LOG2_E + SHIFT;
    let k = kf - SHIFT;
    let r = (x - k * LN2_HI) - k * LN2_LO;
    let mut p = 1.0 / 479_001_600.0;
    p = p * r + 1.0 / 39_916_800.0;
    p = p * r + 1.0 / 3_628_800.0;
    p = p * r + 1.0 / 362_880.0;
    p = p * r + 1.0 / 40_320.0;
    p = p * r + 1.0 / 5_040.0;
    p = p * r + 1.0 / 720.0;
    p = p * r + 1.0 / 120.0;
    p = p * r + 1.0 / 24.0;
    p = p * r + 1.0 / 6.0;
    p = p * r + 0.5;
    p = p * r + 1.0;
    p = p * r + 1.0;
    // k as a two's-complement integer in the low bits of kf; 2^k = (k + 1023) << 52.
    let ki = kf.to_bits().wrapping_sub(SHIFT.to_bits());
    let scale = f64::from_bits(ki.wrapping_add(1023) << 52);
    p * scale
}

macro_rules! shape {
    ($name:ident, |$q2:ident, $s2:ident| $body:expr) => {
        #[derive(Clone, Copy)]
        pub(crate) struct $name {
            support2: f64,
        }
        impl Shape for $name {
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

shape!(GaussianShape, |q2, _s2| exp_nonpositive(-q2));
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
    pub(crate) fn new(kernel: &Kernel, h: &[f64], uniform: bool) -> Self {
        let norm: Vec<f64> = h.iter().map(|&h| kernel.norm(h)).collect();
        let inv_h2: Vec<f64> = h.iter().map(|&h| 1.0 / (h * h)).collect();
        let uniform = (uniform && !h.is_empty()).then(|| (norm[0], inv_h2[0]));
        PairFactors {
            norm,
            inv_h2,
            uniform,
        }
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
