//! The kernels: which compiled code the annealer may run, chosen per CPU at run time, or
//! forced (for checks and benchmarks) by [`crate::Annealer::with_kernel`], or for a whole
//! process by [`Kernel::force_for_process`], which binaries call with the kernel the
//! `SQA_KERNEL` environment variable names ([`Kernel::force_from_env`]). An annealer never
//! reads the environment itself; only those two functions do, when a binary calls them.

use std::fmt;
use std::str::FromStr;

use crate::error::{Result, SqaError};

/// The environment variable binaries read to force a kernel for every annealer of the process
/// ([`Kernel::force_from_env`]).
pub const KERNEL_VARIABLE: &str = "SQA_KERNEL";

/// The code paths the annealer is compiled for. Every one gives the same numbers, bit for bit
/// (the crate's tests compare each kernel this CPU runs with [`Kernel::Scalar`]); they differ
/// only in speed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Kernel {
    /// One read at a time, no vector lanes: the reference kernel.
    Scalar,
    /// Reads in vector lanes (colour classes: spins in lanes), the compiler's code for the
    /// baseline CPU (SSE2 on x86-64).
    Baseline,
    /// AVX2 with fused multiply-adds: the hand-written kernels in `f64` (random sites,
    /// sequential sweeps in blocks of 8 reads, colour classes), the compiler's lane code built
    /// for AVX2 in `f32`.
    Avx2,
    /// AVX-512 (F, VL, DQ, BW): the hand-written lane kernel, the colour kernel's AVX-512 build.
    Avx512,
}

impl Kernel {
    /// Every kernel, slowest first.
    pub const ALL: [Kernel; 4] = [
        Kernel::Scalar,
        Kernel::Baseline,
        Kernel::Avx2,
        Kernel::Avx512,
    ];

    /// The kernel's name as `SQA_KERNEL` takes it.
    pub fn name(self) -> &'static str {
        match self {
            Kernel::Scalar => "scalar",
            Kernel::Baseline => "baseline",
            Kernel::Avx2 => "avx2",
            Kernel::Avx512 => "avx512",
        }
    }

    /// Whether this CPU runs the kernel.
    pub fn runs_here(self) -> bool {
        match self {
            Kernel::Scalar | Kernel::Baseline => true,
            Kernel::Avx2 => crate::cpu::avx2(),
            Kernel::Avx512 => crate::cpu::avx512(),
        }
    }

    /// Every kernel this CPU runs, slowest first.
    pub fn available() -> Vec<Kernel> {
        Kernel::ALL.into_iter().filter(|k| k.runs_here()).collect()
    }

    /// The fastest kernel this CPU runs (the one an annealer uses unless told otherwise).
    pub fn best() -> Kernel {
        static BEST: std::sync::OnceLock<Kernel> = std::sync::OnceLock::new();
        *BEST.get_or_init(|| {
            Kernel::available()
                .last()
                .copied()
                .unwrap_or(Kernel::Scalar)
        })
    }

    /// The kernel if this CPU runs it, else an error naming it (as `source` asked for it) and
    /// what this CPU runs.
    pub(crate) fn checked(self, source: &str) -> Result<Kernel> {
        if self.runs_here() {
            Ok(self)
        } else {
            Err(SqaError::Kernel(format!(
                "{source} asks for the {self} kernel, which this CPU cannot run; it runs {}",
                names(&Kernel::available())
            )))
        }
    }

    /// The kernel `SQA_KERNEL` names: `None` where it is unset, empty or `auto`; an error for
    /// a name that is not a kernel or a kernel this CPU cannot run. It only reads the variable:
    /// [`Kernel::force_from_env`] also forces the kernel.
    pub fn from_env() -> Result<Option<Kernel>> {
        let Some(value) = std::env::var_os(KERNEL_VARIABLE) else {
            return Ok(None);
        };
        let value = value.to_string_lossy();
        let source = format!("{KERNEL_VARIABLE}={value}");
        match value.trim() {
            "" | "auto" => Ok(None),
            name => {
                let kernel = name.parse::<Kernel>().map_err(|e| match e {
                    SqaError::Kernel(message) => SqaError::Kernel(format!("{source}: {message}")),
                    other => other,
                })?;
                Ok(Some(kernel.checked(&source)?))
            }
        }
    }
}

/// The kernel forced for the process: 0 for none, else 1 + its index in [`Kernel::ALL`].
static PROCESS_KERNEL: std::sync::atomic::AtomicU8 = std::sync::atomic::AtomicU8::new(0);

impl Kernel {
    /// Forces `kernel` (`None`: none, the fastest for each call) on every annealer this process
    /// makes from now on, unless one names its own with [`crate::Annealer::with_kernel`]; an
    /// annealer made before keeps its kernel. An error if this CPU cannot run it.
    pub fn force_for_process(kernel: Option<Kernel>) -> Result<()> {
        let code = match kernel {
            None => 0,
            Some(k) => {
                k.checked("force_for_process")?;
                1 + Kernel::ALL.iter().position(|&a| a == k).unwrap_or(0) as u8
            }
        };
        PROCESS_KERNEL.store(code, std::sync::atomic::Ordering::Relaxed);
        Ok(())
    }

    /// The kernel forced for the process ([`Kernel::force_for_process`]), if any.
    pub fn forced_for_process() -> Option<Kernel> {
        match PROCESS_KERNEL.load(std::sync::atomic::Ordering::Relaxed) {
            0 => None,
            code => Kernel::ALL.get(usize::from(code) - 1).copied(),
        }
    }

    /// Forces the kernel `SQA_KERNEL` names for the process, the one call a binary makes at its
    /// start so that the variable reaches every annealer it makes; returns that kernel (`None`
    /// where the variable is unset, empty or `auto`: nothing is forced). An error (naming the
    /// variable and its value) for a name that is not a kernel or one this CPU cannot run.
    pub fn force_from_env() -> Result<Option<Kernel>> {
        let kernel = Kernel::from_env()?;
        if kernel.is_some() {
            Kernel::force_for_process(kernel)?;
        }
        Ok(kernel)
    }
}

/// The names of `kernels`, comma-separated.
fn names(kernels: &[Kernel]) -> String {
    kernels
        .iter()
        .map(|k| k.name())
        .collect::<Vec<_>>()
        .join(", ")
}

impl fmt::Display for Kernel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Kernel {
    type Err = SqaError;

    fn from_str(s: &str) -> Result<Self> {
        Kernel::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| {
                SqaError::Kernel(format!(
                    "unknown kernel {s:?}; expected auto, {}",
                    names(&Kernel::ALL)
                ))
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_bad_names_are_refused() {
        for kernel in Kernel::ALL {
            assert_eq!(kernel.name().parse::<Kernel>().unwrap(), kernel);
        }
        let err = "avx3".parse::<Kernel>().unwrap_err().to_string();
        assert!(
            err.contains("\"avx3\"") && err.contains("scalar, baseline, avx2, avx512"),
            "{err}"
        );
        assert_eq!(Kernel::available()[..2], [Kernel::Scalar, Kernel::Baseline]);
        assert_eq!(Kernel::best(), *Kernel::available().last().unwrap());
        for kernel in Kernel::ALL.into_iter().filter(|k| !k.runs_here()) {
            let err = kernel.checked("the test").unwrap_err().to_string();
            assert!(
                err.contains(kernel.name()) && err.contains("this CPU"),
                "{err}"
            );
        }
    }
}
