//! The graph's On facts are true, and objects rest on something: over random walks, every
//! `a On b` is backed by a contact manifold of Rapier's solver with an upward normal into `a`,
//! within the solver's 2 cm prediction distance, and almost every object at rest that is not
//! held is On or Inside something. The probe under the whole object's bounding box used before
//! broke the first (a cube lying on the floor between a chair's legs made `chair On
//! cube_gray`); Rapier's contact recycling at its default 5 cm broke the second (objects stayed
//! up in the air on the stale manifold of a support pushed away: 39 object-states of these walks).

use tal_server::scene::catalog::BodyKind;
use tal_server::scene::random_walk::{WalkConfig, random_walk};
use tal_server::scene::{ObjectId, Relation};

#[test]
fn every_on_fact_of_random_walks_is_a_contact_and_things_rest_on_something() {
    let (mut facts, mut states, mut resting_on_nothing) = (0, 0, Vec::new());
    for seed in [1, 3] {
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
            states += 1;
            let unsupported = ObjectId::all()
                .filter(|o| o.spec().body == BodyKind::Dynamic && scene.state().held != Some(*o))
                .filter(|o| {
                    !graph.edges.iter().any(|e| {
                        e.from == o.index() && matches!(e.relation, Relation::On | Relation::Inside)
                    })
                });
            resting_on_nothing
                .extend(unsupported.map(|o| format!("{} after {}", o.name(), outcome.action)));
        });
    }
    assert!(facts > 10_000, "the walks saw few On facts: {facts}");
    // Seed 3 jams a tray between the box's and the shelf's side walls, held by friction alone.
    assert!(
        resting_on_nothing.len() * 1000 <= states,
        "objects resting on nothing in {} of {states} states: {resting_on_nothing:?}",
        resting_on_nothing.len()
    );
}
