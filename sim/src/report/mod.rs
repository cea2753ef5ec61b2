//! What a batch shows: statistics (binomial rates with Wilson intervals, mean ± sd), the
//! summaries (the paper's Table II columns and more), text tables, CSV, JSON and plots.

pub mod episode_plot;
pub mod plots;
pub mod reliability;
pub mod stats;
pub mod summary;
pub mod tables;
