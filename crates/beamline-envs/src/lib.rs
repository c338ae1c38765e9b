//! Beam-line environments with a Gymnasium-style interface.
//!
//! This crate will own the environment trait (reset, step, declared observation and action
//! spaces), the TT24-T4 target-steering line (1-D) and the AWAKE electron line (10-D) built from
//! their real optics, the linear response matrices, and the SVD correction baseline. It knows
//! nothing of agents or annealers.
//!
//! Nothing is implemented yet; the crate exists so that the workspace has its final shape.
