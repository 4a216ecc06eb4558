//! Wiring of the stages for a study: per-subject stages in parallel, then
//! the study-level stages. Stage modules take data and return data; file
//! reading, caching and the output layout live here.

pub mod average;
pub mod cache;
pub mod csa;
pub mod export;
pub mod prepare;
pub mod run;
pub mod shape;
pub mod skeleton_spill;
