//! The value parsers of the flags: names (each flag lists its names in `--help` and in its
//! error) and numbers.

use clap::builder::{PossibleValuesParser, TypedValueParser};
use lmc_sph::named::{names, Named};

/// A parser for the names of `T` (a kernel, a solver, ...): `--help` and a mistyped value
/// list them all.
pub fn named<T: Named + Clone + Send + Sync>() -> impl TypedValueParser<Value = T> {
    PossibleValuesParser::new(names::<T>())
        .map(|s| T::from_name(&s).expect("clap only passes the names it lists"))
}

/// Parses a finite, strictly positive float.
pub fn positive(s: &str) -> Result<f64, String> {
    let v = number(s)?;
    if v > 0.0 {
        Ok(v)
    } else {
        Err(format!("{v} must be finite and positive"))
    }
}

/// Parses a finite float that is not negative.
pub fn non_negative(s: &str) -> Result<f64, String> {
    let v = number(s)?;
    if v >= 0.0 {
        Ok(v)
    } else {
        Err(format!("{v} must be finite and not negative"))
    }
}

/// Parses a finite float (any sign).
pub fn finite(s: &str) -> Result<f64, String> {
    number(s)
}

fn number(s: &str) -> Result<f64, String> {
    let v: f64 = s
        .trim()
        .parse()
        .map_err(|e| format!("'{s}' is not a number ({e})"))?;
    if v.is_finite() {
        Ok(v)
    } else {
        Err(format!("{v} must be finite"))
    }
}

/// Parses a particle count (at least 1), written as an integer or a whole number in
/// scientific notation (1e5, 2.5e4).
pub fn count(s: &str) -> Result<usize, String> {
    let t = s.trim();
    let n = match t.parse::<usize>() {
        Ok(n) => n,
        Err(e) => match t.parse::<f64>() {
            Ok(x) if x.fract() == 0.0 && (0.0..9.0e15).contains(&x) => x as usize,
            _ => return Err(format!("'{s}' is not a particle count ({e})")),
        },
    };
    if n == 0 {
        return Err("the particle count must be at least 1".into());
    }
    Ok(n)
}
