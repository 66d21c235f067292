//! Runtime dispatch of the filter's hot loops to the widest vector instructions the CPU has,
//! without `unsafe` in this crate: [`vectorised`] runs a [`Kernel`] through [`pulp::Arch`], which
//! checks the CPU and calls it from a function compiled for x86-64-v4 (AVX-512: eight `f64`
//! lanes and 32 vector registers) or, without AVX-512, x86-64-v3 (AVX2, FMA, ...: four lanes),
//! so the loops inlined into the kernel are auto-vectorised that wide instead of the baseline's
//! two. Where the CPU lacks both (or on another architecture) the kernel runs as is. Measured
//! on an AVX-512 machine (AMD EPYC, Zen 4): the v4 path takes 6-8% less time per filter step
//! than the v3 one at 1000 particles, 10-15% at 10 000.
//!
//! The results are the same bits on every path: Rust never contracts `a * b + c` into a fused
//! multiply-add on its own (only `mul_add` does), so enabling FMA changes no arithmetic, and a
//! vectorised loop does per element exactly what the scalar one does. Reductions whose order
//! matters are written with explicit lanes (or kept sequential) by the callers, never left to
//! the vector width.
//!
//! A kernel is a struct, not a closure: only code inlined into the dispatched function is
//! compiled for its instruction set, and a closure cannot be marked `#[inline(always)]` (a
//! closure's body was measured to stay out of line, in baseline code). So [`Kernel::run`] and
//! everything it calls in the hot loop are `#[inline(always)]`.

/// A hot loop to run under [`vectorised`]; `run` must be `#[inline(always)]`.
pub(super) trait Kernel {
    /// What the loop returns.
    type Output;
    /// The loop.
    fn run(self) -> Self::Output;
}

/// Adapts a [`Kernel`] to pulp's dispatch.
struct Dispatch<K>(K);

impl<K: Kernel> pulp::WithSimd for Dispatch<K> {
    type Output = K::Output;

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) -> K::Output {
        self.0.run()
    }
}

/// Runs `kernel` compiled for the best instruction set available (see the module docs).
#[inline(always)]
pub(super) fn vectorised<K: Kernel>(kernel: K) -> K::Output {
    pulp::Arch::new().dispatch(Dispatch(kernel))
}

/// Runs `kernel` like [`vectorised`], but never with AVX-512: compiled for x86-64-v3 where the
/// CPU has it, as is otherwise. For loops whose AVX-512 code was measured slower (the weighted
/// statistics: their sums are in particle order, so the wider vectors only add shuffles).
#[inline(always)]
pub(super) fn vectorised_v3<K: Kernel>(kernel: K) -> K::Output {
    #[cfg(any(target_arch = "x86", target_arch = "x86_64"))]
    if let Some(simd) = pulp::x86::V3::try_new() {
        return pulp::Simd::vectorize(simd, Dispatch(kernel));
    }
    kernel.run()
}
