//! Scene tests, one binary:
//! - `layout`: the initial scene graph holds the reference layout; resets are seeded.
//! - `physics`: outcomes come from physics (placing, dropping, pushing a loaded box, doors).
//! - `actions`: every action succeeds where it should and fails with its typed reason,
//!   leaving the world unchanged.
//! - `snapshots`: bit-identical continuations after restore and clone; bad bytes are refused.
//! - `goal`: the goal check compares task-related objects and names what fails.
//! - `fuzz`: thousands of random actions from random states.
//! - `support`: every On fact of random walks has the support's material under the object's.
//! - `cli`: the `tal-scene` command as a shell uses it.

mod actions;
mod cli;
mod fuzz;
mod goal;
mod layout;
mod physics;
mod snapshots;
mod support;

use tal_server::scene::snapshot::SnapshotKey;
use tal_server::scene::{Action, ObjectId, Scene, SceneGraph, StepOutcome};

/// The secret the tests seal their snapshots with.
pub const TEST_SECRET: &[u8] = b"the scene tests' snapshot key, 32+ bytes";

/// The key made from [`TEST_SECRET`].
pub fn key() -> SnapshotKey {
    SnapshotKey::new(TEST_SECRET).expect("long enough")
}

/// Parses and executes an action, returning the outcome.
pub fn act(scene: &mut Scene, text: &str) -> StepOutcome {
    scene.step(&Action::parse(text).unwrap_or_else(|e| panic!("{text}: {e}")))
}

/// Executes actions that must all succeed.
pub fn ok(scene: &mut Scene, texts: &[&str]) {
    for text in texts {
        let outcome = act(scene, text);
        assert_eq!(
            outcome.result,
            Ok(()),
            "{text} failed: {:?}",
            outcome.result.as_ref().err().map(|f| f.to_string())
        );
        assert!(outcome.still, "{text} did not settle");
    }
}

/// Executes an action that must fail with `code`, and checks that nothing changed.
pub fn fails(scene: &mut Scene, text: &str, code: &str) {
    let before = scene.observe();
    let state_before = without_counters(scene);
    let world_before = scene.clone();
    let outcome = act(scene, text);
    let reason = outcome.result.as_ref().err().map(|f| f.code());
    assert_eq!(
        reason,
        Some(code),
        "{text}: expected {code}, got {:?}",
        outcome.result
    );
    assert_eq!(
        scene.observe(),
        before,
        "{text} failed but changed the scene graph"
    );
    assert_eq!(
        without_counters(scene),
        state_before,
        "{text} failed but changed the symbolic state"
    );
    assert!(
        scene.same_world(&world_before),
        "{text} failed but changed the physics world"
    );
}

fn without_counters(scene: &Scene) -> tal_server::scene::SymbolicState {
    let mut s = scene.state().clone();
    s.actions = 0;
    s.ticks = 0;
    s
}

/// The object with this name.
pub fn id(name: &str) -> ObjectId {
    ObjectId::from_name(name).unwrap_or_else(|| panic!("no object {name}"))
}

/// Whether the graph has the fact, e.g. `book On table2`.
pub fn has(graph: &SceneGraph, fact: &str) -> bool {
    graph.facts().contains(fact)
}

/// Bottom of an object's collision box.
pub fn bottom(scene: &Scene, name: &str) -> f32 {
    scene.aabb(id(name)).expect("enabled object").mins.z
}
