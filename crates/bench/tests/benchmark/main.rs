//! The benchmark's integration tests in one binary: the demand catalogue, the instruction
//! composer, the dataset and its splits, the measures and the oracle over real houses; `common`
//! holds the small demand fixture and the mini splits they share.

mod common;
mod compose;
mod dataset;
mod demands;
mod measures;
mod oracle;
