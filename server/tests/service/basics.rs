//! Create / step / observe, the action space, server info and goals over RPC.

use tal_proto::v1 as pb;
use tal_server::scene::{ActionSpace, Scene};
use tonic::Code;

use super::*;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn create_step_observe() {
    let (server, mut c) = start().await;
    let created = c
        .create_instance(pb::CreateInstanceRequest {
            seed: 0,
            omit_observation: false,
        })
        .await
        .unwrap()
        .into_inner();
    assert!(created.instance_id >= 1);
    assert_eq!(
        graph(created.observation.as_ref()),
        Scene::new(0).observe(),
        "the first observation is the seeded house"
    );

    let r = step(&mut c, created.instance_id, "pickNplaceAonB(book, table2)").await;
    let outcome = r.outcome.unwrap();
    assert!(
        outcome.ok && outcome.failure == 0 && outcome.failure_code.is_empty(),
        "{outcome:?}"
    );
    assert_eq!(outcome.action_text, "pickNplaceAonB(book, table2)");
    assert!(outcome.settle_ticks > 0 && outcome.still && outcome.escaped.is_empty());
    assert!(
        graph(r.observation.as_ref())
            .facts()
            .contains("book On table2")
    );
    assert!(r.goal.is_none(), "no goal was set");

    // By id: the outcome names the same action.
    let space = ActionSpace::new();
    let id = space.id_of(&tal_server::scene::Action::parse("moveTo(fridge)").unwrap());
    let r = c
        .step(by_id(created.instance_id, id))
        .await
        .unwrap()
        .into_inner();
    assert_eq!(r.outcome.as_ref().unwrap().action_id, id);
    assert_eq!(r.outcome.as_ref().unwrap().action_text, "moveTo(fridge)");

    // A failed precondition is an outcome, not an error, and the world is unchanged.
    let before = r.observation.clone();
    let r = step(&mut c, created.instance_id, "pick(dumpster)").await;
    let outcome = r.outcome.unwrap();
    assert!(!outcome.ok);
    assert_eq!(
        pb::FailureReason::try_from(outcome.failure),
        Ok(pb::FailureReason::NotMovable)
    );
    assert_eq!(outcome.failure_code, "not_movable");
    assert!(
        outcome.failure_message.contains("dumpster"),
        "{}",
        outcome.failure_message
    );
    assert_eq!(r.observation, before);
    let r = step(&mut c, created.instance_id, "pick(milk)").await;
    let outcome = r.outcome.unwrap();
    assert_eq!(
        outcome.failure_code, "too_high",
        "the milk is on the fridge's top shelf"
    );
    assert!(
        outcome.failure_message.contains("climb the stool"),
        "{}",
        outcome.failure_message
    );

    let seen = c
        .observe(pb::ObserveRequest {
            instance_id: created.instance_id,
        })
        .await
        .unwrap()
        .into_inner();
    assert_eq!(seen.observation, before);
    assert_eq!((seen.actions, seen.seed), (4, 0));
    server.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn reset_is_seeded_and_omitting_the_observation_works() {
    let (server, mut c) = start().await;
    let (a, b) = (create(&mut c, 7).await, create(&mut c, 7).await);
    assert_eq!(
        bytes_of(&mut c, a).await,
        bytes_of(&mut c, b).await,
        "same seed, same world"
    );
    step(&mut c, a, "pushTo(chair, table)").await;
    let reset = c
        .reset(pb::ResetRequest {
            instance_id: a,
            seed: 7,
            omit_observation: false,
        })
        .await
        .unwrap()
        .into_inner();
    assert_eq!(graph(reset.observation.as_ref()), Scene::new(7).observe());
    assert_eq!(
        bytes_of(&mut c, a).await,
        bytes_of(&mut c, b).await,
        "a reset with the seed is the fresh world"
    );
    let other = c
        .reset(pb::ResetRequest {
            instance_id: b,
            seed: 8,
            omit_observation: true,
        })
        .await
        .unwrap()
        .into_inner();
    assert!(other.observation.is_none());
    assert_ne!(
        bytes_of(&mut c, a).await,
        bytes_of(&mut c, b).await,
        "another seed, another world"
    );
    let mut quiet = by_text(a, "moveTo(table)");
    quiet.omit_observation = true;
    let r = c.step(quiet).await.unwrap().into_inner();
    assert!(r.observation.is_none() && r.outcome.unwrap().ok);
    server.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_action_space_lists_every_executable_action() {
    let (server, mut c) = start().await;
    let space = ActionSpace::new();
    let listed = c
        .get_action_space(pb::GetActionSpaceRequest { include_all: false })
        .await
        .unwrap()
        .into_inner();
    assert_eq!(listed.enumerated as usize, space.enumerated());
    assert_eq!(listed.executable as usize, space.executable().len());
    assert_eq!(
        listed.actions.iter().map(|a| a.id).collect::<Vec<_>>(),
        space.executable()
    );
    let place = listed
        .actions
        .iter()
        .find(|a| a.text == "pickNplaceAonB(book, table2)")
        .unwrap();
    assert_eq!(
        (
            place.name.as_str(),
            place.object.as_str(),
            place.target.as_str()
        ),
        ("pickNplaceAonB", "book", "table2")
    );
    let open = listed
        .actions
        .iter()
        .find(|a| a.text == "changeState(fridge, open)")
        .unwrap();
    assert_eq!(
        (open.target.as_str(), pb::TargetState::try_from(open.state)),
        ("", Ok(pb::TargetState::Open))
    );
    let all = c
        .get_action_space(pb::GetActionSpaceRequest { include_all: true })
        .await
        .unwrap()
        .into_inner();
    assert_eq!(all.actions.len(), space.enumerated());
    assert!(
        all.actions
            .iter()
            .enumerate()
            .all(|(i, a)| a.id as usize == i)
    );
    server.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn server_info_describes_the_house_and_counts_what_is_live() {
    let (server, mut c) = start().await;
    let info = c
        .get_server_info(pb::GetServerInfoRequest {})
        .await
        .unwrap()
        .into_inner();
    assert_eq!(info.protocol, "tal.v1");
    assert_eq!(info.server_version, env!("CARGO_PKG_VERSION"));
    assert_eq!(info.node_names.len(), 36);
    assert_eq!(
        (info.node_names[0].as_str(), info.node_names[35].as_str()),
        ("floor", "robot")
    );
    assert_eq!(
        (info.state_names.len(), info.state_names[0].as_str()),
        (28, "Outside")
    );
    assert_eq!(info.action_names.len(), 11);
    assert!(!info.auth_required);
    let limits = info.limits.unwrap();
    assert!(limits.max_instances > 0 && limits.max_snapshots > 0 && limits.physics_threads > 0);
    assert_eq!((info.live_instances, info.live_snapshots), (0, 0));
    let id = create(&mut c, 1).await;
    c.create_snapshot(pb::CreateSnapshotRequest { instance_id: id })
        .await
        .unwrap();
    let info = c
        .get_server_info(pb::GetServerInfoRequest {})
        .await
        .unwrap()
        .into_inner();
    assert_eq!((info.live_instances, info.live_snapshots), (1, 1));
    c.destroy_instance(pb::DestroyInstanceRequest { instance_id: id })
        .await
        .unwrap();
    let info = c
        .get_server_info(pb::GetServerInfoRequest {})
        .await
        .unwrap()
        .into_inner();
    assert_eq!(
        (info.live_instances, info.live_snapshots),
        (0, 1),
        "snapshots outlive their instance"
    );
    server.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn goals_from_snapshots_and_observations_are_reported_by_every_step() {
    let (server, mut c) = start().await;
    let id = create(&mut c, 2).await;
    // The goal state: the book on table2, reached in a clone.
    let scout = clone_of(&mut c, id).await;
    let goal_obs = step(&mut c, scout, "pickNplaceAonB(book, table2)")
        .await
        .observation;
    let goal_snap = c
        .create_snapshot(pb::CreateSnapshotRequest { instance_id: scout })
        .await
        .unwrap()
        .into_inner()
        .snapshot_id;

    assert_refused(
        c.check_goal(pb::CheckGoalRequest { instance_id: id }).await,
        Code::FailedPrecondition,
        &["no goal", "SetGoal"],
    );
    let set = c
        .set_goal(pb::SetGoalRequest {
            instance_id: id,
            goal: Some(pb::set_goal_request::Goal::GoalSnapshotId(goal_snap)),
            start_observation: None,
        })
        .await
        .unwrap()
        .into_inner()
        .status
        .unwrap();
    assert!(!set.reached);
    assert!(
        set.task_objects.contains(&"book".to_string()),
        "{:?}",
        set.task_objects
    );
    assert!(
        set.mismatches
            .iter()
            .any(|m| m.object == "book" && m.message.contains("book On table2")),
        "{:?}",
        set.mismatches
    );
    // Its place is measured from its support in the goal, and only a place names a reference.
    for m in set.mismatches.iter().filter(|m| m.object == "book") {
        let place = m.message.contains("from its goal place");
        assert_eq!(m.reference, if place { "table2" } else { "" }, "{m:?}");
    }
    assert!(
        set.mismatches.iter().any(|m| m.reference == "table2"),
        "{:?}",
        set.mismatches
    );

    let r = step(&mut c, id, "moveTo(couch)").await;
    assert!(
        !r.goal.unwrap().reached,
        "a step that does not reach the goal says so"
    );
    let r = step(&mut c, id, "pickNplaceAonB(book, table2)").await;
    let status = r.goal.unwrap();
    assert!(status.reached && status.mismatches.is_empty(), "{status:?}");
    let checked = c
        .check_goal(pb::CheckGoalRequest { instance_id: id })
        .await
        .unwrap()
        .into_inner()
        .status
        .unwrap();
    assert!(checked.reached);

    // The same goal given as an observation, on a fresh instance.
    let fresh = create(&mut c, 2).await;
    let status = c
        .set_goal(pb::SetGoalRequest {
            instance_id: fresh,
            goal: Some(pb::set_goal_request::Goal::GoalObservation(
                goal_obs.unwrap(),
            )),
            start_observation: None,
        })
        .await
        .unwrap()
        .into_inner()
        .status
        .unwrap();
    assert!(
        status.task_objects.contains(&"book".to_string()),
        "{:?}",
        status.task_objects
    );
    // Clones carry the goal; ClearGoal removes it.
    let copy = clone_of(&mut c, fresh).await;
    assert!(
        step(&mut c, copy, "pickNplaceAonB(book, table2)")
            .await
            .goal
            .unwrap()
            .reached
    );
    c.clear_goal(pb::ClearGoalRequest { instance_id: copy })
        .await
        .unwrap();
    assert!(step(&mut c, copy, "moveTo(table)").await.goal.is_none());
    server.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_goal_of_facts_checks_only_them_and_lists_those_still_unmet() {
    let (server, mut c) = start().await;
    let id = create(&mut c, 2).await;
    let facts = |texts: &[&str]| {
        Some(pb::set_goal_request::Goal::GoalFacts(pb::GoalFacts {
            facts: texts.iter().map(|t| t.to_string()).collect(),
        }))
    };
    let set = c
        .set_goal(pb::SetGoalRequest {
            instance_id: id,
            goal: facts(&["BOOK on Table2", "not book Inside fridge"]),
            start_observation: None,
        })
        .await
        .unwrap()
        .into_inner()
        .status
        .unwrap();
    assert!(!set.reached);
    assert_eq!(set.unmet_facts, vec!["book On table2"], "canonical text");
    assert_eq!(set.task_objects, vec!["book"]);
    assert!(
        set.mismatches
            .iter()
            .any(|m| m.object == "book" && m.message.contains("`book On table2` does not hold")),
        "{:?}",
        set.mismatches
    );
    // Moving the robot changes many things a goal state would compare; a fact goal ignores them.
    let r = step(&mut c, id, "moveTo(couch)").await;
    assert_eq!(r.goal.unwrap().unmet_facts, vec!["book On table2"]);
    let copy = clone_of(&mut c, id).await;
    for instance in [id, copy] {
        let status = step(&mut c, instance, "pickNplaceAonB(book, table2)")
            .await
            .goal
            .unwrap();
        assert!(
            status.reached && status.unmet_facts.is_empty() && status.mismatches.is_empty(),
            "{status:?}"
        );
    }
    // A negated fact that stops holding is unmet again.
    let status = c
        .set_goal(pb::SetGoalRequest {
            instance_id: id,
            goal: facts(&["not book On table2"]),
            start_observation: None,
        })
        .await
        .unwrap()
        .into_inner()
        .status
        .unwrap();
    assert_eq!(status.unmet_facts, vec!["not book On table2"]);
    server.shutdown().await;
}
