//! Where the time of a random walk goes, per action kind and outcome, and which bodies a walk
//! leaves moving: `cargo run --release -p tal-server --example profile_kinds -- [SEED] [ACTIONS]`.

use std::collections::BTreeMap;

use tal_server::scene::random_walk::{WalkConfig, random_walk};

fn main() -> Result<(), String> {
    let cfg = WalkConfig::from_args(5, 3000)?;
    // (count, seconds, ticks) per "kind/outcome".
    let mut stats: BTreeMap<String, (usize, f64, u64)> = BTreeMap::new();
    random_walk(&cfg, |_, outcome, took| {
        let outcome_name = match &outcome.result {
            Ok(()) => "ok",
            Err(f) => f.code(),
        };
        let e = stats
            .entry(format!("{:?}/{outcome_name}", outcome.action.kind))
            .or_default();
        e.0 += 1;
        e.1 += took.as_secs_f64();
        e.2 += outcome.ticks as u64;
    });
    let total: f64 = stats.values().map(|v| v.1).sum();
    for (k, (n, t, ticks)) in &stats {
        println!(
            "{k:40} n={n:5} mean={:8.1}us share={:5.1}% ticks={:.0}",
            t / *n as f64 * 1e6,
            t / total * 100.0,
            *ticks as f64 / *n as f64
        );
    }
    println!(
        "total {total:.2}s in step => {:.0} actions/s",
        cfg.actions as f64 / total
    );
    Ok(())
}
