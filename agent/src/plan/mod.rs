//! TAL's last stage (paper §III-C, Algorithm 2): plans for new tasks from the trained networks.
//!
//! - `bank.rs`: the action-feature bank F_A, saved beside the AFE.
//! - `cag.rs`: candidate action generation, PCA by SVD and the pseudo-inverse index.
//! - `planner.rs`: plans side by side in clones of the start state, MCAS with early stop, the
//!   all-actions plan (alone, the BC baseline), and the outcome rule.

pub mod bank;
pub mod cag;
pub mod planner;
