//! The box: per-axis lengths, each axis periodic or open; wrapping and minimum image.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// A rectangular box `[0, L_0) x ... x [0, L_{D-1})`; each axis periodic or open.
///
/// On a periodic axis, positions are wrapped into `[0, L)` and distances are minimum-image
/// distances; on an open axis, coordinates may be anywhere finite and distances are plain.
///
/// ```
/// use lmc_sph::geometry::Domain;
/// let unit = Domain::<2>::periodic_unit();
/// let d = unit.min_image(&[0.05, 0.5], &[0.95, 0.5]);
/// assert!((d[0] - 0.1).abs() < 1e-15);
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(from = "DomainRepr<D>", into = "DomainRepr<D>")]
pub struct Domain<const D: usize> {
    lengths: [f64; D],
    periodic: [bool; D],
    /// 1 / L on periodic axes, 0 on open ones: the minimum image without branches.
    inv_periods: [f64; D],
}

/// What a box is written as.
#[derive(Clone, Copy, Serialize, Deserialize)]
struct DomainRepr<const D: usize> {
    #[serde(with = "serde_arrays")]
    lengths: [f64; D],
    #[serde(with = "serde_arrays")]
    periodic: [bool; D],
}

impl<const D: usize> From<DomainRepr<D>> for Domain<D> {
    fn from(r: DomainRepr<D>) -> Self {
        Domain::build(r.lengths, r.periodic)
    }
}

impl<const D: usize> From<Domain<D>> for DomainRepr<D> {
    fn from(d: Domain<D>) -> Self {
        DomainRepr {
            lengths: d.lengths,
            periodic: d.periodic,
        }
    }
}

/// Rounds to the nearest integer (ties to even) by the 1.5 * 2^52 trick: no library call,
/// vectorisable; exact for |x| < 2^51.
#[inline(always)]
fn round_fast(x: f64) -> f64 {
    const SHIFT: f64 = 6_755_399_441_055_744.0;
    (x + SHIFT) - SHIFT
}

/// Largest |x / L| that is still wrapped: beyond it, floor(x / L) keeps too few digits of x.
const MAX_WRAP_RATIO: f64 = 1e12;

impl<const D: usize> Domain<D> {
    /// A box with the given lengths and periodicity per axis.
    pub fn new(lengths: [f64; D], periodic: [bool; D]) -> Result<Self> {
        if D == 0 || D > 3 {
            return Err(Error::InvalidDomain(format!(
                "dimension {D} (1, 2 or 3 supported)"
            )));
        }
        for (axis, &l) in lengths.iter().enumerate() {
            if !(l.is_finite() && l > 0.0) {
                return Err(Error::InvalidDomain(format!(
                    "length {l} of axis {axis} must be finite and positive"
                )));
            }
        }
        Ok(Domain::build(lengths, periodic))
    }

    fn build(lengths: [f64; D], periodic: [bool; D]) -> Self {
        let inv_periods = std::array::from_fn(|k| if periodic[k] { 1.0 / lengths[k] } else { 0.0 });
        Domain {
            lengths,
            periodic,
            inv_periods,
        }
    }

    /// The periodic unit box.
    pub fn periodic_unit() -> Self {
        Domain::build([1.0; D], [true; D])
    }

    /// The box lengths.
    pub fn lengths(&self) -> &[f64; D] {
        &self.lengths
    }

    /// Which axes are periodic.
    pub fn periodic(&self) -> &[bool; D] {
        &self.periodic
    }

    /// The box volume (area in 2D).
    pub fn volume(&self) -> f64 {
        self.lengths.iter().product()
    }

    /// Wraps one coordinate into `[0, L)` on a periodic axis; `None` if it cannot be wrapped.
    #[inline]
    pub fn wrap_coordinate(&self, axis: usize, x: f64) -> Option<f64> {
        if !x.is_finite() {
            return None;
        }
        if !self.periodic[axis] {
            return Some(x);
        }
        let l = self.lengths[axis];
        if (0.0..l).contains(&x) {
            return Some(x);
        }
        if (x / l).abs() > MAX_WRAP_RATIO {
            return None;
        }
        let mut y = x - l * (x / l).floor();
        // Round-off can land exactly on L (x = -tiny) or a hair below 0.
        if y >= l {
            y -= l;
        }
        if y < 0.0 {
            y = 0.0;
        }
        Some(y)
    }

    /// Wraps flat positions (N × D) into the box: [`Error::CannotWrap`] for the first
    /// coordinate that cannot be wrapped (non-finite, or too many box lengths away).
    pub fn wrap_flat(&self, x: &mut [f64]) -> Result<()> {
        for (index, p) in x.chunks_exact_mut(D).enumerate() {
            for (axis, c) in p.iter_mut().enumerate() {
                let value = *c;
                *c = self.wrap_coordinate(axis, value).ok_or(Error::CannotWrap {
                    index,
                    axis,
                    value,
                    length: self.lengths[axis],
                })?;
            }
        }
        Ok(())
    }

    /// Wraps every position into the box, naming the first one that cannot be wrapped.
    pub fn wrap_all(&self, positions: &mut [[f64; D]]) -> Result<()> {
        for (index, p) in positions.iter_mut().enumerate() {
            for axis in 0..D {
                let value = p[axis];
                p[axis] = match self.wrap_coordinate(axis, value) {
                    Some(y) => y,
                    None if !value.is_finite() => {
                        return Err(Error::NonFinite {
                            what: "position coordinate",
                            index,
                            value,
                        })
                    }
                    None => {
                        return Err(Error::CannotWrap {
                            index,
                            axis,
                            value,
                            length: self.lengths[axis],
                        })
                    }
                };
            }
        }
        Ok(())
    }

    /// Minimum-image displacement `a - b` (both inside the box on periodic axes): on a
    /// periodic axis `d - L round(d / L)`, which for |d| < L is the branch-free form of "subtract
    /// L above L/2, add it below -L/2" and, rounding ties to even, exactly antisymmetric.
    #[inline]
    pub fn min_image(&self, a: &[f64; D], b: &[f64; D]) -> [f64; D] {
        std::array::from_fn(|k| {
            let x = a[k] - b[k];
            x - self.lengths[k] * round_fast(x * self.inv_periods[k])
        })
    }

    /// The lengths and the inverse periods (1 / L periodic, 0 open) that [`Self::min_image`]
    /// computes with, for loops that redo it lane-wise.
    pub(crate) fn image_factors(&self) -> (&[f64; D], &[f64; D]) {
        (&self.lengths, &self.inv_periods)
    }

    /// Whether every point within `reach` of `x` (minimum image) is also within `reach` of it
    /// without an image: `x` is farther than `reach` from each face of every periodic axis
    /// (with a relative margin of 1e-6 for the rounding of distances), so no pair of `x` with
    /// a point of the box within `reach` crosses a face, and [`Self::min_image`] of such a
    /// pair is the plain difference, bit for bit. False when `reach` is not below L / 2.
    #[inline]
    pub(crate) fn interior(&self, x: &[f64; D], reach: f64) -> bool {
        let r = reach * (1.0 + 1e-6);
        (0..D).all(|k| !self.periodic[k] || (x[k] > r && x[k] < self.lengths[k] - r))
    }

    /// Squared minimum-image distance.
    #[inline]
    pub fn distance_sq(&self, a: &[f64; D], b: &[f64; D]) -> f64 {
        self.min_image(a, b).iter().map(|x| x * x).sum()
    }

    /// Checks that a support radius fits every periodic axis (radius < L / 2), so that each
    /// pair interacts through one image only.
    pub fn check_support(&self, support: f64) -> Result<()> {
        for axis in 0..D {
            // A little room below L/2 for the neighbour search's rounding slack.
            if self.periodic[axis] && support * (1.0 + 1e-6) >= 0.5 * self.lengths[axis] {
                return Err(Error::SupportTooLarge {
                    support,
                    axis,
                    length: self.lengths[axis],
                });
            }
        }
        Ok(())
    }
}

/// Serde for fixed-size arrays of any length (serde derives only up to 32 and not for const D).
pub(crate) mod serde_arrays {
    use serde::de::Error as _;
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    pub fn serialize<S: Serializer, T: Serialize, const D: usize>(
        a: &[T; D],
        s: S,
    ) -> Result<S::Ok, S::Error> {
        a.as_slice().serialize(s)
    }

    pub fn deserialize<'de, De: Deserializer<'de>, T: Deserialize<'de>, const D: usize>(
        d: De,
    ) -> Result<[T; D], De::Error> {
        let v = Vec::<T>::deserialize(d)?;
        let n = v.len();
        v.try_into()
            .map_err(|_| De::Error::custom(format!("expected {D} entries, got {n}")))
    }
}

#[cfg(test)]
mod tests {
    use super::Domain;
    use crate::rng::Rng;

    /// A point `interior` for a reach has, with every point of the box within that reach
    /// (minimum image), a minimum image equal to the plain difference, bit for bit; points
    /// nearer a periodic face than the reach are not interior, points near an open face may
    /// be.
    #[test]
    fn interior_points_need_no_image() {
        let d = Domain::new([1.0, 0.5], [true, false]).unwrap();
        let reach = 0.1;
        let mut rng = Rng::new(3);
        let (mut inside, mut pairs) = (0, 0);
        for _ in 0..2000 {
            let x = [rng.uniform(), 0.5 * rng.uniform()];
            let near_face = x[0] <= reach || x[0] >= 1.0 - reach;
            let interior = d.interior(&x, reach);
            assert_eq!(interior, !near_face, "{x:?}");
            inside += interior as usize;
            for _ in 0..50 {
                // A point of the box within the reach of x, through the periodic face or not.
                let mut y = [
                    x[0] + reach * (2.0 * rng.uniform() - 1.0),
                    (x[1] + reach * (2.0 * rng.uniform() - 1.0)).clamp(0.0, 0.4999),
                ];
                d.wrap_all(std::slice::from_mut(&mut y)).unwrap();
                if d.distance_sq(&x, &y) >= reach * reach || !interior {
                    continue;
                }
                let m = d.min_image(&x, &y);
                for k in 0..2 {
                    assert_eq!(m[k].to_bits(), (x[k] - y[k]).to_bits(), "{x:?} {y:?}");
                }
                pairs += 1;
            }
        }
        assert!(inside > 1000 && pairs > 10_000, "{inside} {pairs}");
        // A reach of half the period or more leaves no point interior.
        assert!(!Domain::<2>::periodic_unit().interior(&[0.5, 0.5], 0.5));
    }
}
