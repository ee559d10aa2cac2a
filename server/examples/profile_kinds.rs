//! Where the time of a random walk goes, per action kind and outcome: run with
//! `cargo run --release -p tal-server --example profile_kinds`.

use std::collections::BTreeMap;
use std::time::Instant;
use tal_server::scene::rng::SceneRng;
use tal_server::scene::{ActionSpace, Scene};
fn main() {
    let space = ActionSpace::new();
    let ex = space.executable();
    let mut rng = SceneRng::new(5);
    let mut scene = Scene::new(1);
    let mut pool = vec![scene.clone()];
    let mut stats: BTreeMap<String, (usize, f64, u64)> = BTreeMap::new();
    let mut notstill: BTreeMap<String, usize> = BTreeMap::new();
    for _ in 0..3000 {
        if rng.uniform() < 0.2 {
            scene = pool[rng.below(pool.len())].clone();
        }
        let a = space.get(ex[rng.below(ex.len())]).unwrap();
        let t = Instant::now();
        let o = scene.step(&a);
        let dt = t.elapsed().as_secs_f64();
        let outcome_name = match &o.result {
            Ok(()) => "ok",
            Err(f) => f.code(),
        };
        let key = format!("{:?}/{outcome_name}", a.kind);
        let e = stats.entry(key).or_default();
        e.0 += 1;
        e.1 += dt;
        e.2 += o.ticks as u64;
        if !o.still {
            for (_, b) in scene.physics().bodies.iter() {
                if b.is_dynamic() && b.is_enabled() && !b.is_sleeping() && b.linvel().length() >= 0.05 {
                    *notstill.entry(format!("{}", b.user_data)).or_default() += 1;
                }
            }
        }
        if o.result.is_ok() && pool.len() < 256 {
            pool.push(scene.clone());
        }
    }
    let total: f64 = stats.values().map(|v| v.1).sum();
    for (k, (n, t, ticks)) in &stats {
        println!(
            "{k:40} n={n:5} mean={:8.1}us share={:5.1}% ticks={:.0}",
            t / *n as f64 * 1e6,
            t / total * 100.0,
            *ticks as f64 / *n as f64
        );
    }
    println!("total {:.2}s => {:.0}/s", total, 3000.0 / total);
    println!("not still objects: {notstill:?}");
}
