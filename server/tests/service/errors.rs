//! Every bad input gets its status code and a message that names the bad part, and changes
//! nothing: the instance's snapshot bytes are the same before and after.

use tal_proto::v1 as pb;
use tal_server::service::{Limits, ServerConfig};
use tonic::Code;

use super::*;

const MISSING: u64 = 424242;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn unknown_instances_and_snapshots_are_not_found() {
    let (server, mut c) = start().await;
    let id = create(&mut c, 0).await;
    let before = bytes_of(&mut c, id).await;
    let words = &["instance 424242", "does not exist"];
    assert_refused(
        c.step(by_text(MISSING, "moveTo(table)")).await,
        Code::NotFound,
        words,
    );
    assert_refused(
        c.observe(pb::ObserveRequest {
            instance_id: MISSING,
        })
        .await,
        Code::NotFound,
        words,
    );
    assert_refused(
        c.reset(pb::ResetRequest {
            instance_id: MISSING,
            seed: 1,
            omit_observation: true,
        })
        .await,
        Code::NotFound,
        words,
    );
    assert_refused(
        c.clone_instance(pb::CloneInstanceRequest {
            instance_id: MISSING,
        })
        .await,
        Code::NotFound,
        words,
    );
    assert_refused(
        c.destroy_instance(pb::DestroyInstanceRequest {
            instance_id: MISSING,
        })
        .await,
        Code::NotFound,
        words,
    );
    assert_refused(
        c.create_snapshot(pb::CreateSnapshotRequest {
            instance_id: MISSING,
        })
        .await,
        Code::NotFound,
        words,
    );
    assert_refused(
        c.clear_goal(pb::ClearGoalRequest {
            instance_id: MISSING,
        })
        .await,
        Code::NotFound,
        words,
    );
    let words = &["snapshot 424242", "does not exist"];
    assert_refused(
        c.export_snapshot(pb::ExportSnapshotRequest {
            snapshot_id: MISSING,
        })
        .await,
        Code::NotFound,
        words,
    );
    assert_refused(
        c.delete_snapshot(pb::DeleteSnapshotRequest {
            snapshot_id: MISSING,
        })
        .await,
        Code::NotFound,
        words,
    );
    let restore = pb::RestoreRequest {
        instance_id: id,
        source: Some(pb::restore_request::Source::SnapshotId(MISSING)),
        omit_observation: true,
    };
    assert_refused(c.restore(restore).await, Code::NotFound, words);
    let goal = pb::SetGoalRequest {
        instance_id: id,
        goal: Some(pb::set_goal_request::Goal::GoalSnapshotId(MISSING)),
        start_observation: None,
    };
    assert_refused(c.set_goal(goal).await, Code::NotFound, words);
    // A destroyed instance is gone for good; its id is not reused.
    c.destroy_instance(pb::DestroyInstanceRequest { instance_id: id })
        .await
        .unwrap();
    assert_refused(
        c.observe(pb::ObserveRequest { instance_id: id }).await,
        Code::NotFound,
        &["does not exist"],
    );
    let next = create(&mut c, 0).await;
    assert!(next > id);
    assert_eq!(bytes_of(&mut c, next).await, before);
    server.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn malformed_actions_are_invalid_arguments_that_change_nothing() {
    let (server, mut c) = start().await;
    let id = create(&mut c, 0).await;
    step(&mut c, id, "pushTo(chair, table)").await;
    let before = bytes_of(&mut c, id).await;
    assert_refused(
        c.step(by_id(id, 5250)).await,
        Code::InvalidArgument,
        &["action id 5250", "0 to 5249"],
    );
    assert_refused(
        c.step(by_text(id, "pushTo(book, moon)")).await,
        Code::InvalidArgument,
        &["parameter 2", "moon"],
    );
    assert_refused(
        c.step(by_text(id, "fly(book)")).await,
        Code::InvalidArgument,
        &["fly"],
    );
    assert_refused(
        c.step(by_text(id, "pick(book, table)")).await,
        Code::InvalidArgument,
        &["pick"],
    );
    // A 5 MB text is refused unread: INVALID_ARGUMENT with a short message, not a 5 MB echo
    // (which standard clients reject as metadata too large, and see as RESOURCE_EXHAUSTED).
    let huge = format!("pick({})", "x".repeat(5 << 20));
    let status = c.step(by_text(id, &huge)).await.unwrap_err();
    assert_eq!(
        status.code(),
        Code::InvalidArgument,
        "{}",
        status.message().len()
    );
    assert!(
        status.message().len() < 200 && status.message().contains("at most 256 bytes"),
        "{}",
        status.message()
    );
    let mut no_action = by_text(id, "x");
    no_action.action = None;
    assert_refused(
        c.step(no_action).await,
        Code::InvalidArgument,
        &["action", "required"],
    );
    let restore = pb::RestoreRequest {
        instance_id: id,
        source: None,
        omit_observation: true,
    };
    assert_refused(
        c.restore(restore).await,
        Code::InvalidArgument,
        &["source", "required"],
    );
    assert_eq!(bytes_of(&mut c, id).await, before);
    server.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn corrupt_or_foreign_snapshot_bytes_are_refused_everywhere() {
    let (server, mut c) = start().await;
    let id = create(&mut c, 3).await;
    step(&mut c, id, "pickNplaceAonB(book, table2)").await;
    let good = bytes_of(&mut c, id).await;
    let other = create(&mut c, 4).await;
    let before = bytes_of(&mut c, other).await;
    let mut flipped = good.clone();
    let last = flipped.len() - 1;
    flipped[last] ^= 0x40;
    let mut version = good.clone();
    version[8] = 99;
    // A snapshot of a server with its own random key: the same house, another deployment.
    let (elsewhere, mut e) = start_with(ServerConfig::local()).await;
    let other_server = create(&mut e, 3).await;
    let foreign = bytes_of(&mut e, other_server).await;
    elsewhere.shutdown().await;
    let cases: Vec<(Vec<u8>, &[&str])> = vec![
        (flipped, &["snapshot bytes", "seal does not match"]),
        (foreign, &["seal does not match", "--snapshot-key-file"]),
        (
            good[..good.len() / 2].to_vec(),
            &["snapshot bytes", "truncated"],
        ),
        (
            b"PNG\r\n this is not a snapshot at all, just some bytes".to_vec(),
            &["snapshot bytes", "not a tal snapshot"],
        ),
        (version, &["snapshot bytes", "version 99"]),
        (vec![], &["snapshot bytes", "truncated"]),
    ];
    for (bytes, words) in cases {
        let restore = pb::RestoreRequest {
            instance_id: other,
            source: Some(pb::restore_request::Source::Data(bytes.clone().into())),
            omit_observation: true,
        };
        assert_refused(c.restore(restore).await, Code::InvalidArgument, words);
        assert_refused(
            c.import_snapshot(pb::ImportSnapshotRequest {
                data: bytes.clone().into(),
            })
            .await,
            Code::InvalidArgument,
            words,
        );
        let goal = pb::SetGoalRequest {
            instance_id: other,
            goal: Some(pb::set_goal_request::Goal::GoalSnapshotData(bytes.into())),
            start_observation: None,
        };
        assert_refused(c.set_goal(goal).await, Code::InvalidArgument, words);
    }
    assert_eq!(
        bytes_of(&mut c, other).await,
        before,
        "refused restores leave the instance as it was"
    );
    assert_refused(
        c.check_goal(pb::CheckGoalRequest { instance_id: other })
            .await,
        Code::FailedPrecondition,
        &["no goal"],
    );
    assert_eq!(
        server.core().live_snapshots(),
        0,
        "refused imports keep nothing"
    );
    server.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_goal_observations_name_the_field_and_the_problem() {
    let (server, mut c) = start().await;
    let id = create(&mut c, 0).await;
    let good = c
        .observe(pb::ObserveRequest { instance_id: id })
        .await
        .unwrap()
        .into_inner()
        .observation
        .unwrap();
    let mut short = good.clone();
    short.positions.truncate(10);
    let goal = pb::SetGoalRequest {
        instance_id: id,
        goal: Some(pb::set_goal_request::Goal::GoalObservation(short)),
        start_observation: None,
    };
    assert_refused(
        c.set_goal(goal).await,
        Code::InvalidArgument,
        &["goal_observation", "positions has 10 values"],
    );
    let mut bad_edge = good.clone();
    bad_edge.edge_from[0] = 77;
    let goal = pb::SetGoalRequest {
        instance_id: id,
        goal: Some(pb::set_goal_request::Goal::GoalObservation(good.clone())),
        start_observation: Some(bad_edge),
    };
    assert_refused(
        c.set_goal(goal).await,
        Code::InvalidArgument,
        &["start_observation", "from node 77"],
    );
    let goal = pb::SetGoalRequest {
        instance_id: id,
        goal: None,
        start_observation: None,
    };
    assert_refused(
        c.set_goal(goal).await,
        Code::InvalidArgument,
        &["goal", "required"],
    );
    assert_refused(
        c.check_goal(pb::CheckGoalRequest { instance_id: id }).await,
        Code::FailedPrecondition,
        &["no goal"],
    );
    server.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_goal_facts_name_the_fact_and_the_word_and_set_nothing() {
    let (server, mut c) = start().await;
    let id = create(&mut c, 0).await;
    let refused = |texts: Vec<String>| pb::SetGoalRequest {
        instance_id: id,
        goal: Some(pb::set_goal_request::Goal::GoalFacts(pb::GoalFacts {
            facts: texts,
        })),
        start_observation: None,
    };
    let cases: Vec<(Vec<String>, Vec<&str>)> = vec![
        (
            vec!["light is Off".into(), "book Onn table2".into()],
            vec!["goal_facts", "facts[1]", "`Onn` is not a relation"],
        ),
        (
            vec!["milkk Inside fridge".into()],
            vec!["facts[0]", "`milkk` is not an object"],
        ),
        (vec!["light is Dim".into()], vec!["`Dim` is not a state"]),
        (vec!["the milk in the fridge".into()], vec!["is not a fact"]),
        (vec![], vec!["no facts"]),
        (vec!["light is Off".into(); 65], vec!["65 facts", "64"]),
        (vec!["x".repeat(100_000)], vec!["facts[0] is 100000 bytes"]),
    ];
    for (texts, words) in cases {
        let status = c.set_goal(refused(texts)).await.unwrap_err();
        assert_eq!(status.code(), Code::InvalidArgument, "{status:?}");
        assert!(
            status.message().len() < 400,
            "not echoed: {}",
            status.message().len()
        );
        for w in words {
            assert!(status.message().contains(w), "{w}: {}", status.message());
        }
    }
    assert_refused(
        c.check_goal(pb::CheckGoalRequest { instance_id: id }).await,
        Code::FailedPrecondition,
        &["no goal"],
    );
    server.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_refused_batch_changes_no_instance() {
    let config = ServerConfig {
        limits: Limits {
            max_batch: 4,
            ..Limits::default()
        },
        ..local()
    };
    let (server, mut c) = start_with(config).await;
    let ids = [
        create(&mut c, 0).await,
        create(&mut c, 1).await,
        create(&mut c, 2).await,
    ];
    let mut before = Vec::new();
    for &id in &ids {
        before.push(bytes_of(&mut c, id).await);
    }
    let batch = |steps: Vec<pb::StepRequest>| pb::BatchStepRequest { steps };
    let push = |id| by_text(id, "pushTo(chair, table)");
    let r = c
        .batch_step(batch(vec![push(ids[0]), push(ids[1]), push(ids[0])]))
        .await;
    assert_refused(
        r,
        Code::InvalidArgument,
        &[
            "items 0 and 2",
            &format!("instance {}", ids[0]),
            "at most once",
        ],
    );
    let r = c
        .batch_step(batch(vec![push(ids[0]), push(ids[1]), push(MISSING)]))
        .await;
    assert_refused(r, Code::NotFound, &["batch item 2", "instance 424242"]);
    let r = c
        .batch_step(batch(vec![
            push(ids[0]),
            by_text(ids[1], "pushTo(chair, moon)"),
            push(ids[2]),
        ]))
        .await;
    assert_refused(r, Code::InvalidArgument, &["batch item 1", "moon"]);
    let r = c
        .batch_step(batch((0..5).map(|_| push(ids[0])).collect()))
        .await;
    assert_refused(r, Code::ResourceExhausted, &["5 steps", "limit of 4"]);
    for (k, &id) in ids.iter().enumerate() {
        assert_eq!(
            bytes_of(&mut c, id).await,
            before[k],
            "instance {id} changed"
        );
    }
    let empty = c.batch_step(batch(vec![])).await.unwrap().into_inner();
    assert!(empty.results.is_empty());
    server.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn limits_are_resource_exhausted_and_free_up_again() {
    let config = ServerConfig {
        limits: Limits {
            max_instances: 2,
            max_snapshots: 1,
            ..Limits::default()
        },
        ..local()
    };
    let (server, mut c) = start_with(config).await;
    let a = create(&mut c, 0).await;
    let b = create(&mut c, 1).await;
    let words = &["2 instances", "--max-instances"];
    assert_refused(
        c.create_instance(pb::CreateInstanceRequest {
            seed: 2,
            omit_observation: true,
        })
        .await,
        Code::ResourceExhausted,
        words,
    );
    assert_refused(
        c.clone_instance(pb::CloneInstanceRequest { instance_id: a })
            .await,
        Code::ResourceExhausted,
        words,
    );
    let snap = c
        .create_snapshot(pb::CreateSnapshotRequest { instance_id: a })
        .await
        .unwrap()
        .into_inner()
        .snapshot_id;
    let data = c
        .export_snapshot(pb::ExportSnapshotRequest { snapshot_id: snap })
        .await
        .unwrap()
        .into_inner()
        .data;
    let words = &["1 snapshots", "--max-snapshots"];
    assert_refused(
        c.create_snapshot(pb::CreateSnapshotRequest { instance_id: b })
            .await,
        Code::ResourceExhausted,
        words,
    );
    assert_refused(
        c.import_snapshot(pb::ImportSnapshotRequest { data }).await,
        Code::ResourceExhausted,
        words,
    );
    c.destroy_instance(pb::DestroyInstanceRequest { instance_id: b })
        .await
        .unwrap();
    c.delete_snapshot(pb::DeleteSnapshotRequest { snapshot_id: snap })
        .await
        .unwrap();
    c.clone_instance(pb::CloneInstanceRequest { instance_id: a })
        .await
        .unwrap();
    c.create_snapshot(pb::CreateSnapshotRequest { instance_id: a })
        .await
        .unwrap();
    server.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sessions_beyond_the_limit_are_refused_until_one_closes() {
    let (server, mut c, reported) = start_with_limits(Limits {
        max_sessions: 1,
        ..Limits::default()
    })
    .await;
    assert_eq!(reported.max_sessions, 1);
    // The first session stays open while its request stream does.
    let (open, requests) = tokio::sync::mpsc::channel::<pb::SessionRequest>(4);
    let first = c
        .session(tokio_stream::wrappers::ReceiverStream::new(requests))
        .await
        .unwrap();
    assert_eq!(server.core().open_sessions(), 1);
    assert_refused(
        c.session(tokio_stream::iter(Vec::<pb::SessionRequest>::new()))
            .await,
        Code::ResourceExhausted,
        &["1 sessions open", "--max-sessions"],
    );
    drop(open);
    drop(first);
    for _ in 0..100 {
        if server.core().open_sessions() == 0 {
            break;
        }
        tokio::time::sleep(std::time::Duration::from_millis(10)).await;
    }
    assert_eq!(
        server.core().open_sessions(),
        0,
        "a closed session frees its seat"
    );
    c.session(tokio_stream::iter(Vec::<pb::SessionRequest>::new()))
        .await
        .unwrap();
    server.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn one_connection_never_has_more_requests_in_flight_than_its_limit() {
    let config = ServerConfig {
        limits: Limits {
            max_requests_per_connection: 2,
            ..Limits::default()
        },
        ..local()
    };
    let (server, mut c) = start_with(config).await;
    let mut ids = Vec::new();
    for seed in 0..12 {
        ids.push(create(&mut c, seed).await);
    }
    let core = server.core().clone();
    let watching = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(true));
    let watcher = {
        let watching = watching.clone();
        tokio::spawn(async move {
            let mut peak = 0;
            while watching.load(std::sync::atomic::Ordering::Acquire) {
                peak = peak.max(core.physics_jobs_in_flight());
                tokio::task::yield_now().await;
            }
            peak
        })
    };
    // Twelve pushes at once on one channel: the client holds back what the server's HTTP/2
    // stream limit does not allow, and every request completes.
    let pushes: Vec<_> = ids
        .iter()
        .map(|&id| {
            let mut c = c.clone();
            tokio::spawn(async move { c.step(by_text(id, "pushTo(box, stick)")).await })
        })
        .collect();
    for push in pushes {
        push.await.unwrap().unwrap();
    }
    watching.store(false, std::sync::atomic::Ordering::Release);
    let peak = watcher.await.unwrap();
    assert!(
        (1..=2).contains(&peak),
        "{peak} physics jobs at once from one connection"
    );
    server.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn one_address_holds_at_most_its_connections_and_gets_a_seat_back_when_one_closes() {
    let config = ServerConfig {
        limits: Limits {
            max_connections_per_ip: 2,
            ..Limits::default()
        },
        ..local()
    };
    let (server, mut first) = start_with(config).await;
    let mut second = client::connect(&server.url(), None).await.unwrap();
    for c in [&mut first, &mut second] {
        let info = c
            .get_server_info(pb::GetServerInfoRequest {})
            .await
            .unwrap()
            .into_inner();
        assert_eq!(info.limits.unwrap().max_connections_per_ip, 2);
    }
    let loopback: std::net::IpAddr = "127.0.0.1".parse().unwrap();
    assert_eq!(server.connections_from(loopback), 2);
    // A third connection is closed on accept: connecting or its first call fails.
    let url = server.url();
    let third = async move {
        let mut c = client::connect(&url, None)
            .await
            .map_err(|e| e.to_string())?;
        c.get_server_info(pb::GetServerInfoRequest {})
            .await
            .map_err(|s| s.to_string())
    };
    assert!(third.await.is_err(), "a third connection was served");
    assert_eq!(server.connections_from(loopback), 2);
    drop(second);
    for _ in 0..500 {
        if server.connections_from(loopback) < 2 {
            break;
        }
        tokio::time::sleep(std::time::Duration::from_millis(10)).await;
    }
    assert_eq!(
        server.connections_from(loopback),
        1,
        "a closed connection frees its seat"
    );
    let mut again = client::connect(&server.url(), None).await.unwrap();
    again
        .get_server_info(pb::GetServerInfoRequest {})
        .await
        .unwrap();
    first
        .get_server_info(pb::GetServerInfoRequest {})
        .await
        .unwrap();
    server.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_call_past_the_servers_deadline_gets_deadline_exceeded_and_its_steps_still_finish() {
    let deadline = std::time::Duration::from_millis(300);
    let (server, mut c, reported) = start_with_limits(Limits {
        request_timeout: Some(deadline),
        ..Limits::default()
    })
    .await;
    assert_eq!(reported.request_timeout_ms, 300);
    let first = create(&mut c, 0).await;
    let mut ids = vec![first];
    for _ in 1..256 {
        ids.push(clone_of(&mut c, first).await);
    }
    // 256 pushes of the box take seconds on two physics threads.
    let batch = pb::BatchStepRequest {
        steps: ids
            .iter()
            .map(|&id| by_text(id, "pushTo(box, stick)"))
            .collect(),
    };
    let started = std::time::Instant::now();
    let refused = c.batch_step(batch).await.unwrap_err();
    assert_eq!(refused.code(), Code::DeadlineExceeded, "{refused:?}");
    assert!(
        refused.message().contains("--request-timeout"),
        "the message names the limit: {}",
        refused.message()
    );
    assert!(
        started.elapsed() < deadline * 10,
        "answered at the deadline"
    );
    // The steps run to their end: every instance ends one whole action further, none half-way.
    // Until then an Observe waits for its instance behind the batch's queue, and may itself
    // run past the deadline.
    let mut after = Vec::new();
    for &id in &ids {
        let mut actions = None;
        for _ in 0..200 {
            let observed = c.observe(pb::ObserveRequest { instance_id: id }).await;
            match observed {
                Ok(r) => {
                    actions = Some(r.into_inner().actions);
                    break;
                }
                Err(s) if s.code() == Code::DeadlineExceeded => continue,
                Err(s) => panic!("observing instance {id}: {s:?}"),
            }
        }
        after.push(actions.expect("the batch finishes within 200 deadlines"));
    }
    assert!(
        after.iter().all(|&a| a == 1),
        "actions after the batch: {after:?}"
    );
    server.shutdown().await;
}
