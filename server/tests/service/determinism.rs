//! Over RPC, a clone or a restored snapshot continues exactly as the original; a batch step
//! equals the same steps one by one; concurrent clients get correct, independent results.

use tal_proto::client;
use tal_proto::v1 as pb;
use tal_server::scene::{ActionSpace, Scene};

use super::*;

/// The actions every continuation takes: pushes, a placement into a container, doors, drops.
const CONTINUATION: &[&str] = &[
    "pushTo(chair, table)",
    "pickNplaceAonB(cube_red, box)",
    "pushTo(box, stick)",
    "changeState(fridge, open)",
    "pick(apple)",
    "moveTo(fridge)",
    "pickNplaceAonB(apple, fridge)",
    "pushTo(stool, couch)",
];

async fn continue_with(c: &mut Client, id: u64) -> Vec<pb::StepResponse> {
    let mut responses = Vec::new();
    for text in CONTINUATION {
        responses.push(step(c, id, text).await);
    }
    responses
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn clones_and_restores_continue_bit_identically() {
    let (server, mut c) = start().await;
    let original = create(&mut c, 11).await;
    for text in [
        "pickNplaceAonB(book, table2)",
        "pushTo(chair, couch)",
        "moveTo(shelf)",
    ] {
        step(&mut c, original, text).await;
    }
    let snapshot_id = c
        .create_snapshot(pb::CreateSnapshotRequest {
            instance_id: original,
        })
        .await
        .unwrap()
        .into_inner()
        .snapshot_id;
    let exported = c
        .export_snapshot(pb::ExportSnapshotRequest { snapshot_id })
        .await
        .unwrap()
        .into_inner()
        .data;
    let clone = clone_of(&mut c, original).await;
    let by_id = create(&mut c, 99).await;
    use pb::restore_request::Source;
    restore(&mut c, by_id, Source::SnapshotId(snapshot_id))
        .await
        .unwrap();
    let by_bytes = create(&mut c, 98).await;
    restore(&mut c, by_bytes, Source::Data(exported.clone()))
        .await
        .unwrap();
    let imported = c
        .import_snapshot(pb::ImportSnapshotRequest { data: exported })
        .await
        .unwrap()
        .into_inner()
        .snapshot_id;
    let by_import = create(&mut c, 97).await;
    restore(&mut c, by_import, Source::SnapshotId(imported))
        .await
        .unwrap();

    let reference = continue_with(&mut c, original).await;
    assert!(
        reference
            .iter()
            .filter(|r| r.outcome.as_ref().unwrap().ok)
            .count()
            >= 5,
        "the continuation must do real work"
    );
    let final_bytes = bytes_of(&mut c, original).await;
    for id in [clone, by_id, by_bytes, by_import] {
        assert_eq!(
            continue_with(&mut c, id).await,
            reference,
            "instance {id} diverged"
        );
        assert_eq!(
            bytes_of(&mut c, id).await,
            final_bytes,
            "instance {id} ended in another state"
        );
    }
    server.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[allow(clippy::needless_range_loop)] // rounds index every plan at once
async fn a_batch_step_equals_the_same_steps_one_by_one() {
    let (server, mut c) = start().await;
    let n = 8;
    let (mut batched, mut single) = (Vec::new(), Vec::new());
    for seed in 0..n {
        batched.push(create(&mut c, seed).await);
        single.push(create(&mut c, seed).await);
    }
    let plans: Vec<Vec<u32>> = (0..n).map(|seed| random_actions(100 + seed, 12)).collect();
    for round in 0..12 {
        // Items in reverse id order: results must still come back in request order.
        let order: Vec<usize> = (0..n as usize).rev().collect();
        let request = pb::BatchStepRequest {
            steps: order
                .iter()
                .map(|&i| by_id(batched[i], plans[i][round]))
                .collect(),
        };
        let results = c.batch_step(request).await.unwrap().into_inner().results;
        assert_eq!(results.len(), order.len());
        for (result, &i) in results.iter().zip(&order) {
            let one = c
                .step(by_id(single[i], plans[i][round]))
                .await
                .unwrap()
                .into_inner();
            assert_eq!(result, &one, "round {round}, instance {i}");
            assert_eq!(result.outcome.as_ref().unwrap().action_id, plans[i][round]);
        }
    }
    for i in 0..n as usize {
        assert_eq!(
            bytes_of(&mut c, batched[i]).await,
            bytes_of(&mut c, single[i]).await
        );
    }
    server.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn eight_concurrent_clients_get_correct_independent_results() {
    const CLIENTS: u64 = 8;
    const STEPS: usize = 200;
    let (server, _) = start().await;
    let url = server.url();
    // What each client must see, computed in-process from the same seeds and actions.
    let expected = tokio::task::spawn_blocking(|| {
        let space = ActionSpace::new();
        (0..CLIENTS)
            .map(|k| {
                let mut scene = Scene::new(k);
                let outcomes: Vec<(bool, u32)> = random_actions(500 + k, STEPS)
                    .into_iter()
                    .map(|id| {
                        let o = scene.step(&space.get(id).unwrap());
                        (o.result.is_ok(), o.ticks)
                    })
                    .collect();
                (outcomes, scene.snapshot(&key()))
            })
            .collect::<Vec<_>>()
    });
    let clients: Vec<_> = (0..CLIENTS)
        .map(|k| {
            let url = url.clone();
            tokio::spawn(async move {
                let mut c = client::connect(&url, None).await.unwrap();
                let id = create(&mut c, k).await;
                let mut outcomes = Vec::new();
                for action in random_actions(500 + k, STEPS) {
                    let mut request = by_id(id, action);
                    request.omit_observation = true;
                    let o = c.step(request).await.unwrap().into_inner().outcome.unwrap();
                    outcomes.push((o.ok, o.settle_ticks));
                }
                (outcomes, bytes_of(&mut c, id).await)
            })
        })
        .collect();
    let expected = expected.await.unwrap();
    for (k, handle) in clients.into_iter().enumerate() {
        let (outcomes, bytes) = handle.await.unwrap();
        assert_eq!(outcomes, expected[k].0, "client {k}'s outcomes");
        assert!(
            bytes == expected[k].1,
            "client {k}'s final state differs from the in-process run"
        );
        let succeeded = outcomes.iter().filter(|o| o.0).count();
        eprintln!("client {k}: {succeeded} ok");
        assert!(
            succeeded >= 5,
            "client {k} should succeed sometimes, not {succeeded} times of {STEPS}"
        );
    }
    assert_eq!(server.core().live_instances(), CLIENTS as usize);
    server.shutdown().await;
}
