//! Prints the actions of a random walk that did not end still, with the bodies still moving:
//! `cargo run --release -p tal-server --example not_still -- SEED ACTIONS`.
use tal_server::scene::ObjectId;
use tal_server::scene::random_walk::{WalkConfig, random_walk};
fn main() -> Result<(), String> {
    let cfg = WalkConfig::from_args(1, 2000)?;
    random_walk(&cfg, |scene, outcome, _| {
        if !outcome.still {
            println!(
                "{} -> {:?}, {} ticks",
                outcome.action,
                outcome.result.as_ref().err().map(|f| f.code()),
                outcome.ticks
            );
            for (_, b) in scene
                .physics()
                .bodies
                .iter()
                .filter(|(_, b)| b.is_dynamic() && b.is_enabled() && !b.is_sleeping())
            {
                let o = ObjectId::from_index(b.user_data as usize)
                    .expect("bodies are tagged with their object");
                println!(
                    "   {} at {:?} moving {:?} on {:?}",
                    o.name(),
                    b.translation(),
                    b.linvel(),
                    scene
                        .supports_of(o)
                        .iter()
                        .map(|s| s.name())
                        .collect::<Vec<_>>()
                );
            }
        }
    });
    Ok(())
}
