//! An async client for D-Wave's SAPI, minor embedding, and a local SAPI-compatible server.
//!
//! This crate will own everything that touches the network: solver discovery and selection,
//! submitting Ising and QUBO problems in SAPI's `qp` encoding, polling, decoding answers into
//! [`ising_model::SampleSet`], embedding logical problems into Chimera or Pegasus hardware with
//! chains, and a loopback server backed by the `sqa` annealer so that every code path can be
//! exercised without a Leap account. Its `DWaveSampler` will implement [`ising_model::Sampler`].
//!
//! Nothing is implemented yet; the crate exists so that the workspace has its final shape.
