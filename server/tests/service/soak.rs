//! A bounded soak: several clients send random valid and invalid requests, with instances and
//! snapshots created and destroyed all along, for about a minute (`TAL_SOAK_SECS`). Every
//! answer must be one the request can get; at the end the server is healthy and its live
//! counts are back where they started.

use std::time::{Duration, Instant};

use tal_proto::v1 as pb;
use tal_server::scene::rng::SceneRng;
use tal_server::service::{Limits, ServerConfig, Shutdown};
use tonic::{Code, Status};

use super::*;

const CLIENTS: u64 = 4;
const OWN_INSTANCES: usize = 5;

/// The codes a request may get besides success: anything else is a failure of the test.
fn expect(result: Result<(), Status>, allowed: &[Code], what: &str) -> bool {
    match result {
        Ok(()) => true,
        Err(s) if allowed.contains(&s.code()) && !s.message().is_empty() => false,
        Err(s) => panic!("{what}: unexpected {s:?}"),
    }
}

async fn client_loop(url: String, seed: u64, until: Instant) -> usize {
    let mut c = client::connect(&url, None).await.unwrap();
    let mut rng = SceneRng::new(seed);
    let (mut instances, mut snapshots): (Vec<u64>, Vec<u64>) = (Vec::new(), Vec::new());
    let mut requests = 0;
    let full = &[Code::ResourceExhausted];
    while Instant::now() < until {
        requests += 1;
        let pick = |rng: &mut SceneRng, ids: &Vec<u64>| ids[rng.below(ids.len())];
        match rng.below(12) {
            0 | 1 if instances.len() < OWN_INSTANCES => {
                let r = c
                    .create_instance(pb::CreateInstanceRequest {
                        seed: rng.below(1000) as u64,
                        omit_observation: rng.below(2) == 0,
                    })
                    .await;
                if let Ok(r) = &r {
                    instances.push(r.get_ref().instance_id);
                }
                expect(r.map(|_| ()), full, "create");
            }
            2 if !instances.is_empty() => {
                let id = instances.swap_remove(rng.below(instances.len()));
                c.destroy_instance(pb::DestroyInstanceRequest { instance_id: id })
                    .await
                    .unwrap();
            }
            3..=5 if !instances.is_empty() => {
                let id = pick(&mut rng, &instances);
                let r = c
                    .step(by_id(id, random_actions(rng.next_u64(), 1)[0]))
                    .await
                    .unwrap()
                    .into_inner();
                assert!(r.outcome.is_some() && r.observation.is_some());
            }
            6 if !instances.is_empty() => {
                let mut ids = instances.clone();
                ids.truncate(1 + rng.below(ids.len()));
                let steps = ids
                    .iter()
                    .map(|&id| by_id(id, random_actions(rng.next_u64(), 1)[0]))
                    .collect();
                let r = c
                    .batch_step(pb::BatchStepRequest { steps })
                    .await
                    .unwrap()
                    .into_inner();
                assert_eq!(r.results.len(), ids.len());
            }
            7 if !instances.is_empty() => {
                let id = pick(&mut rng, &instances);
                let r = c
                    .create_snapshot(pb::CreateSnapshotRequest { instance_id: id })
                    .await;
                if let Ok(r) = &r {
                    snapshots.push(r.get_ref().snapshot_id);
                }
                expect(r.map(|_| ()), full, "snapshot");
            }
            8 if !instances.is_empty() && !snapshots.is_empty() => {
                let (id, snapshot_id) = (pick(&mut rng, &instances), pick(&mut rng, &snapshots));
                let source = if rng.below(2) == 0 {
                    pb::restore_request::Source::SnapshotId(snapshot_id)
                } else {
                    let data = c
                        .export_snapshot(pb::ExportSnapshotRequest { snapshot_id })
                        .await
                        .unwrap()
                        .into_inner()
                        .data;
                    pb::restore_request::Source::Data(data)
                };
                c.restore(pb::RestoreRequest {
                    instance_id: id,
                    source: Some(source),
                    omit_observation: true,
                })
                .await
                .unwrap();
            }
            9 if !snapshots.is_empty() => {
                let id = snapshots.swap_remove(rng.below(snapshots.len()));
                c.delete_snapshot(pb::DeleteSnapshotRequest { snapshot_id: id })
                    .await
                    .unwrap();
            }
            10 if !instances.is_empty() => {
                let id = pick(&mut rng, &instances);
                let r = c
                    .clone_instance(pb::CloneInstanceRequest { instance_id: id })
                    .await;
                match r {
                    Ok(r) if instances.len() < OWN_INSTANCES => {
                        instances.push(r.into_inner().instance_id)
                    }
                    Ok(r) => {
                        c.destroy_instance(pb::DestroyInstanceRequest {
                            instance_id: r.into_inner().instance_id,
                        })
                        .await
                        .unwrap();
                    }
                    Err(s) => assert!(!expect(Err(s), full, "clone")),
                }
            }
            _ => {
                // Invalid requests: each must be refused with its code and change nothing.
                let id = if instances.is_empty() {
                    0
                } else {
                    pick(&mut rng, &instances)
                };
                let bad = match rng.below(4) {
                    0 => c.step(by_id(id.max(1), 999_999)).await.map(|_| ()),
                    1 => c.step(by_text(u64::MAX, "moveTo(table)")).await.map(|_| ()),
                    2 => c
                        .restore(pb::RestoreRequest {
                            instance_id: id,
                            source: Some(pb::restore_request::Source::Data(vec![7u8; 64].into())),
                            omit_observation: true,
                        })
                        .await
                        .map(|_| ()),
                    _ => c
                        .export_snapshot(pb::ExportSnapshotRequest {
                            snapshot_id: u64::MAX,
                        })
                        .await
                        .map(|_| ()),
                };
                assert!(
                    !expect(
                        bad,
                        &[Code::InvalidArgument, Code::NotFound],
                        "invalid request"
                    ),
                    "an invalid request succeeded"
                );
            }
        }
    }
    for id in instances {
        c.destroy_instance(pb::DestroyInstanceRequest { instance_id: id })
            .await
            .unwrap();
    }
    for id in snapshots {
        c.delete_snapshot(pb::DeleteSnapshotRequest { snapshot_id: id })
            .await
            .unwrap();
    }
    requests
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_minute_of_random_requests_with_churn_leaves_nothing_behind() {
    let secs: u64 = std::env::var("TAL_SOAK_SECS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(60);
    // Limits low enough that the clients run into them.
    let limits = Limits {
        max_instances: 16,
        max_snapshots: 12,
        idle_ttl: None,
        ..Limits::default()
    };
    let (server, mut c) = start_with(ServerConfig { limits, ..local() }).await;
    let until = Instant::now() + Duration::from_secs(secs);
    let clients: Vec<_> = (0..CLIENTS)
        .map(|k| tokio::spawn(client_loop(server.url(), 900 + k, until)))
        .collect();
    let mut requests = 0;
    for client in clients {
        requests += client.await.expect("a client panicked");
    }
    assert!(
        requests > 200 * CLIENTS as usize / 4,
        "only {requests} requests in {secs} s"
    );
    let info = c
        .get_server_info(pb::GetServerInfoRequest {})
        .await
        .unwrap()
        .into_inner();
    assert_eq!(
        (info.live_instances, info.live_snapshots),
        (0, 0),
        "after {requests} requests"
    );
    assert_eq!(server.core().physics_jobs_in_flight(), 0);
    assert_eq!(server.shutdown().await, Shutdown::Graceful);
}
