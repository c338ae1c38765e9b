//! The AWAKE electron line (10-D trajectory correction, or a line of the user's own) and its
//! SVD baseline.

mod env;
mod optics;
mod svd;

pub use env::{Awake, AwakeConfig, MachineErrors};
pub use optics::{
    AwakeLine, Element, ElementSelection, Plane, ResponseMatrix, Transfer, Twiss, transfer,
};
pub use svd::SvdCorrector;
