//! From run directories to statistics: seed-level tests and intervals ([`seed_level`], the
//! lead), the paper's Wilcoxon rank-sum tests beside them ([`stats`]), run directories as data
//! ([`runs`]), learning curves ([`plots`]), recovery metrics per shift ([`recovery`]) and the
//! `report.md` tables ([`report`]).
//! Pure: reads files, computes, returns text; the `lifelong report` command writes it.
#![warn(missing_docs)]

pub mod html;
pub mod plots;
pub mod recovery;
pub mod report;
pub mod runs;
pub mod seed_level;
pub mod stats;

pub use runs::{ReportError, RunData, Standing, find_runs, load_run};
