//! A kernel forced for the process reaches every annealer made after it, and gives the numbers
//! of the scalar kernel; `SQA_KERNEL` forces nothing until a binary calls
//! `Kernel::force_from_env`, which refuses a name that is no kernel, or a kernel this CPU cannot
//! run, with the variable and its value in the error.
//!
//! The process's kernel and the environment are per process, so this binary holds one test.

#![allow(clippy::unwrap_used)]
#![allow(unsafe_code)] // `set_var`, sound in a process with a single test thread

mod common;

use common::random_problem;
use sqa::{AnnealParameters, Annealer, KERNEL_VARIABLE, Kernel, SweepOrder};

fn set(value: Option<&str>) {
    // SAFETY: this binary's only test runs on one thread; nothing else reads the environment.
    unsafe {
        match value {
            Some(v) => std::env::set_var(KERNEL_VARIABLE, v),
            None => std::env::remove_var(KERNEL_VARIABLE),
        }
    }
}

#[test]
fn the_process_kernel_forces_each_kernel_and_bad_values_are_refused() {
    let ising = random_problem(24, 0.3, 9);
    let mut params = AnnealParameters::paper_ferl_simulated_annealing();
    params.steps = 30;
    for sweep in [
        SweepOrder::RandomSite,
        SweepOrder::Sequential,
        SweepOrder::ColourClasses,
    ] {
        params.sweep = sweep;
        Kernel::force_for_process(None).unwrap();
        let auto = Annealer::new(params.clone()).unwrap();
        assert_eq!(auto.kernel(), Kernel::best());
        let reference = auto.anneal(&ising, 11).unwrap();
        for kernel in Kernel::available() {
            Kernel::force_for_process(Some(kernel)).unwrap();
            assert_eq!(Kernel::forced_for_process(), Some(kernel));
            let forced = Annealer::new(params.clone()).unwrap();
            assert_eq!(forced.kernel(), kernel);
            assert_eq!(
                forced.anneal(&ising, 11).unwrap(),
                reference,
                "{kernel}, {sweep:?}"
            );
            // An annealer made before keeps its kernel.
            assert_eq!(auto.kernel(), Kernel::best());
        }
    }
    Kernel::force_for_process(None).unwrap();
    // The library never reads the variable itself.
    set(Some("scalar"));
    assert_eq!(
        Annealer::new(params.clone()).unwrap().kernel(),
        Kernel::best()
    );
    // A binary's one call reads and forces it.
    assert_eq!(Kernel::force_from_env().unwrap(), Some(Kernel::Scalar));
    assert_eq!(
        Annealer::new(params.clone()).unwrap().kernel(),
        Kernel::Scalar
    );
    Kernel::force_for_process(None).unwrap();
    for auto in ["auto", ""] {
        set(Some(auto));
        assert_eq!(Kernel::force_from_env().unwrap(), None);
        assert_eq!(Kernel::forced_for_process(), None);
    }
    set(Some("avx3"));
    let err = Kernel::force_from_env().unwrap_err().to_string();
    assert!(
        err.contains("SQA_KERNEL=avx3") && err.contains("\"avx3\""),
        "{err}"
    );
    for kernel in Kernel::ALL.into_iter().filter(|k| !k.runs_here()) {
        set(Some(kernel.name()));
        let err = Kernel::force_from_env().unwrap_err().to_string();
        assert!(
            err.contains(&format!("{KERNEL_VARIABLE}={kernel}")),
            "{err}"
        );
        let err = Kernel::force_for_process(Some(kernel))
            .unwrap_err()
            .to_string();
        assert!(err.contains(kernel.name()), "{err}");
        let err = Annealer::new(params.clone())
            .unwrap()
            .with_kernel(kernel)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("with_kernel") && err.contains(kernel.name()),
            "{err}"
        );
    }
    assert_eq!(Kernel::forced_for_process(), None);
    set(None);
}
