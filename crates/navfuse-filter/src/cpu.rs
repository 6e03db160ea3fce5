//! The instruction set the filter runs in, chosen once: the only place that asks the CPU what
//! it has, and the only `unsafe` outside the propagation kernel.
//!
//! A job that wants a build for the best instruction set is written once, generic over an
//! [`Isa`] token, and handed to [`dispatch`]. On x86-64 with AVX2 and FMA, `dispatch` runs it
//! inside one function compiled for those features ([`Avx2Fma::run`]), so that everything the
//! job inlines (`#[inline(always)]` bodies) is compiled for them too; elsewhere it runs the
//! same job with [`Portable`]. The token travels down the call, so that nested calls neither
//! ask again nor leave the chosen build; a callee that is not inlined re-enters it with
//! `isa.run(job)` (no detection). Code that depends on the instruction set (the propagation
//! kernel) asks the token, not the CPU.
//!
//! Results: the only code whose arithmetic differs between the two is the propagation kernel,
//! which fuses multiply-adds on AVX2+FMA and does not in the portable build; elsewhere the same
//! operations compile to other instructions (Rust does not contract `a * b + c`), with
//! bit-identical results. The two builds' covariances therefore differ by rounding, about
//! 1e-12 relative per step (measured in the model's tests), not bit for bit.
//!
//! `NAVFUSE_PORTABLE=1` in the environment forces the portable build on any CPU (read once, at
//! the first dispatch), so that a machine with AVX2 can run the portable build's tests.

#[cfg(target_arch = "x86_64")]
use std::sync::atomic::{AtomicU8, Ordering};

/// The environment variable that forces the portable build (any value but empty or `0`).
pub const PORTABLE_ENV: &str = "NAVFUSE_PORTABLE";

mod sealed {
    pub trait Sealed {}
}

/// An instruction set the filter has a build for: a zero-sized token that only exists where
/// that build can run.
pub trait Isa: Copy + sealed::Sealed {
    /// Short name, for diagnostics.
    const NAME: &'static str;

    /// Run `job` compiled for this instruction set (the job's inlined bodies included).
    fn run<J: Job>(self, job: J) -> J::Output;

    /// The AVX2+FMA token, when this is it (known at compile time for each token type).
    #[cfg(target_arch = "x86_64")]
    fn avx2_fma(self) -> Option<Avx2Fma>;
}

/// Work written once for every instruction set (closures cannot be generic over one).
pub trait Job {
    type Output;
    /// Do the work with `isa`; implementations are `#[inline(always)]` so that the work is
    /// compiled inside the build that [`Isa::run`] enters.
    fn run<I: Isa>(self, isa: I) -> Self::Output;
}

/// Baseline x86-64 or any other target: no feature beyond what the target guarantees.
#[derive(Clone, Copy, Debug, Default)]
pub struct Portable;

impl sealed::Sealed for Portable {}

impl Isa for Portable {
    const NAME: &'static str = "portable";

    /// Out of line, as [`Avx2Fma::run`]'s build is: one copy of each job, not one inlined
    /// into every caller of a generic one.
    #[inline(never)]
    fn run<J: Job>(self, job: J) -> J::Output {
        job.run(self)
    }

    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    fn avx2_fma(self) -> Option<Avx2Fma> {
        None
    }
}

/// x86-64 with AVX2 and FMA. Only [`Avx2Fma::detect`] makes one (its field is private), and
/// only where the CPU has both: holding one is the proof that code compiled for them may run.
#[cfg(target_arch = "x86_64")]
#[derive(Clone, Copy, Debug)]
pub struct Avx2Fma(());

#[cfg(target_arch = "x86_64")]
impl sealed::Sealed for Avx2Fma {}

#[cfg(target_arch = "x86_64")]
impl Avx2Fma {
    /// The token, when this CPU has AVX2 and FMA and [`PORTABLE_ENV`] does not force the
    /// portable build. The answer is worked out once and cached: one atomic load afterwards.
    #[inline]
    pub fn detect() -> Option<Self> {
        match CHOICE.load(Ordering::Relaxed) {
            AVX2_FMA => Some(Avx2Fma(())),
            PORTABLE => None,
            _ => Self::detect_first(),
        }
    }

    #[cold]
    fn detect_first() -> Option<Self> {
        let isa = if portable_forced() {
            None
        } else {
            Self::cpu_has()
        };
        CHOICE.store(
            if isa.is_some() { AVX2_FMA } else { PORTABLE },
            Ordering::Relaxed,
        );
        isa
    }

    /// The token when the CPU has AVX2 and FMA, whatever [`PORTABLE_ENV`] says: for tests
    /// that compare the two builds.
    pub(crate) fn cpu_has() -> Option<Self> {
        (std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma"))
            .then_some(Avx2Fma(()))
    }
}

#[cfg(target_arch = "x86_64")]
impl Isa for Avx2Fma {
    const NAME: &'static str = "avx2+fma";

    #[inline(always)]
    fn run<J: Job>(self, job: J) -> J::Output {
        // SAFETY: calling a `#[target_feature]` function requires that the CPU has those
        // features. `self` exists only when `detect` found AVX2 and FMA on this CPU.
        #[allow(unsafe_code)]
        unsafe {
            run_avx2_fma(self, job)
        }
    }

    #[inline(always)]
    fn avx2_fma(self) -> Option<Avx2Fma> {
        Some(self)
    }
}

/// The one function compiled for AVX2 and FMA outside the kernel: the job's inlined bodies
/// are compiled for them inside it. Never inlined, not even into another job's build: a job
/// nested in a generic one (the prediction inside the navigator's per-sample path, generic
/// over its output sink) stays one function instead of a copy in each instance.
#[cfg(target_arch = "x86_64")]
#[inline(never)]
#[target_feature(enable = "avx2,fma")]
fn run_avx2_fma<J: Job>(isa: Avx2Fma, job: J) -> J::Output {
    job.run(isa)
}

/// Run `job` in the best build this CPU allows (see the module doc): the one dispatch point.
#[inline(always)]
pub fn dispatch<J: Job>(job: J) -> J::Output {
    #[cfg(target_arch = "x86_64")]
    if let Some(isa) = Avx2Fma::detect() {
        return isa.run(job);
    }
    Portable.run(job)
}

/// The name of the build [`dispatch`] chooses here ("avx2+fma" or "portable").
pub fn chosen() -> &'static str {
    struct Name;
    impl Job for Name {
        type Output = &'static str;
        fn run<I: Isa>(self, _: I) -> &'static str {
            I::NAME
        }
    }
    dispatch(Name)
}

#[cfg(target_arch = "x86_64")]
const AVX2_FMA: u8 = 1;
#[cfg(target_arch = "x86_64")]
const PORTABLE: u8 = 2;
/// 0 until the first detection, then [`AVX2_FMA`] or [`PORTABLE`].
#[cfg(target_arch = "x86_64")]
static CHOICE: AtomicU8 = AtomicU8::new(0);

/// Whether [`PORTABLE_ENV`] asks for the portable build.
fn portable_forced() -> bool {
    std::env::var_os(PORTABLE_ENV).is_some_and(|v| !v.is_empty() && v != "0")
}

#[cfg(test)]
mod tests {
    use super::*;

    /// CI runs the filter's tests a second time with `NAVFUSE_PORTABLE=1`: that run must
    /// really be in the portable build, and the other one in the CPU's best.
    #[test]
    fn the_environment_switch_decides_the_build() {
        if portable_forced() {
            assert_eq!(chosen(), "portable");
            return;
        }
        #[cfg(target_arch = "x86_64")]
        let best = if Avx2Fma::cpu_has().is_some() {
            Avx2Fma::NAME
        } else {
            Portable::NAME
        };
        #[cfg(not(target_arch = "x86_64"))]
        let best = Portable::NAME;
        assert_eq!(chosen(), best);
    }
}
