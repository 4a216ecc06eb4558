//! Report outputs: tables (CSV + Parquet through polars), later figures and the HTML index.

pub mod passage_figure;
pub mod plot;
pub mod stack_sheet;
pub mod table;
