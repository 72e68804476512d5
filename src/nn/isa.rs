//! The instruction set the dense kernels run with, chosen at run time.
//!
//! The portable build targets the baseline of its architecture (x86-64: SSE2; aarch64: NEON).
//! On x86-64 the [`Linear`](super::Linear) kernels also exist compiled for AVX2 and for
//! AVX-512F, from the same source: the loops of [`dot`](super::dot) with their one fixed
//! summation order, only wider registers (16 lanes = two 8-wide AVX2 or one 16-wide AVX-512
//! register instead of four 4-wide SSE2 ones); on AVX2 the dot products run in register tiles
//! written with intrinsics (`nn::tile`: several rows and inputs at once, each pair in that same
//! order). Rust neither reassociates nor contracts
//! floating-point operations (no FMA unless asked for), so every instruction set gives the same
//! bits: a stream is bit-identical whichever the CPU picks, and the tests compare the kernels
//! bit for bit.
//!
//! [`active`] is the instruction set in use: [`Isa::detected`] (found once, a relaxed atomic
//! load afterwards: no lock, no system call on the tick path), unless [`set_active`] chose
//! another (benchmarks and tests; since the results are the same bits, switching never changes
//! a stream). AVX2 is preferred to AVX-512F: on the project's machine (AMD EPYC, Zen 4) the
//! AVX-512F build was no faster (the layers stream their weights from memory; `cargo bench
//! --bench tick -- "instruction set"`, docs/performance.md).

use std::sync::atomic::{AtomicU8, Ordering};

/// An instruction set the dense kernels can run with.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Isa {
    /// The build's baseline (x86-64 SSE2, aarch64 NEON, anything else scalar).
    Portable,
    /// x86-64 AVX2.
    Avx2,
    /// x86-64 AVX-512F.
    Avx512,
}

impl Isa {
    /// Every instruction set, the baseline first.
    pub const ALL: [Isa; 3] = [Isa::Portable, Isa::Avx2, Isa::Avx512];

    /// Short lower-case name (`"portable"`, `"avx2"`, `"avx512"`).
    pub fn name(self) -> &'static str {
        match self {
            Isa::Portable => "portable",
            Isa::Avx2 => "avx2",
            Isa::Avx512 => "avx512",
        }
    }

    /// Whether this CPU can run it (the baseline always can).
    pub fn is_supported(self) -> bool {
        match self {
            Isa::Portable => true,
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 => std::is_x86_feature_detected!("avx2"),
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => std::is_x86_feature_detected!("avx512f"),
            #[cfg(not(target_arch = "x86_64"))]
            _ => false,
        }
    }

    /// The instruction set the kernels use by default on this CPU: AVX2 when it has it, else
    /// AVX-512F when it has that (and not AVX2), else the baseline.
    pub fn detected() -> Isa {
        [Isa::Avx2, Isa::Avx512]
            .into_iter()
            .find(|i| i.is_supported())
            .unwrap_or(Isa::Portable)
    }

    fn code(self) -> u8 {
        match self {
            Isa::Portable => 1,
            Isa::Avx2 => 2,
            Isa::Avx512 => 3,
        }
    }
}

/// The chosen instruction set's code (0: not chosen yet).
static ACTIVE: AtomicU8 = AtomicU8::new(0);

/// The instruction set the kernels run with: [`Isa::detected`] unless [`set_active`] chose
/// another.
#[inline]
pub fn active() -> Isa {
    match ACTIVE.load(Ordering::Relaxed) {
        1 => Isa::Portable,
        2 => Isa::Avx2,
        3 => Isa::Avx512,
        _ => {
            let isa = Isa::detected();
            ACTIVE.store(isa.code(), Ordering::Relaxed);
            isa
        }
    }
}

/// Run the kernels with `isa` from now on, process-wide (for benchmarks and tests: every
/// instruction set gives the same bits). Returns `false` and changes nothing when the CPU does
/// not support it.
pub fn set_active(isa: Isa) -> bool {
    if !isa.is_supported() {
        return false;
    }
    ACTIVE.store(isa.code(), Ordering::Relaxed);
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_baseline_is_always_there_and_detection_picks_a_supported_set() {
        assert!(Isa::Portable.is_supported());
        assert!(Isa::detected().is_supported());
        assert!(active().is_supported());
        let names: Vec<_> = Isa::ALL.iter().map(|i| i.name()).collect();
        assert_eq!(names, ["portable", "avx2", "avx512"]);
        for isa in Isa::ALL {
            assert_eq!(set_active(isa), isa.is_supported());
        }
        assert!(set_active(Isa::detected()));
    }
}
