//! The graph's On facts are true: over random walks, every `a On b` is backed by a contact
//! manifold of Rapier's solver with an upward normal into `a`, within the solver's 2 cm
//! prediction distance. The probe under the whole object's bounding box used before broke this:
//! a cube lying on the floor between a chair's legs made `chair On cube_gray`.

use tal_server::scene::random_walk::{WalkConfig, random_walk};
use tal_server::scene::{ObjectId, Relation};

#[test]
fn every_on_fact_of_random_walks_is_a_contact_of_the_solver() {
    let mut facts = 0;
    for seed in [1, 7] {
        let cfg = WalkConfig {
            seed,
            actions: 1500,
            check_every: 0,
            ..WalkConfig::default()
        };
        random_walk(&cfg, |scene, outcome, _| {
            let graph = scene.observe();
            for edge in graph.edges.iter().filter(|e| e.relation == Relation::On) {
                facts += 1;
                let object = |i: usize| ObjectId::from_index(i).expect("On joins two objects");
                let (a, b) = (object(edge.from), object(edge.to));
                assert!(
                    scene.manifold_supports_of(a, 0.02).contains(&b),
                    "after {}: {} On {} without a contact of the solver's under it",
                    outcome.action,
                    a.name(),
                    b.name()
                );
            }
        });
    }
    assert!(facts > 10_000, "the walks saw few On facts: {facts}");
}
