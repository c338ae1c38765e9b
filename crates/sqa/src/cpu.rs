//! What this CPU runs: the instruction-set features the vector kernels are compiled for.
//! Every kernel asks here, and nowhere else, before it runs code built for a feature.

/// AVX2 with fused multiply-adds: the hand-written AVX2 kernels and the compiler's AVX2 builds.
pub(crate) fn avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// AVX-512 F with fused multiply-adds: what the hand-written AVX-512 lane kernel is compiled for.
pub(crate) fn avx512f() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx512f") && std::arch::is_x86_feature_detected!("fma")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// AVX-512 F, VL, DQ and BW beside AVX2: the `Avx512` kernel's whole set (its colour build is
/// compiled for all of them).
pub(crate) fn avx512() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::is_x86_feature_detected as has;
        avx2() && has!("avx512f") && has!("avx512vl") && has!("avx512dq") && has!("avx512bw")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}
