//! # rhinomorph
//!
//! Statistical morphometrics of the human nasal airway: from CT scans or
//! segmentations of a population, a deformable-template **average geometry**
//! (Nejati, Kabaliuk, Jermy & Cater, *BMC Medical Imaging* 16:55, 2016),
//! **cross-sectional area per passage**, **Procrustes/PCA shape statistics** on
//! the registered control points, report **figures and tables**, and a
//! **CFD-ready surface** of the average.
//!
//! Modules follow the pipeline stages (see `ARCHITECTURE.md`): [`io`] reads
//! and writes files; every stage takes data in and returns data out.

pub mod align;
pub mod average;
pub mod cli;
pub mod csa;
pub mod frame;
pub mod headers;
pub mod inspect;
pub mod io;
pub mod mesh;
pub mod phantom;
pub mod pipeline;
pub mod prep;
pub mod progress;
pub mod register;
pub mod report;
pub mod runlog;
pub mod shape;
pub mod skeleton;
pub mod slice;
pub mod study;
pub mod surface;
pub mod template;
pub mod volume;
