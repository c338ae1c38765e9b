//! The AWAKE electron line (10-D trajectory correction) and its SVD baseline.

mod env;
mod optics;
mod svd;

pub use env::{Awake, AwakeConfig, MachineErrors};
pub use optics::{AwakeLine, Element, Plane, ResponseMatrix, Transfer, Twiss, transfer};
pub use svd::SvdCorrector;
