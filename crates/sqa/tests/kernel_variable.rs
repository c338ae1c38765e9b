//! `SQA_KERNEL` forces a kernel for every annealer of the process: each kernel this CPU runs
//! gives the numbers of the scalar kernel, and a name that is no kernel, or a kernel this CPU
//! cannot run, is refused by `Annealer::new` with the variable and its value in the error.
//!
//! The variable is set with `std::env::set_var`, so this binary holds one test: no other thread
//! reads the environment meanwhile.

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
fn the_variable_forces_each_kernel_and_bad_values_are_refused() {
    let ising = random_problem(24, 0.3, 9);
    let mut params = AnnealParameters::paper_ferl_simulated_annealing();
    params.steps = 30;
    for sweep in [
        SweepOrder::RandomSite,
        SweepOrder::Sequential,
        SweepOrder::ColourClasses,
    ] {
        params.sweep = sweep;
        set(None);
        let auto = Annealer::new(params.clone()).unwrap();
        assert_eq!(auto.kernel(), Kernel::best());
        let reference = auto.anneal(&ising, 11).unwrap();
        for kernel in Kernel::available() {
            set(Some(kernel.name()));
            let forced = Annealer::new(params.clone()).unwrap();
            assert_eq!(forced.kernel(), kernel);
            assert_eq!(
                forced.anneal(&ising, 11).unwrap(),
                reference,
                "{kernel}, {sweep:?}"
            );
        }
        set(Some("auto"));
        assert_eq!(
            Annealer::new(params.clone()).unwrap().kernel(),
            Kernel::best()
        );
    }
    set(Some("avx3"));
    let err = Annealer::new(params.clone()).unwrap_err().to_string();
    assert!(
        err.contains("SQA_KERNEL=avx3") && err.contains("\"avx3\""),
        "{err}"
    );
    for kernel in Kernel::ALL.into_iter().filter(|k| !k.runs_here()) {
        set(Some(kernel.name()));
        let err = Annealer::new(params.clone()).unwrap_err().to_string();
        assert!(
            err.contains(&format!("{KERNEL_VARIABLE}={kernel}")),
            "{err}"
        );
        set(None);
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
    set(None);
}
