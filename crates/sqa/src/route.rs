//! Which code path anneals a call: one pure function of the call's facts ([`Call`]) that
//! returns the [`Route`], so that "which kernel runs this" is decided here and nowhere else.
//! The annealer gathers the facts (the kernel, the sweep order, the precision, the reads, what
//! the hand-written kernels take of the layout) and executes the route; the kernels below run
//! what they are given.
//!
//! Every route gives the same samples bit for bit (the identity tests compare each kernel with
//! the scalar one); routes differ only in speed, so the rules below are the measured fastest
//! (`docs/PERFORMANCE.md`).

use crate::dispatch::Kernel;
use crate::lane::NARROW;
use crate::params::{Precision, SweepOrder};

/// A fact about both lane-block widths: narrow blocks (8 reads) and wide ones (16).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub(crate) struct ByWidth {
    /// Blocks of [`NARROW`] reads.
    pub(crate) narrow: bool,
    /// Blocks of [`crate::lane::WIDE`] reads.
    pub(crate) wide: bool,
}

/// What the route of a call depends on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Call {
    /// The kernel: the forced one, or the fastest this CPU runs.
    pub(crate) kernel: Kernel,
    /// Whether it was forced (`Annealer::with_kernel`, or the process's forced kernel).
    pub(crate) forced: bool,
    /// The arithmetic of the anneal.
    pub(crate) precision: Precision,
    /// The sweep order.
    pub(crate) sweep: SweepOrder,
    /// Spins of the problem.
    pub(crate) spins: usize,
    /// Reads of the call.
    pub(crate) reads: usize,
    /// An observer watches the flips (tests): the hand-written colour kernel reports none.
    pub(crate) watched: bool,
    /// The hand-written AVX-512 lane kernel has this block's shape (`f32` x 16, `f64` x 8 or
    /// 16) and runs the layout here (CPU, spins, couplings whose double is finite).
    pub(crate) avx512_fits: ByWidth,
    /// The hand-written AVX2 lane kernel (`f64`) runs the layout in blocks of this width here.
    pub(crate) avx2_fits: ByWidth,
}

/// The code that anneals a lane block.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum LaneCode {
    /// The compiler's code for the baseline CPU.
    Baseline,
    /// The compiler's code built for AVX2 and FMA.
    Avx2Compiled,
    /// The hand-written AVX2 kernel (`lanes/avx2.rs`, `f64`).
    Avx2Written,
    /// The hand-written AVX-512 kernel (`lanes/avx512.rs`).
    Avx512Written,
}

/// The code of a colour-class anneal (one read, spins in lanes).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum ColourCode {
    /// The generic body for the baseline CPU.
    Baseline,
    /// The generic body built for AVX2 and FMA.
    Avx2Compiled,
    /// The hand-written AVX2 anneal (`colour/avx2.rs`, `f64`, no observer).
    Avx2Written,
    /// The generic body built for AVX-512.
    Avx512Compiled,
}

/// Reads in lane blocks: the code of each width, and whether only narrow blocks are used.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Lanes {
    /// The code of narrow blocks.
    pub(crate) narrow: LaneCode,
    /// The code of wide blocks.
    pub(crate) wide: LaneCode,
    /// Every read in narrow blocks (`f64` sequential sweeps on the AVX2 kernel: two narrow
    /// blocks take less time than a wide one there).
    pub(crate) narrow_only: bool,
}

/// How a call is annealed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Route {
    /// One read at a time, the scalar reference kernel.
    Scalar,
    /// Reads in lane blocks.
    Lanes(Lanes),
    /// Colour classes: one read at a time, a class's spins in lanes.
    Colour(ColourCode),
}

/// The route of `call`.
pub(crate) fn route(call: &Call) -> Route {
    let vector = matches!(call.kernel, Kernel::Avx2 | Kernel::Avx512);
    let random_sites_pay = call.forced
        || (call.kernel == Kernel::Avx512 && call.avx512_fits.wide)
        || (vector && call.reads >= NARROW);
    match call.sweep {
        SweepOrder::ColourClasses => Route::Colour(colour_code(call)),
        _ if call.kernel == Kernel::Scalar || call.spins == 0 => Route::Scalar,
        // Random sites pay in lanes where the AVX-512 kernel runs them, or on a vector kernel
        // when the reads fill a narrow block (each lane costs about what a scalar read does:
        // spare lanes would be paid in full; on the baseline CPU the scalar kernel is as fast).
        SweepOrder::RandomSite if !random_sites_pay => Route::Scalar,
        _ => Route::Lanes(Lanes {
            narrow: lane_code(call, false),
            wide: lane_code(call, true),
            narrow_only: call.kernel == Kernel::Avx2
                && call.sweep == SweepOrder::Sequential
                && call.precision == Precision::F64,
        }),
    }
}

/// The code of a lane block, wide or narrow: the hand-written AVX-512 kernel where it fits; on
/// a vector kernel the hand-written AVX2 one where it fits (random sites in both widths,
/// sequential sweeps in narrow blocks only: in wide ones the compiler's code is as fast), else
/// the compiler's AVX2 code; on the baseline kernel the compiler's baseline code.
fn lane_code(call: &Call, wide: bool) -> LaneCode {
    let of = |fits: ByWidth| if wide { fits.wide } else { fits.narrow };
    match call.kernel {
        Kernel::Avx512 if of(call.avx512_fits) => LaneCode::Avx512Written,
        Kernel::Avx2 | Kernel::Avx512
            if of(call.avx2_fits) && (!wide || call.sweep == SweepOrder::RandomSite) =>
        {
            LaneCode::Avx2Written
        }
        Kernel::Avx2 | Kernel::Avx512 => LaneCode::Avx2Compiled,
        Kernel::Scalar | Kernel::Baseline => LaneCode::Baseline,
    }
}

/// The colour code: the hand-written AVX2 anneal for unwatched `f64` reads on the AVX2
/// kernel, else the generic body built for the kernel.
fn colour_code(call: &Call) -> ColourCode {
    match call.kernel {
        Kernel::Avx2 if !call.watched && call.precision == Precision::F64 => {
            ColourCode::Avx2Written
        }
        Kernel::Avx2 => ColourCode::Avx2Compiled,
        Kernel::Avx512 => ColourCode::Avx512Compiled,
        Kernel::Scalar | Kernel::Baseline => ColourCode::Baseline,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ColourCode as C;
    use LaneCode as L;

    const ALL: ByWidth = ByWidth {
        narrow: true,
        wide: true,
    };
    const NONE: ByWidth = ByWidth {
        narrow: false,
        wide: false,
    };

    fn call(kernel: Kernel, sweep: SweepOrder, precision: Precision) -> Call {
        Call {
            kernel,
            forced: false,
            precision,
            sweep,
            spins: 128,
            reads: 16,
            watched: false,
            avx512_fits: NONE,
            avx2_fits: NONE,
        }
    }

    fn lanes(narrow: LaneCode, wide: LaneCode, narrow_only: bool) -> Route {
        Route::Lanes(Lanes {
            narrow,
            wide,
            narrow_only,
        })
    }

    /// The routing table: every kernel, sweep order and precision at the facts of an AVX-512
    /// machine (both hand-written kernels fit where they have the shape), of an AVX2 one, and
    /// the cases that send a call to the scalar kernel.
    #[test]
    fn the_routing_table() {
        use Kernel::*;
        use Precision::{F32, F64};
        use SweepOrder::{ColourClasses as Colour, RandomSite as Random, Sequential};
        let f64_facts = |c: Call| Call {
            avx512_fits: if c.kernel == Avx512 { ALL } else { NONE },
            avx2_fits: ALL,
            ..c
        };
        let f32_facts = |c: Call| Call {
            avx512_fits: ByWidth {
                narrow: false,
                wide: c.kernel == Avx512,
            },
            ..c
        };
        let table: &[(Kernel, SweepOrder, Precision, Route)] = &[
            (Scalar, Sequential, F64, Route::Scalar),
            (Scalar, Random, F64, Route::Scalar),
            (Scalar, Colour, F64, Route::Colour(C::Baseline)),
            (
                Baseline,
                Sequential,
                F64,
                lanes(L::Baseline, L::Baseline, false),
            ),
            (Baseline, Random, F64, Route::Scalar),
            (Baseline, Colour, F64, Route::Colour(C::Baseline)),
            (
                Avx2,
                Sequential,
                F64,
                lanes(L::Avx2Written, L::Avx2Compiled, true),
            ),
            (
                Avx2,
                Random,
                F64,
                lanes(L::Avx2Written, L::Avx2Written, false),
            ),
            (Avx2, Colour, F64, Route::Colour(C::Avx2Written)),
            (
                Avx2,
                Sequential,
                F32,
                lanes(L::Avx2Compiled, L::Avx2Compiled, false),
            ),
            (
                Avx2,
                Random,
                F32,
                lanes(L::Avx2Compiled, L::Avx2Compiled, false),
            ),
            (Avx2, Colour, F32, Route::Colour(C::Avx2Compiled)),
            (
                Avx512,
                Sequential,
                F64,
                lanes(L::Avx512Written, L::Avx512Written, false),
            ),
            (
                Avx512,
                Random,
                F64,
                lanes(L::Avx512Written, L::Avx512Written, false),
            ),
            (Avx512, Colour, F64, Route::Colour(C::Avx512Compiled)),
            (
                Avx512,
                Sequential,
                F32,
                lanes(L::Avx2Compiled, L::Avx512Written, false),
            ),
            (Avx512, Colour, F32, Route::Colour(C::Avx512Compiled)),
        ];
        for &(kernel, sweep, precision, expected) in table {
            let c = call(kernel, sweep, precision);
            let c = if precision == F64 {
                f64_facts(c)
            } else {
                f32_facts(c)
            };
            assert_eq!(route(&c), expected, "{kernel} {sweep:?} {precision:?}");
        }
        // Where the hand-written kernels do not fit, the compiler's code runs.
        let c = call(Avx512, Random, F64);
        assert_eq!(route(&c), lanes(L::Avx2Compiled, L::Avx2Compiled, false));
        // Random sites with fewer reads than a narrow block: scalar unless forced, or unless
        // the AVX-512 kernel takes the layout.
        let few = Call {
            reads: NARROW - 1,
            avx2_fits: ALL,
            ..call(Avx2, Random, F64)
        };
        assert_eq!(route(&few), Route::Scalar);
        let forced = Call {
            forced: true,
            ..few
        };
        assert_eq!(route(&forced), lanes(L::Avx2Written, L::Avx2Written, false));
        let baseline = Call {
            forced: true,
            ..call(Baseline, Random, F64)
        };
        assert_eq!(route(&baseline), lanes(L::Baseline, L::Baseline, false));
        let wide = Call {
            reads: 1,
            avx512_fits: ALL,
            ..call(Avx512, Random, F64)
        };
        assert!(matches!(route(&wide), Route::Lanes(_)));
        // A problem without spins, and an observer on the colour path.
        let empty = Call {
            spins: 0,
            ..call(Avx2, Sequential, F64)
        };
        assert_eq!(route(&empty), Route::Scalar);
        let watched = Call {
            watched: true,
            ..call(Avx2, Colour, F64)
        };
        assert_eq!(route(&watched), Route::Colour(C::Avx2Compiled));
    }
}
