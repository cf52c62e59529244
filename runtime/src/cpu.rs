//! Which build of the float passes a policy runs: the portable one (the target's baseline:
//! SSE2 on x86-64) or, on an x86-64 CPU and OS that support them, the same source compiled for
//! AVX2 and FMA — chosen at run time, once, when a blob is parsed ([`Kernels::detect`]), and
//! kept in the [`Policy`](crate::Policy) as a value.
//!
//! The AVX2 build is not other arithmetic: `act` and the relevance pass are compiled a second
//! time with 8-wide vectors and three-operand instructions, and every output is the same
//! sequence of f32 operations in the same order (Rust never fuses a multiply and an add into an
//! FMA by itself, and no kernel asks for one). So both builds give bit-identical actions and
//! relevance (`firmware/check/tests/kernels.rs`, every shipped blob and twin), and the
//! Cortex-M4F check stays bit-identical to x86-64 whichever the host picked. What the wider
//! vectors save is measured in `benches/README.md` ("Host SIMD").
//!
//! The `unsafe` of the choice (reading XCR0, and the two calls into the AVX2 build of `act`
//! and of relevance): calling the AVX2 build is sound only on a CPU that has AVX2
//! and FMA and an OS that saves the YMM registers. [`Kernels::Avx2`] reaches a policy only
//! through [`Kernels::detect`] or [`Policy::set_kernels`](crate::Policy::set_kernels), which
//! both check exactly that (CPUID leaves 1 and 7, XCR0).

/// A build of the float passes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Kernels {
    /// The target's baseline (SSE2 on x86-64); every target has it.
    #[default]
    Portable,
    /// The same passes compiled for AVX2 and FMA (x86-64 only).
    Avx2,
}

impl Kernels {
    /// Every build, portable first.
    pub const ALL: [Kernels; 2] = [Kernels::Portable, Kernels::Avx2];

    /// The fastest build this CPU runs.
    pub fn detect() -> Kernels {
        if avx2_fma() { Kernels::Avx2 } else { Kernels::Portable }
    }

    /// Whether this CPU and OS can run the build.
    pub fn available(self) -> bool {
        match self {
            Kernels::Portable => true,
            Kernels::Avx2 => avx2_fma(),
        }
    }

    /// Its name, as benchmarks and reports print it.
    pub fn name(self) -> &'static str {
        match self {
            Kernels::Portable => "portable",
            Kernels::Avx2 => "avx2",
        }
    }
}

/// AVX2 and FMA in CPUID, and the YMM state enabled by the OS (XCR0 bits 1 and 2).
#[cfg(target_arch = "x86_64")]
fn avx2_fma() -> bool {
    use core::arch::x86_64::{__cpuid, __cpuid_count};
    if __cpuid(0).eax < 7 {
        return false;
    }
    let ecx = __cpuid(1).ecx;
    let bit = |r: u32, b: u32| r >> b & 1 == 1;
    let (fma, osxsave, avx) = (bit(ecx, 12), bit(ecx, 27), bit(ecx, 28));
    let avx2 = bit(__cpuid_count(7, 0).ebx, 5);
    fma && osxsave && avx && avx2 && xcr0() & 0b110 == 0b110
}

#[cfg(not(target_arch = "x86_64"))]
fn avx2_fma() -> bool {
    false
}

/// The OS's extended-state mask (XCR0). Called only when CPUID reports OSXSAVE.
#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code)]
fn xcr0() -> u64 {
    #[target_feature(enable = "xsave")]
    fn read() -> u64 {
        // Safety: `xgetbv` exists when the CPU has XSAVE, which this function's feature states.
        unsafe { core::arch::x86_64::_xgetbv(0) }
    }
    // Safety: the caller saw CPUID.1:ECX.OSXSAVE, so the CPU has XSAVE and the OS has enabled
    // `xgetbv`.
    unsafe { read() }
}
