//! Problems from arbitrary input: `Ising::new` with any biases and couplings (NaN, infinities,
//! subnormals, huge values, indices out of range, self-couplings, duplicates) and `Ising` from
//! JSON with random bytes changed. Each gives `Ok` with finite energies or an error, never a
//! panic.

#![allow(clippy::unwrap_used)]

use ising_model::Ising;
use proptest::prelude::*;

/// The energies the annealers and agents compute of an accepted problem are finite.
fn energies_finite(ising: &Ising) -> bool {
    let n = ising.num_spins();
    let up = vec![1i8; n];
    let alternating: Vec<i8> = (0..n).map(|i| if i % 2 == 0 { 1 } else { -1 }).collect();
    [up, alternating]
        .iter()
        .all(|s| ising.energy(s).is_ok_and(f64::is_finite))
        && (0..n).all(|i| ising.flip_delta(&vec![1; n], i).is_ok_and(f64::is_finite))
}

fn value() -> impl Strategy<Value = f64> {
    prop_oneof![
        -2.0f64..2.0,
        prop::num::f64::ANY,
        Just(f64::MAX),
        Just(-f64::MAX),
        Just(1e308),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn any_biases_and_couplings_give_a_finite_problem_or_an_error(
        h in prop::collection::vec(value(), 0..12),
        couplings in prop::collection::vec((0usize..14, 0usize..14, value()), 0..30),
        offset in value(),
    ) {
        let built = std::panic::catch_unwind(|| {
            Ising::new(h.clone(), couplings.clone()).map(|i| i.with_offset(offset))
        });
        match built {
            Err(_) => prop_assert!(false, "panicked"),
            Ok(Ok(Ok(ising))) => prop_assert!(energies_finite(&ising), "{ising:?}"),
            Ok(Ok(Err(e))) | Ok(Err(e)) => prop_assert!(!e.to_string().is_empty()),
        }
    }

    #[test]
    fn json_with_changed_bytes_gives_a_finite_problem_or_an_error(
        h in prop::collection::vec(-2.0f64..2.0, 1..8),
        edits in prop::collection::vec((any::<usize>(), any::<u8>(), 0u8..3), 1..6),
    ) {
        let n = h.len();
        let couplings: Vec<_> = (1..n).map(|i| (i - 1, i, 0.5)).collect();
        let mut bytes = serde_json::to_vec(&Ising::new(h, couplings).unwrap()).unwrap();
        for &(at, byte, kind) in &edits {
            let at = at % (bytes.len() + 1);
            match kind {
                0 if at < bytes.len() => bytes[at] = byte,
                1 if at < bytes.len() => {
                    bytes.remove(at);
                }
                _ => bytes.insert(at, byte),
            }
        }
        let parsed = std::panic::catch_unwind(|| serde_json::from_slice::<Ising>(&bytes));
        match parsed {
            Err(_) => prop_assert!(false, "panicked on {:?}", String::from_utf8_lossy(&bytes)),
            Ok(Ok(ising)) => prop_assert!(energies_finite(&ising), "{ising:?}"),
            Ok(Err(_)) => {}
        }
    }
}
