//! Report outputs: tables (CSV + Parquet through polars), figures (plotters,
//! SVG + PNG) and the HTML index of a study output folder ([`index`]).

pub mod atlas_gallery;
pub mod compare_figure;
pub mod csa_figure;
pub mod feature_histogram;
pub mod index;
pub mod overlap_figure;
pub mod passage_figure;
pub mod plot;
pub mod snapshot;
pub mod stack_sheet;
pub mod table;
