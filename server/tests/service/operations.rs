//! Operating the server: health, reflection, the bearer token, idle eviction, graceful
//! shutdown, and the pipelined Session stream.

use std::time::Duration;

use prost::Message;
use tal_proto::client::{self, Bearer};
use tal_proto::v1 as pb;
use tal_server::service::{Limits, RunningServer, ServerConfig, Shutdown, TlsIdentity};
use tonic::Code;
use tonic_health::pb::health_check_response::ServingStatus;
use tonic_health::pb::{HealthCheckRequest, health_client::HealthClient};
use tonic_reflection::pb::v1::server_reflection_client::ServerReflectionClient;
use tonic_reflection::pb::v1::server_reflection_request::MessageRequest;
use tonic_reflection::pb::v1::server_reflection_response::MessageResponse;
use tonic_reflection::pb::v1::{ServerReflectionRequest, ServerReflectionResponse};

use super::*;

async fn health_of(url: &str, token: Option<&str>, service: &str) -> Result<i32, tonic::Status> {
    let channel = client::channel(url, None, Duration::from_secs(5))
        .await
        .unwrap();
    let mut health = HealthClient::with_interceptor(channel, Bearer::new(token).unwrap());
    health
        .check(HealthCheckRequest {
            service: service.to_string(),
        })
        .await
        .map(|r| r.into_inner().status)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn health_says_serving() {
    let (server, _) = start().await;
    for service in ["", "tal.v1.House"] {
        assert_eq!(
            health_of(&server.url(), None, service).await.unwrap(),
            ServingStatus::Serving as i32,
            "{service:?}"
        );
    }
    server.shutdown().await;
}

async fn reflect(url: &str, request: MessageRequest) -> MessageResponse {
    let channel = client::channel(url, None, Duration::from_secs(5))
        .await
        .unwrap();
    let mut reflection = ServerReflectionClient::new(channel);
    let request = ServerReflectionRequest {
        host: String::new(),
        message_request: Some(request),
    };
    let mut responses = reflection
        .server_reflection_info(tokio_stream::iter([request]))
        .await
        .unwrap()
        .into_inner();
    let response: ServerReflectionResponse =
        responses.message().await.unwrap().expect("one response");
    response.message_response.expect("a payload")
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn reflection_lists_the_services_and_describes_their_methods() {
    let (server, _) = start().await;
    let MessageResponse::ListServicesResponse(list) =
        reflect(&server.url(), MessageRequest::ListServices(String::new())).await
    else {
        panic!("a service list")
    };
    let names: Vec<String> = list.service.into_iter().map(|s| s.name).collect();
    for expected in [
        "tal.v1.House",
        "grpc.health.v1.Health",
        "grpc.reflection.v1.ServerReflection",
    ] {
        assert!(
            names.contains(&expected.to_string()),
            "{expected} missing from {names:?}"
        );
    }
    let MessageResponse::FileDescriptorResponse(files) = reflect(
        &server.url(),
        MessageRequest::FileContainingSymbol("tal.v1.House".into()),
    )
    .await
    else {
        panic!("file descriptors")
    };
    let files: Vec<prost_types::FileDescriptorProto> = files
        .file_descriptor_proto
        .iter()
        .map(|b| prost_types::FileDescriptorProto::decode(b.as_slice()).unwrap())
        .collect();
    let house = files
        .iter()
        .flat_map(|f| &f.service)
        .find(|s| s.name() == "House")
        .expect("the House service");
    let methods: Vec<&str> = house.method.iter().map(|m| m.name()).collect();
    for m in [
        "CreateInstance",
        "Step",
        "BatchStep",
        "Restore",
        "SetGoal",
        "GetActionSpace",
        "Session",
    ] {
        assert!(methods.contains(&m), "{m} missing from {methods:?}");
    }
    let session = house.method.iter().find(|m| m.name() == "Session").unwrap();
    assert!(session.client_streaming() && session.server_streaming());
    server.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_token_is_enforced_on_every_service() {
    let (server, mut anonymous) = start_with(ServerConfig {
        token: Some("s3cret".into()),
        ..local()
    })
    .await;
    let words = &["needs a token", "authorization: Bearer"];
    assert_refused(
        anonymous.get_server_info(pb::GetServerInfoRequest {}).await,
        Code::Unauthenticated,
        words,
    );
    assert_refused(
        anonymous
            .create_instance(pb::CreateInstanceRequest::default())
            .await,
        Code::Unauthenticated,
        words,
    );
    assert_refused(
        health_of(&server.url(), None, "").await,
        Code::Unauthenticated,
        words,
    );
    let mut wrong = client::connect(&server.url(), Some("s3cre")).await.unwrap();
    assert_refused(
        wrong.get_server_info(pb::GetServerInfoRequest {}).await,
        Code::Unauthenticated,
        &["token is wrong"],
    );
    assert_refused(
        health_of(&server.url(), Some("nope"), "").await,
        Code::Unauthenticated,
        &["token is wrong"],
    );

    let mut right = client::connect(&server.url(), Some("s3cret"))
        .await
        .unwrap();
    let info = right
        .get_server_info(pb::GetServerInfoRequest {})
        .await
        .unwrap()
        .into_inner();
    assert!(info.auth_required);
    let id = create(&mut right, 0).await;
    assert!(
        step(&mut right, id, "moveTo(table)")
            .await
            .outcome
            .unwrap()
            .ok
    );
    assert_eq!(
        health_of(&server.url(), Some("s3cret"), "").await.unwrap(),
        ServingStatus::Serving as i32
    );
    assert_eq!(
        server.core().live_instances(),
        1,
        "refused calls created nothing"
    );
    server.shutdown().await;
}

fn test_tls() -> TlsIdentity {
    let data = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/tls/");
    TlsIdentity {
        cert_pem: std::fs::read(format!("{data}server.pem")).unwrap(),
        key_pem: std::fs::read(format!("{data}server.key")).unwrap(),
    }
}

fn test_ca() -> Vec<u8> {
    std::fs::read(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/tls/ca.pem"
    ))
    .unwrap()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn with_tls_the_token_travels_encrypted_and_plaintext_is_refused() {
    let server = RunningServer::start(ServerConfig {
        token: Some("s3cret".into()),
        tls: Some(test_tls()),
        ..local()
    })
    .await
    .unwrap();
    let url = server.url();
    assert!(url.starts_with("https://127.0.0.1:"), "{url}");
    let mut c = client::connect_tls(&url, Some("s3cret"), Some(&test_ca()))
        .await
        .unwrap();
    let id = create(&mut c, 0).await;
    assert!(step(&mut c, id, "moveTo(table)").await.outcome.unwrap().ok);
    // Plaintext HTTP/2 to a TLS port gets no answer.
    let plain = url.replacen("https", "http", 1);
    let refused = match client::connect(&plain, Some("s3cret")).await {
        Err(e) => e.to_string(),
        Ok(mut c) => c
            .get_server_info(pb::GetServerInfoRequest {})
            .await
            .unwrap_err()
            .to_string(),
    };
    assert!(!refused.is_empty());
    // A client that does not trust the server's CA does not connect.
    let untrusted = client::connect_tls(
        &url,
        None,
        Some(
            &std::fs::read(concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/tests/data/tls/server.pem"
            ))
            .unwrap(),
        ),
    )
    .await;
    match untrusted {
        Err(_) => {}
        Ok(mut c) => assert!(
            c.get_server_info(pb::GetServerInfoRequest {})
                .await
                .is_err()
        ),
    }
    server.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_certificate_that_is_not_pem_is_a_start_error() {
    let err = RunningServer::start(ServerConfig {
        tls: Some(TlsIdentity {
            cert_pem: b"not a certificate".to_vec(),
            key_pem: b"not a key".to_vec(),
        }),
        ..local()
    })
    .await
    .err()
    .expect("refused");
    assert!(err.to_string().contains("TLS certificate or key"), "{err}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn idle_instances_and_snapshots_are_evicted_busy_ones_are_kept() {
    let limits = Limits {
        idle_ttl: Some(Duration::from_millis(400)),
        ..Limits::default()
    };
    let (server, mut c) = start_with(ServerConfig { limits, ..local() }).await;
    let idle = create(&mut c, 0).await;
    let busy = create(&mut c, 1).await;
    c.create_snapshot(pb::CreateSnapshotRequest { instance_id: idle })
        .await
        .unwrap();
    for _ in 0..12 {
        tokio::time::sleep(Duration::from_millis(100)).await;
        c.observe(pb::ObserveRequest { instance_id: busy })
            .await
            .unwrap();
    }
    assert_refused(
        c.observe(pb::ObserveRequest { instance_id: idle }).await,
        Code::NotFound,
        &["evicted after idling"],
    );
    assert_eq!(
        (
            server.core().live_instances(),
            server.core().live_snapshots()
        ),
        (1, 0)
    );
    server.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn shutdown_finishes_the_steps_in_flight_and_ends_sessions() {
    let (server, mut c) = start().await;
    let mut ids = Vec::new();
    for seed in 0..16 {
        ids.push(create(&mut c, seed).await);
    }
    // A session that is open when the shutdown starts.
    let (session_requests, outbound) = tokio::sync::mpsc::channel(4);
    let mut session = c
        .session(tokio_stream::wrappers::ReceiverStream::new(outbound))
        .await
        .unwrap()
        .into_inner();
    let observe = pb::session_request::Request::Observe(pb::ObserveRequest {
        instance_id: ids[0],
    });
    session_requests
        .send(pb::SessionRequest {
            tag: 1,
            request: Some(observe),
        })
        .await
        .unwrap();
    assert_eq!(session.message().await.unwrap().unwrap().tag, 1);

    // A batch of pushes (about 20 ms of physics), caught while it runs. On a loaded machine the
    // watcher may not get a core until the batch is done: then the pushes are undone by a
    // Reset of the same seeds and the batch tried again.
    let mut attempts = 0;
    let in_flight = loop {
        attempts += 1;
        let batch = pb::BatchStepRequest {
            steps: ids
                .iter()
                .map(|&id| by_text(id, "pushTo(chair, table)"))
                .collect(),
        };
        let mut batch_client = c.clone();
        let in_flight = tokio::spawn(async move { batch_client.batch_step(batch).await });
        while server.core().physics_jobs_in_flight() == 0 && !in_flight.is_finished() {
            tokio::time::sleep(Duration::from_micros(200)).await;
        }
        if server.core().physics_jobs_in_flight() > 0 {
            break in_flight;
        }
        assert!(attempts < 20, "the batch was never seen in flight");
        in_flight.await.unwrap().unwrap();
        for (seed, &id) in ids.iter().enumerate() {
            let reset = pb::ResetRequest {
                instance_id: id,
                seed: seed as u64,
                omit_observation: true,
            };
            c.reset(reset).await.unwrap();
        }
    };
    let core = server.core().clone();
    let shutdown = tokio::spawn(server.shutdown());
    let results = in_flight
        .await
        .unwrap()
        .expect("the batch in flight completes")
        .into_inner()
        .results;
    assert_eq!(results.len(), 16);
    assert!(
        results
            .iter()
            .all(|r| r.outcome.as_ref().is_some_and(|o| o.ok)),
        "every push finished"
    );
    let end = session.message().await;
    assert_refused(end, Code::Unavailable, &["shutting down"]);
    assert_eq!(shutdown.await.unwrap(), Shutdown::Graceful);
    assert_eq!(core.physics_jobs_in_flight(), 0);
    assert!(
        c.get_server_info(pb::GetServerInfoRequest {})
            .await
            .is_err(),
        "a stopped server answers nothing"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_session_answers_pipelined_requests_in_order_errors_included() {
    use pb::session_request::Request as Q;
    use pb::session_response::Response as A;
    let (server, mut c) = start().await;
    let id = create(&mut c, 5).await;
    let twin = create(&mut c, 5).await;
    let actions = random_actions(77, 30);
    let mut requests = Vec::new();
    for (k, &action) in actions.iter().enumerate() {
        requests.push(Q::Step(by_id(id, action)));
        if k == 10 {
            requests.push(Q::Step(by_id(424242, action)));
            requests.push(Q::Step(by_text(id, "pick(unicorn)")));
        }
    }
    requests.push(Q::Observe(pb::ObserveRequest { instance_id: id }));
    let tagged: Vec<pb::SessionRequest> = requests
        .into_iter()
        .enumerate()
        .map(|(k, r)| pb::SessionRequest {
            tag: 1000 + k as u64,
            request: Some(r),
        })
        .collect();
    let mut missing = tagged[0].clone();
    missing.request = None;
    let count = tagged.len() + 1;
    let mut stream = c
        .session(tokio_stream::iter(tagged.into_iter().chain([missing])))
        .await
        .unwrap()
        .into_inner();
    let mut responses = Vec::new();
    while let Some(r) = stream.message().await.unwrap() {
        responses.push(r);
    }
    assert_eq!(responses.len(), count, "one response per request");
    let mut steps = 0;
    for (k, r) in responses.iter().enumerate().take(count - 1) {
        assert_eq!(r.tag, 1000 + k as u64, "responses come in request order");
        match r.response.as_ref().unwrap() {
            A::Error(e) if k == 11 => assert!(
                e.code == Code::NotFound as i32 && e.message.contains("424242"),
                "{e:?}"
            ),
            A::Error(e) if k == 12 => assert!(
                e.code == Code::InvalidArgument as i32 && e.message.contains("unicorn"),
                "{e:?}"
            ),
            A::Step(step) => {
                // The same action one by one on a twin gives the same response.
                let one = c
                    .step(by_id(twin, actions[steps]))
                    .await
                    .unwrap()
                    .into_inner();
                assert_eq!(step, &one, "step {steps}");
                steps += 1;
            }
            A::Observe(o) => assert_eq!(o.actions, 30),
            other => panic!("response {k}: unexpected {other:?}"),
        }
    }
    let last = responses.last().unwrap().response.as_ref().unwrap();
    assert!(
        matches!(last, A::Error(e) if e.code == Code::InvalidArgument as i32 && e.message.contains("request is required")),
        "{last:?}"
    );
    assert_eq!(steps, 30);
    server.shutdown().await;
}
