//! Report outputs: tables (CSV + Parquet through polars), later figures and the HTML index.

pub mod csa_figure;
pub mod feature_histogram;
pub mod overlap_figure;
pub mod passage_figure;
pub mod plot;
pub mod stack_sheet;
pub mod table;
