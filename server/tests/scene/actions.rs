//! Every action has a success and at least one typed failure; a failure changes nothing.

use super::*;

#[test]
fn move_to_and_pick_and_drop() {
    let mut s = Scene::new(0);
    fails(&mut s, "pick(book)", "too_far");
    fails(&mut s, "pick(table)", "not_movable");
    fails(&mut s, "drop(book)", "not_held");
    ok(&mut s, &["moveTo(book)"]);
    let r = s.state().robot.position;
    let b = s.position(id("book"));
    assert!(
        (libm_hypot(r[0] - b.x, r[1] - b.y) - 1.2).abs() < 0.05,
        "the robot stands 1.2 m (the book's stand-off) from it"
    );
    ok(&mut s, &["pick(book)"]);
    assert!(has(&s.observe(), "book is Grabbed"));
    fails(&mut s, "pick(book)", "already_held");
    fails(&mut s, "pick(cube_red)", "hand_full");
    ok(&mut s, &["moveTo(table2)"]);
    let held = s.position(id("book"));
    let r = s.state().robot.position;
    assert!(
        libm_hypot(held.x - r[0], held.y - r[1]) < 1.0,
        "the held book followed the gripper"
    );
    ok(&mut s, &["drop(book)"]);
    assert!(has(&s.observe(), "book is Free"));
}

fn libm_hypot(x: f32, y: f32) -> f32 {
    (x * x + y * y).sqrt()
}

#[test]
fn pick_and_place_failures() {
    let mut s = Scene::new(0);
    fails(&mut s, "pickNplaceAonB(book, apple)", "uneven_top");
    fails(&mut s, "pickNplaceAonB(book, glue)", "not_a_surface");
    fails(&mut s, "pickNplaceAonB(book, book)", "same_object");
    fails(&mut s, "pickNplaceAonB(box, cube_red)", "target_too_small");
    fails(
        &mut s,
        "pickNplaceAonB(cube_red, fridge)",
        "container_closed",
    );
    fails(&mut s, "pickNplaceAonB(book, dumpster)", "door_closed");
    fails(&mut s, "pickNplaceAonB(table, couch)", "not_movable");
    // Only one cube fits on a cube.
    ok(&mut s, &["pickNplaceAonB(cube_green, cube_gray)"]);
    assert!(has(&s.observe(), "cube_green On cube_gray"));
    fails(
        &mut s,
        "pickNplaceAonB(cube_red, cube_gray)",
        "no_free_spot",
    );
    fails(
        &mut s,
        "pickNplaceAonB(cube_gray, cube_green)",
        "target_rests_on_object",
    );
}

#[test]
fn push_to() {
    let mut s = Scene::new(0);
    fails(&mut s, "pushTo(couch, table)", "not_movable");
    ok(&mut s, &["moveTo(book)", "pick(book)"]);
    fails(&mut s, "pushTo(box, table)", "hand_full");
    ok(&mut s, &["drop(book)", "pushTo(box, stick)"]);
}

#[test]
fn climb_up_and_down() {
    let mut s = Scene::new(0);
    fails(&mut s, "climbUp(chair)", "not_climbable");
    fails(&mut s, "climbDown(stool)", "not_on_stool");
    ok(&mut s, &["climbUp(stool)"]);
    let g = s.observe();
    assert!(has(&g, "robot is Up"));
    assert!(
        (s.state().robot.position[2] - 0.4).abs() < 0.01,
        "standing on the 0.4 m stool"
    );
    fails(&mut s, "climbUp(stool)", "already_on_stool");
    fails(&mut s, "moveTo(box)", "on_stool");
    fails(&mut s, "pick(stool)", "standing_on_it");
    ok(&mut s, &["climbDown(stool)"]);
    assert!(has(&s.observe(), "robot is Down"));
    assert_eq!(s.state().robot.position[2], 0.0);
    ok(&mut s, &["moveTo(stool)", "pick(stool)"]);
    fails(&mut s, "climbUp(stool)", "hand_full");
    ok(&mut s, &["moveTo(table)", "pickNplaceAonB(stool, table)"]);
    fails(&mut s, "climbUp(stool)", "stool_not_on_floor");
}

#[test]
fn clean_with_a_held_cleaner() {
    let mut s = Scene::new(0);
    fails(&mut s, "clean(book)", "not_cleanable");
    fails(&mut s, "clean(dirt)", "no_cleaner");
    ok(&mut s, &["moveTo(book)", "pick(book)"]);
    fails(&mut s, "clean(dirt)", "no_cleaner");
    ok(
        &mut s,
        &["drop(book)", "moveTo(mop)", "pick(mop)", "clean(dirt)"],
    );
    assert!(has(&s.observe(), "dirt is Clean"));
    fails(&mut s, "clean(dirt)", "already_clean");
}

#[test]
fn change_state() {
    let mut s = Scene::new(0);
    fails(&mut s, "changeState(apple, open)", "invalid_state");
    fails(&mut s, "changeState(fridge, on)", "invalid_state");
    fails(&mut s, "changeState(fridge, close)", "already_in_state");
    ok(&mut s, &["changeState(cupboard, open)"]);
    assert!(has(&s.observe(), "cupboard is Open"));
    ok(&mut s, &["moveTo(book)", "pick(book)"]);
    fails(&mut s, "changeState(cupboard, close)", "hand_full");
    ok(
        &mut s,
        &[
            "pickNplaceAonB(book, cupboard)",
            "changeState(cupboard, close)",
        ],
    );
    let g = s.observe();
    assert!(has(&g, "cupboard is Close") && has(&g, "book Inside cupboard"));
}

#[test]
fn apply_and_stick() {
    let mut s = Scene::new(0);
    fails(&mut s, "apply(book, paper)", "not_applicable");
    fails(&mut s, "apply(glue, book)", "not_stickable");
    fails(&mut s, "stick(paper, walls)", "not_sticky");
    fails(&mut s, "stick(paper, table)", "not_a_wall");
    ok(&mut s, &["apply(glue, paper)"]);
    let g = s.observe();
    assert!(
        has(&g, "paper is Sticky") && !has(&g, "glue is Grabbed"),
        "the glue is let go near the paper"
    );
    fails(&mut s, "apply(tape, paper)", "already_sticky");
    ok(&mut s, &["stick(paper, walls)"]);
    let g = s.observe();
    assert!(has(&g, "paper Stuck walls"));
    let p = s.position(id("paper"));
    assert!(
        p.x < -3.3 && (p.z - 1.0).abs() < 0.01,
        "the paper hangs on the west wall: {p:?}"
    );
    fails(&mut s, "stick(paper, walls)", "already_stuck");
    ok(&mut s, &["moveTo(paper)", "pick(paper)"]);
    assert!(
        !has(&s.observe(), "paper Stuck walls"),
        "taking the paper off the wall unsticks it"
    );
}
