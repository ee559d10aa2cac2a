//! `tal-scene bench`: settled actions per second on the random workload, snapshot / restore /
//! clone times and snapshot size, beside a baseline measured in the same run (one physics tick
//! with every dynamic body awake), so that noisy machines still give comparable ratios.

use std::time::Instant;

use anyhow::Result;
use serde_json::json;
use tal_server::scene::random_walk::{WalkConfig, random_walk};
use tal_server::scene::snapshot::SnapshotKey;
use tal_server::scene::{Action, Scene};

fn median(mut xs: Vec<f64>) -> f64 {
    xs.sort_by(f64::total_cmp);
    xs[xs.len() / 2]
}

/// Median microseconds of `f` over `repeats` calls.
fn time_us(repeats: usize, mut f: impl FnMut()) -> f64 {
    median(
        (0..repeats)
            .map(|_| {
                let t = Instant::now();
                f();
                t.elapsed().as_secs_f64() * 1e6
            })
            .collect(),
    )
}

pub fn run(rounds: usize, actions: usize, repeats: usize, json: bool) -> Result<()> {
    let per_round: Vec<f64> = (0..rounds)
        .map(|r| {
            let cfg = WalkConfig {
                seed: 1000 + r as u64,
                actions,
                check_every: 0,
                ..WalkConfig::default()
            };
            random_walk(&cfg, |_, _, _| {}).actions_per_sec
        })
        .collect();
    let actions_per_sec = median(per_round.clone());

    // A scene in a typical mid-task state: a few objects moved, some bodies resting on others.
    let mut scene = Scene::new(7);
    for text in [
        "pickNplaceAonB(book, table2)",
        "pickNplaceAonB(cube_red, tray)",
        "changeState(fridge, open)",
        "moveTo(box)",
    ] {
        scene.step(&Action::parse(text).expect("valid action"));
    }
    let key = SnapshotKey::random();
    let bytes = scene.snapshot(&key);
    let snapshot_us = time_us(repeats, || drop(std::hint::black_box(scene.snapshot(&key))));
    let mut target = Scene::new(8);
    let restore_us = time_us(repeats, || {
        target
            .restore(std::hint::black_box(&bytes), &key)
            .expect("restores")
    });
    let clone_us = time_us(repeats, || drop(std::hint::black_box(scene.clone())));

    // Baseline: one tick of the whole world with every dynamic body awake.
    let mut awake = scene.clone();
    let tick_us = time_us(repeats, || awake.bench_tick_all_awake());
    let action_us = 1e6 / actions_per_sec;

    if json {
        let value = json!({
            "actions_per_sec_median": actions_per_sec,
            "actions_per_sec_rounds": per_round,
            "snapshot_us": snapshot_us,
            "restore_us": restore_us,
            "snapshot_plus_restore_us": snapshot_us + restore_us,
            "clone_us": clone_us,
            "snapshot_bytes": bytes.len(),
            "baseline_awake_tick_us": tick_us,
            "action_cost_in_awake_ticks": action_us / tick_us,
            "clone_vs_snapshot_plus_restore": clone_us / (snapshot_us + restore_us),
        });
        println!("{value}");
    } else {
        println!(
            "settled actions/s (median of {rounds} x {actions}): {actions_per_sec:.0}  (rounds: {per_round:.0?})"
        );
        println!(
            "snapshot to bytes:   {snapshot_us:>8.1} us  ({} bytes)",
            bytes.len()
        );
        println!("restore from bytes:  {restore_us:>8.1} us");
        println!("snapshot + restore:  {:>8.1} us", snapshot_us + restore_us);
        println!("clone in memory:     {clone_us:>8.1} us");
        println!(
            "baseline, 1 tick all awake: {tick_us:.1} us; one settled action costs {:.1} such ticks",
            action_us / tick_us
        );
    }
    Ok(())
}
