//! Why `Scene::supports_of` asks parry for exact contacts on the current poses instead of
//! reading the manifolds Rapier's solver keeps: over a random walk, prints how far apart the
//! parts of objects and what lies under them are (at rest: 0 to 3 mm of overlap, then a gap
//! to 12 mm), and how often `supports_of` disagrees with the solver's manifolds
//! (`Scene::manifold_supports_of`) for two distance thresholds.
//! `cargo run --release -p tal-server --example supports_by_contacts -- SEED ACTIONS`.
use std::collections::BTreeMap;

use tal_server::scene::catalog::BodyKind;
use tal_server::scene::random_walk::{WalkConfig, random_walk};
use tal_server::scene::{ObjectId, Scene};

/// The distances of parry's exact contacts (on the current poses, within 2 cm) between `o`'s
/// parts and any other object's parts under them.
fn fresh_contact_distances(scene: &Scene, o: ObjectId) -> Vec<f32> {
    let physics = scene.physics();
    let mine: Vec<_> = physics
        .colliders
        .iter()
        .filter(|(_, c)| c.is_enabled() && c.user_data as usize == o.index())
        .collect();
    let mut out = Vec::new();
    for (_, part) in &mine {
        for (_, other) in physics.colliders.iter() {
            if !other.is_enabled() || other.user_data as usize == o.index() {
                continue;
            }
            let touch = rapier3d::parry::query::contact(
                part.position(),
                part.shape(),
                other.position(),
                other.shape(),
                0.02,
            );
            if let Ok(Some(c)) = touch
                && c.normal1.z < -core::f32::consts::FRAC_1_SQRT_2
            {
                out.push(c.dist);
            }
        }
    }
    out
}

fn main() -> Result<(), String> {
    let cfg = WalkConfig::from_args(1, 1500)?;
    let thresholds = [0.0075_f32, 0.02];
    let mut agree = [0usize; 2];
    let mut only_probe = [BTreeMap::<String, usize>::new(), BTreeMap::new()];
    let mut only_contacts = [BTreeMap::<String, usize>::new(), BTreeMap::new()];
    // Distances (mm, rounded) of parry's fresh contacts with a downward normal within 2 cm.
    let mut fresh_mm: BTreeMap<i32, usize> = BTreeMap::new();
    random_walk(&cfg, |scene, _, _| {
        for o in ObjectId::all().filter(|o| o.spec().body == BodyKind::Dynamic) {
            for d in fresh_contact_distances(scene, o) {
                *fresh_mm.entry((d * 1000.0).round() as i32).or_default() += 1;
            }
            let probe = scene.supports_of(o);
            for (i, &d) in thresholds.iter().enumerate() {
                let contacts = scene.manifold_supports_of(o, d);
                for s in &probe {
                    if contacts.contains(s) {
                        agree[i] += 1;
                    } else {
                        *only_probe[i]
                            .entry(format!("{} On {}", o.name(), s.name()))
                            .or_default() += 1;
                    }
                }
                for s in contacts.iter().filter(|s| !probe.contains(s)) {
                    *only_contacts[i]
                        .entry(format!("{} On {}", o.name(), s.name()))
                        .or_default() += 1;
                }
            }
        }
    });
    println!("fresh contact distances under objects, mm: count");
    for (mm, n) in &fresh_mm {
        println!("  {mm:>4}: {n}");
    }
    for (i, d) in thresholds.iter().enumerate() {
        let total = |m: &BTreeMap<String, usize>| m.values().sum::<usize>();
        println!(
            "d < {d} m: {} facts agree, {} only from the probe, {} only from the contacts",
            agree[i],
            total(&only_probe[i]),
            total(&only_contacts[i])
        );
        for (name, m) in [
            ("probe only", &only_probe[i]),
            ("contacts only", &only_contacts[i]),
        ] {
            let mut v: Vec<_> = m.iter().collect();
            v.sort_by(|a, b| b.1.cmp(a.1));
            let top: Vec<String> = v.iter().take(6).map(|(k, n)| format!("{k} {n}")).collect();
            println!("  {name}: {}", top.join(", "));
        }
    }
    Ok(())
}
