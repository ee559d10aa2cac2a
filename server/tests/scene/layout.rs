//! The initial scene graph holds the facts of the reference layout (world 0), and resets are
//! seeded.

use super::*;

#[test]
fn initial_graph_holds_the_reference_layout() {
    let g = Scene::new(0).observe();
    assert_eq!(g.nodes.len(), 36);
    assert_eq!(g.nodes[35].name, "robot");
    for fact in [
        "book On table",
        "cube_gray On table",
        "cube_green On table",
        "cube_red On table",
        "tray On table",
        "glue On table",
        "tape On table",
        "paper On table2",
        "apple On table2",
        "orange On table2",
        "tray2 On table2",
        "milk On fridge",
        "sponge On big-tray",
        "box On floor",
        "stool On floor",
        "bottle_red On floor",
        "chair On floor",
        "vacuum On floor",
        "mop On floor",
        "stick On floor",
        "fridge is Close",
        "cupboard is Close",
        "door is Close",
        "light is On",
        "dirt is Dirty",
        "paper is Non_Sticky",
        "dumpster is Outside",
        "book is Inside",
        "robot is Down",
        "book is Free",
    ] {
        assert!(has(&g, fact), "missing `{fact}`");
    }
    assert!(
        !has(&g, "milk Inside fridge"),
        "the milk starts on top of the fridge"
    );
    assert!(
        !has(&g, "robot Close book"),
        "the book is 4.2 m from the robot"
    );
    // Things on tables rest on the 0.625 m top.
    let scene = Scene::new(0);
    for name in ["book", "cube_red", "tray", "paper"] {
        assert!(
            (bottom(&scene, name) - 0.625).abs() < 0.01,
            "{name} bottom at {}",
            bottom(&scene, name)
        );
    }
    assert!(
        g.state(
            id("milk").index(),
            tal_server::scene::State::DifferentHeight
        ),
        "milk at 1.2 m is out of the robot's height"
    );
}

#[test]
fn same_seed_same_world_bit_for_bit() {
    assert_eq!(
        Scene::new(3).snapshot(&key()),
        Scene::new(3).snapshot(&key())
    );
    assert_ne!(
        Scene::new(3).snapshot(&key()),
        Scene::new(4).snapshot(&key())
    );
    let mut reused = Scene::new(9);
    ok(&mut reused, &["pickNplaceAonB(book, table2)"]);
    reused.reset(3);
    assert_eq!(
        reused.snapshot(&key()),
        Scene::new(3).snapshot(&key()),
        "reset forgets everything"
    );
}

#[test]
fn spawn_noise_moves_noisy_objects_only_and_keeps_them_supported() {
    let (a, b) = (Scene::new(1), Scene::new(2));
    assert_ne!(a.position(id("book")), b.position(id("book")));
    assert_eq!(
        a.position(id("stool")),
        b.position(id("stool")),
        "the stool has no noise in the reference"
    );
    for seed in 0..10 {
        let g = Scene::new(seed).observe();
        for fact in [
            "book On table",
            "cube_red On table",
            "milk On fridge",
            "apple On table2",
        ] {
            assert!(has(&g, fact), "seed {seed}: missing `{fact}`");
        }
    }
}
