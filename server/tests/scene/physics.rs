//! Outcomes come from physics: where things end is where Rapier left them.

use super::*;
use tal_server::scene::Relation;

#[test]
fn placed_book_rests_on_table2() {
    let mut s = Scene::new(0);
    ok(&mut s, &["pickNplaceAonB(book, table2)"]);
    assert!(
        (bottom(&s, "book") - 0.625).abs() < 0.01,
        "book bottom at {}",
        bottom(&s, "book")
    );
    let body = &s.physics().bodies[s
        .physics()
        .bodies
        .iter()
        .find(|(_, b)| b.user_data == id("book").index() as u128)
        .unwrap()
        .0];
    assert!(body.linvel().length() < 0.01, "the book is at rest");
    let g = s.observe();
    assert!(has(&g, "book On table2") && !has(&g, "book On table"));
    let p = s.position(id("book"));
    assert!(
        (p.x + 1.0).abs() < 0.75 && (p.y + 4.4).abs() < 0.5,
        "book over table2's top: {p:?}"
    );
}

#[test]
fn dropped_object_falls_to_the_surface_below() {
    let mut s = Scene::new(0);
    ok(&mut s, &["moveTo(cube_red)", "pick(cube_red)"]);
    let held_z = s.position(id("cube_red")).z;
    ok(&mut s, &["moveTo(box)", "drop(cube_red)"]);
    assert!(held_z > 0.8, "held at {held_z}");
    assert!(
        bottom(&s, "cube_red").abs() < 0.01,
        "cube fell to the floor: bottom at {}",
        bottom(&s, "cube_red")
    );
    assert!(has(&s.observe(), "cube_red On floor"));
}

#[test]
fn pushed_box_carries_the_cube_inside_it() {
    let mut s = Scene::new(0);
    ok(&mut s, &["pickNplaceAonB(cube_red, box)"]);
    let g = s.observe();
    assert!(has(&g, "cube_red Inside box"));
    let box_before = s.position(id("box"));
    ok(&mut s, &["pushTo(box, stick)"]);
    let (b, c) = (s.position(id("box")), s.position(id("cube_red")));
    assert!(
        b.x - box_before.x > 3.0,
        "the box travelled towards the stick: {box_before:?} -> {b:?}"
    );
    let gap = tal_server::scene::geometry::xy_gap(
        &s.aabb(id("box")).unwrap(),
        &s.aabb(id("stick")).unwrap(),
    );
    assert!(
        gap <= 0.06,
        "the box stopped next to the stick, {gap} m away"
    );
    assert!(
        (c.x - b.x).abs() < 0.23 && (c.y - b.y).abs() < 0.23,
        "the cube is still within the box walls: box {b:?}, cube {c:?}"
    );
    assert!(
        bottom(&s, "cube_red") - bottom(&s, "box") < 0.03,
        "the cube lies on the box floor"
    );
    let g = s.observe();
    assert!(
        has(&g, "cube_red Inside box"),
        "the graph says the cube is in the box"
    );
    assert!(
        g.has(id("box").index(), Relation::On, 0),
        "the box is on the floor"
    );
}

#[test]
fn a_push_blocked_on_the_way_is_rolled_back() {
    let mut s = Scene::new(0);
    // The stool cannot slide through the couch and the east wall to the dumpster outside.
    fails(&mut s, "pushTo(stool, dumpster)", "blocked");
    let outcome = act(&mut s, "pushTo(stool, dumpster)");
    let message = outcome.result.unwrap_err().to_string();
    assert!(message.contains("short of dumpster"), "{message}");
    assert!(
        outcome.ticks > 0,
        "the blocked push was simulated before it was rolled back"
    );
}

#[test]
fn milk_in_a_closed_fridge_cannot_be_picked_until_it_is_opened() {
    let mut s = Scene::new(0);
    fails(&mut s, "moveTo(milk)", "too_high"); // 1.2 m up on the fridge: the stool is needed
    ok(
        &mut s,
        &[
            "changeState(fridge, open)",
            "pushTo(stool, fridge)",
            "climbUp(stool)",
            "moveTo(milk)",
            "pick(milk)",
            "climbDown(stool)",
        ],
    );
    ok(&mut s, &["pickNplaceAonB(milk, fridge)"]);
    assert!(has(&s.observe(), "milk Inside fridge"));
    ok(&mut s, &["changeState(fridge, close)"]);
    assert!(has(&s.observe(), "fridge is Close"));
    let inside = s.position(id("milk"));
    ok(&mut s, &["moveTo(milk)"]);
    fails(&mut s, "pick(milk)", "container_closed");
    ok(&mut s, &["changeState(fridge, open)"]);
    assert!(
        (s.position(id("milk")) - inside).length() < 0.01,
        "the door swings, the contents stay"
    );
    ok(&mut s, &["moveTo(milk)", "pick(milk)"]);
    assert!(has(&s.observe(), "milk is Grabbed"));
}

#[test]
fn light_is_switched_from_the_floor_in_world_0_and_the_stool_reaches_high_things() {
    // In world 0 the light hangs at 0.67 m (reference §2.1), so no stool is needed; the milk
    // on the fridge at 1.2 m is where the reference needs the stool.
    let mut s = Scene::new(0);
    ok(&mut s, &["changeState(light, off)"]);
    assert!(has(&s.observe(), "light is Off"));
    fails(&mut s, "changeState(light, off)", "already_in_state");
    fails(&mut s, "moveTo(milk)", "too_high");
    ok(
        &mut s,
        &["pushTo(stool, fridge)", "climbUp(stool)", "moveTo(milk)"],
    );
    // The stick in hand is the other way up.
    let mut t = Scene::new(0);
    ok(&mut t, &["moveTo(stick)", "pick(stick)", "moveTo(milk)"]);
}

#[test]
fn the_house_door_swings_and_guards_the_dumpster() {
    let mut s = Scene::new(0);
    ok(&mut s, &["moveTo(bottle_red)", "pick(bottle_red)"]);
    fails(
        &mut s,
        "pickNplaceAonB(bottle_red, dumpster)",
        "door_closed",
    );
    ok(
        &mut s,
        &[
            "drop(bottle_red)",
            "changeState(door, open)",
            "pickNplaceAonB(bottle_red, dumpster)",
        ],
    );
    let g = s.observe();
    assert!(
        has(&g, "bottle_red Inside dumpster") && has(&g, "bottle_red is Outside"),
        "{:?}",
        g.facts()
    );
}
