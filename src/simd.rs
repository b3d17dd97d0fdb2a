//! Hot kernels built twice, for baseline x86-64 and for AVX2, and chosen once at run time.
//!
//! A release binary targets baseline x86-64 (SSE2), so it runs on any x86-64 machine, a cluster node
//! included. The hot loops gain from AVX2's four-wide f64 registers (the integrator's four-particle lanes,
//! the law pass's blocks), so [`run`] compiles the closure it is given a second time with AVX2 enabled
//! and calls that copy when the CPU has AVX2. Everything the closure inlines is compiled with it; calls
//! that stay out of line run their baseline code.
//!
//! **Same bits either way.** Enabling a target feature changes which instructions compute each operation,
//! not the operations: Rust never fuses `a * b + c` into an FMA on its own and never reorders
//! floating-point sums, so both copies round identically (checked by
//! `tests/simd_dispatch.rs::avx2_and_baseline_kernels_give_the_same_bits`). FMA is therefore not enabled.
//!
//! `GRIST_SIMD=baseline` in the environment forces the baseline copy (for timing the difference).

use std::sync::OnceLock;
use std::sync::atomic::{AtomicU8, Ordering};

/// Which copy [`run`] calls: 0 = not forced, 1 = baseline forced, 2 = AVX2 where available (test hook).
static FORCED: AtomicU8 = AtomicU8::new(0);

/// The kernel copy in use.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kernels {
    /// Baseline x86-64 (or a non-x86 target).
    Baseline,
    /// Compiled with AVX2 (x86-64 only, when the CPU has it).
    Avx2,
}

impl Kernels {
    /// The name printed in run headers and benchmark output.
    pub fn name(self) -> &'static str {
        match self {
            Kernels::Baseline => "baseline",
            Kernels::Avx2 => "avx2",
        }
    }
}

/// The copy this process uses: AVX2 when the CPU has it and `GRIST_SIMD` is not `baseline`.
pub fn kernels() -> Kernels {
    match FORCED.load(Ordering::Relaxed) {
        1 => return Kernels::Baseline,
        2 => return detected(),
        _ => {}
    }
    static CHOICE: OnceLock<Kernels> = OnceLock::new();
    *CHOICE.get_or_init(|| match std::env::var("GRIST_SIMD").as_deref() {
        Ok("baseline") => Kernels::Baseline,
        _ => detected(),
    })
}

/// Force the baseline copy (`true`) or the detected one (`false`) for the rest of the process, whatever
/// `GRIST_SIMD` says: for tests that compare the two copies.
pub fn force_baseline(on: bool) {
    FORCED.store(if on { 1 } else { 2 }, Ordering::Relaxed);
}

fn detected() -> Kernels {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        return Kernels::Avx2;
    }
    Kernels::Baseline
}

/// Evaluate an expression (usually a block: the whole body of one chunk of a parallel pass, not one
/// element, so the check costs nothing next to the work), compiled with AVX2 when [`kernels`] says so.
///
/// The expression is written out twice, once in a closure called directly and once in a closure called
/// by an AVX2 function: each closure then has one call site and is inlined into its caller, so the AVX2
/// copy really is compiled with AVX2. (One closure called from both paths stays out of line, compiled
/// for the baseline only.)
#[macro_export]
macro_rules! wide {
    ($body:expr) => {{
        #[cfg(target_arch = "x86_64")]
        let r = if $crate::simd::kernels() == $crate::simd::Kernels::Avx2 {
            // SAFETY: `kernels` returns Avx2 only when the CPU has AVX2.
            unsafe { $crate::simd::run_avx2(|| $body) }
        } else {
            (|| $body)()
        };
        #[cfg(not(target_arch = "x86_64"))]
        let r = (|| $body)();
        r
    }};
}

/// Call `f` from a function compiled with AVX2 (see [`wide!`]).
///
/// # Safety
/// The CPU must have AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[doc(hidden)]
pub unsafe fn run_avx2<R>(f: impl FnOnce() -> R) -> R {
    f()
}
