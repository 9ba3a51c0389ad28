//! voxview: direct volume rendering of medical and scientific scans.
//!
//! | module | what it holds |
//! |---|---|
//! | [`volume`] | the volume model, histogram, loaders and writers, analytic phantoms |
//! | [`cli`] | command-line parsing shared by the subcommands (no rendering, no UI) |

pub mod cli;
pub mod volume;
