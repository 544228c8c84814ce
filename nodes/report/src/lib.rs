//! From run directories to the paper's statistics (SPEC section 5): Wilcoxon rank-sum tests
//! ([`stats`]), run directories as data ([`runs`]), learning curves ([`plots`]), recovery
//! metrics per shift ([`recovery`]) and the `report.md` tables ([`report`]).
//! Pure: reads files, computes, returns text; the `lifelong report` command writes it.
#![warn(missing_docs)]

pub mod html;
pub mod plots;
pub mod recovery;
pub mod report;
pub mod runs;
pub mod stats;

pub use runs::{ReportError, RunData, find_runs, load_run};
