//! The goal check compares only task-related objects and says which fails and why.

use super::*;
use tal_server::scene::goal::ChangeKind;
use tal_server::scene::{Goal, Mismatch};

#[test]
fn plan_reaches_its_goal_and_the_start_does_not() {
    let mut s = Scene::new(0);
    let start = s.observe();
    ok(
        &mut s,
        &["pickNplaceAonB(book, table2)", "changeState(light, off)"],
    );
    let goal = Goal::new(&start, &s.observe());
    let names: Vec<&str> = goal.objects.iter().map(|t| t.name.as_str()).collect();
    assert!(
        names.contains(&"book") && names.contains(&"light") && names.contains(&"robot"),
        "{names:?}"
    );
    assert!(
        !names.contains(&"table") && !names.contains(&"apple"),
        "untouched objects are not task-related: {names:?}"
    );
    let book = goal.objects.iter().find(|t| t.name == "book").unwrap();
    assert_eq!(book.kind, ChangeKind::Place);
    assert_eq!(goal.graph.nodes[book.reference.unwrap()].name, "table2");

    assert!(goal.check(&s.observe()).reached);
    let report = goal.check(&start);
    assert!(!report.reached);
    let text: Vec<String> = report.mismatches.iter().map(|m| m.to_string()).collect();
    assert!(
        text.iter()
            .any(|m| m.contains("book") && m.contains("table2")),
        "{text:?}"
    );
    assert!(
        report
            .mismatches
            .iter()
            .any(|m| matches!(m, Mismatch::State { object, state, expected: true } if object == "light" && state == "Off"))
    );

    // The same plan from another seed reaches the same goal: placement is compared against
    // the reference object with a threshold, not to the millimetre.
    let mut other = Scene::new(4);
    ok(
        &mut other,
        &["pickNplaceAonB(book, table2)", "changeState(light, off)"],
    );
    assert!(
        goal.check(&other.observe()).reached,
        "{:?}",
        goal.check(&other.observe()).mismatches
    );
}

#[test]
fn a_different_place_is_reported_with_its_distance() {
    let mut s = Scene::new(0);
    let start = s.observe();
    ok(&mut s, &["pushTo(box, stick)"]);
    let goal = Goal::new(&start, &s.observe());
    assert_eq!(
        goal.objects.iter().find(|t| t.name == "box").unwrap().kind,
        ChangeKind::Push
    );
    let mut elsewhere = Scene::new(0);
    ok(&mut elsewhere, &["pushTo(box, couch)"]);
    let report = goal.check(&elsewhere.observe());
    assert!(
        report
            .mismatches
            .iter()
            .any(|m| matches!(m, Mismatch::Distance { object, .. } if object == "box")),
        "{:?}",
        report.mismatches
    );
}
