//! Which instruction set the hot pair loops run with, chosen at run time.
//!
//! The crate is built for baseline x86-64 (2-wide SSE2), but the kernel loops vectorise four
//! wide under AVX2. Each such loop is compiled twice from one `#[inline(always)]` body: once
//! as is and once inside a `#[target_feature(enable = "avx2")]` wrapper, and [`wide`] picks
//! one. Rust never fuses a multiply and an add on its own, so both versions do the same
//! operations in the same order: the results are bit-identical whichever runs (a unit test
//! in each operator checks it).
//!
//! Set the environment variable `LMC_SPH_PORTABLE=1` to force the baseline loops (to measure
//! what the wide ones buy).
//!
//! The software prefetch of the CSR streams ([`prefetch_pays`]) is chosen here too, by CPU
//! and row length, and `LMC_SPH_PREFETCH=0` or `1` forces it; it changes no result, only the
//! time.

use std::sync::OnceLock;

/// True when the wide (AVX2) loops may run: the CPU has AVX2 and `LMC_SPH_PORTABLE` is not
/// set to `1`. Decided once per process.
pub fn wide() -> bool {
    static WIDE: OnceLock<bool> = OnceLock::new();
    *WIDE.get_or_init(|| {
        let portable = std::env::var_os("LMC_SPH_PORTABLE").is_some_and(|v| v == "1");
        !portable && detected()
    })
}

#[cfg(target_arch = "x86_64")]
fn detected() -> bool {
    std::arch::is_x86_feature_detected!("avx2")
}

#[cfg(not(target_arch = "x86_64"))]
fn detected() -> bool {
    false
}

/// Whether the cached-weights product and the incomplete-Cholesky sweeps ask for their
/// index and value lines ahead ([`prefetch_ahead`], [`prefetch_behind`]), for a stream of
/// short rows or of `long_rows` (the sweeps of a factor with many entries a row). Measured
/// to pay on the Intel Xeon and the earlier AMD EPYC VMs; on AMD family 1Ah (Zen 5) to cost
/// on short rows (its hardware prefetcher keeps those streams ahead alone) and to pay on long
/// ones (docs/benchmarks.md §8). `LMC_SPH_PREFETCH=0` or `1` forces it off or on everywhere.
/// The CPU and the variable are read once per process.
pub(crate) fn prefetch_pays(long_rows: bool) -> bool {
    static CHOICE: OnceLock<(Option<bool>, bool)> = OnceLock::new();
    let (forced, short_rows_pay) = *CHOICE.get_or_init(|| {
        let forced = match std::env::var_os("LMC_SPH_PREFETCH") {
            Some(v) if v == "0" => Some(false),
            Some(v) if v == "1" => Some(true),
            _ => None,
        };
        (forced, !zen5_or_later())
    });
    forced.unwrap_or(long_rows || short_rows_pay)
}

/// True for the CPUID vendor registers (EBX, EDX, ECX of leaf 0) and signature (EAX of leaf
/// 1) of an AMD CPU of family 1Ah or later.
#[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
fn amd_family_1ah_or_later((ebx, edx, ecx): (u32, u32, u32), signature: u32) -> bool {
    // "AuthenticAMD" in EBX, EDX, ECX.
    let amd = (ebx, edx, ecx) == (0x6874_7541, 0x6974_6e65, 0x444d_4163);
    let base = (signature >> 8) & 0xf;
    let family = if base == 0xf {
        base + ((signature >> 20) & 0xff)
    } else {
        base
    };
    amd && family >= 0x1a
}

/// True on an AMD CPU of family 1Ah or later.
#[cfg(target_arch = "x86_64")]
fn zen5_or_later() -> bool {
    use std::arch::x86_64::__cpuid;
    // SAFETY: CPUID exists on every x86-64 CPU; leaves 0 and 1 always do.
    #[allow(unused_unsafe)]
    let (vendor, signature) = unsafe { (__cpuid(0), __cpuid(1).eax) };
    amd_family_1ah_or_later((vendor.ebx, vendor.edx, vendor.ecx), signature)
}

#[cfg(not(target_arch = "x86_64"))]
fn zen5_or_later() -> bool {
    false
}

/// How far ahead of a row the CSR-like sweeps prefetch their index and value streams, in
/// entries: about 4 KB of f64 values, far enough that the lines arrive before the sweep
/// does, where [`prefetch_pays`] (the figures are in docs/benchmarks-notes.md).
pub(crate) const PREFETCH_AHEAD: usize = 512;

/// Asks for the cache line of `v[at]` (a hint: nothing happens where `at` is out of range or
/// the target has no prefetch).
#[inline(always)]
pub(crate) fn prefetch<T>(v: &[T], at: usize) {
    #[cfg(target_arch = "x86_64")]
    if at < v.len() {
        // SAFETY: SSE is part of x86-64; a prefetch reads nothing and cannot fault, and the
        // address is inside `v`.
        unsafe {
            std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>(
                v.as_ptr().add(at) as *const i8,
            )
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = (v, at);
}

/// Asks for the cache lines of `v[start + PREFETCH_AHEAD .. end + PREFETCH_AHEAD]`: called
/// for consecutive ranges (the rows of a CSR array, in order), it asks for every line of the
/// stream once or twice, [`PREFETCH_AHEAD`] entries before the sweep reaches it.
#[inline(always)]
pub(crate) fn prefetch_ahead<T>(v: &[T], start: usize, end: usize) {
    let shifted = (start + PREFETCH_AHEAD, end + PREFETCH_AHEAD);
    every_line(v.len(), shifted, line_entries::<T>(), |at| prefetch(v, at));
}

/// [`prefetch_ahead`] for a sweep that walks its rows backwards: the lines of
/// `v[start - PREFETCH_AHEAD .. end - PREFETCH_AHEAD]`.
#[inline(always)]
pub(crate) fn prefetch_behind<T>(v: &[T], start: usize, end: usize) {
    let shifted = (
        start.saturating_sub(PREFETCH_AHEAD),
        end.saturating_sub(PREFETCH_AHEAD),
    );
    every_line(v.len(), shifted, line_entries::<T>(), |at| prefetch(v, at));
}

/// Entries of `T` in a 64-byte cache line (at least one).
const fn line_entries<T>() -> usize {
    let size = std::mem::size_of::<T>();
    if size == 0 || size >= 64 {
        1
    } else {
        64 / size
    }
}

/// `f(at)` for at = start, start + step, ... below `end` and `len`: one entry of each line
/// the range touches, but for a last partial line that the next range's first entry shares.
#[inline(always)]
fn every_line(len: usize, (start, end): (usize, usize), step: usize, mut f: impl FnMut(usize)) {
    let stop = end.min(len);
    let mut at = start;
    while at < stop {
        f(at);
        at += step;
    }
}

/// Defines a loop compiled twice from one body: `$body<const WIDE: bool, ..>` with the given
/// block (inlined into both builds; `WIDE` is true in the AVX2 one, so the body may call
/// AVX2-only helpers such as the `_avx2` row kernels of [`crate::kernel`]), `$wide`, its AVX2
/// build, and `$pick(wide, ..)`, which calls `$wide` when `wide` is true and the CPU allows
/// it (pass [`wide()`]; tests pass false to compare) and `$body::<false, ..>` otherwise.
macro_rules! multiversion {
    (
        $(#[$meta:meta])*
        fn $pick:ident / $wide:ident = $body:ident
        <$($g:ident : $b:path),* ; $(const $c:ident : usize),*>
        ($($arg:ident : $ty:ty),* $(,)?) $(-> $ret:ty)?
        $block:block
    ) => {
        $(#[$meta])*
        #[allow(clippy::too_many_arguments)]
        fn $pick<$($g: $b,)* $(const $c: usize,)*>(wide: bool, $($arg: $ty),*) $(-> $ret)? {
            #[cfg(target_arch = "x86_64")]
            if wide && $crate::simd::wide() {
                // SAFETY: `wide()` checked at run time that the CPU has AVX2.
                return unsafe { $wide::<$($g,)* $($c,)*>($($arg),*) };
            }
            $body::<false, $($g,)* $($c,)*>($($arg),*)
        }

        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx2")]
        #[allow(clippy::too_many_arguments)]
        unsafe fn $wide<$($g: $b,)* $(const $c: usize,)*>($($arg: $ty),*) $(-> $ret)? {
            $body::<true, $($g,)* $($c,)*>($($arg),*)
        }

        #[inline(always)]
        #[allow(clippy::too_many_arguments)]
        fn $body<const WIDE: bool, $($g: $b,)* $(const $c: usize,)*>($($arg: $ty),*) $(-> $ret)?
        $block
    };
}
pub(crate) use multiversion;

#[cfg(test)]
mod tests {
    use super::*;

    /// The family decoding of CPUID: base family 0xF plus the extended family (AMD Zen 5
    /// Turin, 1Ah; Zen 3 Milan, 19h; Zen 2 Rome, 17h), the base family alone otherwise (an
    /// Intel Xeon, family 6 with an extended model), and only for AMD's vendor string.
    #[test]
    fn cpu_family_decoding() {
        let amd = (0x6874_7541, 0x6974_6e65, 0x444d_4163);
        let intel = (0x756e_6547, 0x4965_6e69, 0x6c65_746e); // "GenuineIntel"
        assert!(amd_family_1ah_or_later(amd, 0x00B0_0F00 | 0x0002_0010));
        assert!(amd_family_1ah_or_later(amd, 0x00C0_0F00));
        assert!(!amd_family_1ah_or_later(amd, 0x00A0_0F11));
        assert!(!amd_family_1ah_or_later(amd, 0x0083_0F10));
        assert!(!amd_family_1ah_or_later(intel, 0x0005_0654));
        assert!(!amd_family_1ah_or_later(intel, 0x00B0_0F00));
    }

    /// Rows of varying length walked forwards (and backwards) ask for every cache line of
    /// the shifted stream, whatever the array's alignment to the lines: each entry in
    /// [PREFETCH_AHEAD, len) (and [0, len - PREFETCH_AHEAD)) shares its line with an entry
    /// asked for, but for the stream's last line. A stride of a line and one entry, or
    /// ranges not shifted alike at both ends, leave lines out.
    #[test]
    fn consecutive_rows_ask_for_every_line() {
        let step = line_entries::<f64>();
        assert_eq!(
            (step, line_entries::<u32>(), line_entries::<[u8; 100]>()),
            (8, 16, 1)
        );
        let lengths = [0, 1, 3, 7, 8, 9, 15, 16, 17, 28, 31, 64, 113];
        let mut bounds = vec![0];
        for k in 0..400 {
            bounds.push(bounds[k] + lengths[(k * 7) % lengths.len()]);
        }
        let len = bounds[bounds.len() - 1];
        for misalign in 0..step {
            let line = |at: usize| (at + misalign) / step;
            let mut asked = vec![false; line(len) + 1];
            for w in bounds.windows(2) {
                let shifted = (w[0] + PREFETCH_AHEAD, w[1] + PREFETCH_AHEAD);
                every_line(len, shifted, step, |at| asked[line(at)] = true);
            }
            // (The line of the last entry may be left out: no range follows to share it.)
            let last = line(len - 1);
            let miss = (PREFETCH_AHEAD..len).find(|&t| !asked[line(t)] && line(t) != last);
            assert!(miss.is_none(), "{misalign}: {miss:?}");
            let mut back = vec![false; line(len) + 1];
            for w in bounds.windows(2).rev() {
                let shifted = (
                    w[0].saturating_sub(PREFETCH_AHEAD),
                    w[1].saturating_sub(PREFETCH_AHEAD),
                );
                every_line(len, shifted, step, |at| back[line(at)] = true);
            }
            let last = line(len - PREFETCH_AHEAD - 1);
            let miss = (0..len - PREFETCH_AHEAD).find(|&t| !back[line(t)] && line(t) != last);
            assert!(miss.is_none(), "{misalign}: {miss:?}");
        }
    }
}
