//! Beam-line environments with a Gymnasium-style interface, built from the lines' real optics.
//!
//! * [`Env`], [`Space`], [`Action`], [`Step`]: the interface (reset from a seeded generator,
//!   step, declared spaces; bad input is an [`EnvError`], never a panic);
//! * [`TimeLimit`], [`EpisodeRecorder`] and [`RewardScale`]: the wrappers studies use;
//! * [`Tt24`] and [`Tt24Binary`]: TT24-T4 target steering (1-D, two actions) and its
//!   binary-observation variant, with the [`Tt24::optimality`] metric;
//! * [`Awake`]: the AWAKE electron line (10 correctors, 10 BPMs) from its MAD-X TFS table,
//!   nominal or with seeded machine errors ([`MachineErrors`]), and the [`SvdCorrector`]
//!   baseline; or any line of a TFS file, its BPMs and correctors chosen by keyword, name
//!   pattern or list ([`AwakeConfig::optics`], [`ElementSelection`]); [`tfs`] parses TFS
//!   tables.
//!
//! The crate knows nothing of agents or annealing.
//!
//! ```
//! use beamline_envs::{Action, Env, TimeLimit, Tt24};
//! use rand::SeedableRng;
//! let mut env = TimeLimit::new(Tt24::paper()?, 15)?;
//! let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(7);
//! let mut obs = env.reset(&mut rng)?;
//! loop {
//!     // Steer towards the centre of the BPM.
//!     let step = env.step(&Action::Discrete(usize::from(obs[0] > 0.0)))?;
//!     obs = step.observation;
//!     if step.terminated || step.truncated { break; }
//! }
//! # Ok::<(), beamline_envs::EnvError>(())
//! ```

mod awake;
mod env;
mod error;
pub mod tfs;
mod tt24;
mod wrappers;

pub use awake::{
    Awake, AwakeConfig, AwakeLine, Element, ElementSelection, MachineErrors, Plane, ResponseMatrix,
    SvdCorrector, Transfer, Twiss, transfer,
};
pub use env::{Action, Env, Space, Step, StepInfo, continuous_action, discrete_action};
pub use error::{EnvError, Result};
pub use tt24::{Terminals, Tt24, Tt24Binary, Tt24Config, Tt24Optics};
pub use wrappers::{EpisodeRecorder, EpisodeStats, RewardScale, TimeLimit};
