//! The `tal-server` command: the bound address is the first line on stdout, the token file is
//! enforced, SIGTERM shuts it down gracefully, and bad flags are errors that name the flag.

use std::io::{BufRead, BufReader, Read};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use tal_proto::v1 as pb;
use tonic::Code;

use super::*;

fn tal_server(args: &[&str]) -> Command {
    let mut command = Command::new(env!("CARGO_BIN_EXE_tal-server"));
    command
        .args(args)
        .env_remove("TAL_TOKEN")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    command
}

/// Starts the binary and reads the address it prints first.
fn spawn(command: &mut Command) -> (Child, String) {
    let mut child = command.spawn().expect("tal-server starts");
    let mut line = String::new();
    BufReader::new(child.stdout.as_mut().unwrap())
        .read_line(&mut line)
        .expect("a first line");
    let addr = line.trim().to_string();
    assert!(
        addr.starts_with("127.0.0.1:") && !addr.ends_with(":0"),
        "the first line is the bound address, got {line:?}"
    );
    (child, format!("http://{addr}"))
}

/// Sends SIGTERM and waits for the exit; returns whether it succeeded and what it logged.
fn terminate(mut child: Child) -> (bool, String) {
    let killed = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(killed.success());
    let started = Instant::now();
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        assert!(
            started.elapsed() < Duration::from_secs(20),
            "tal-server did not stop after SIGTERM"
        );
        std::thread::sleep(Duration::from_millis(20));
    };
    let mut logs = String::new();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut logs)
        .unwrap();
    (status.success(), logs)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn serves_on_a_free_port_with_a_token_file_and_stops_on_sigterm() {
    let token_file = std::env::temp_dir().join(format!("tal-token-{}", std::process::id()));
    std::fs::write(&token_file, "  tok-123\n").unwrap();
    let (child, url) = spawn(
        tal_server(&[
            "--addr",
            "127.0.0.1:0",
            "--token-file",
            token_file.to_str().unwrap(),
        ])
        .env("TAL_TOKEN", "ignored"),
    );
    let mut anonymous = client::connect(&url, None).await.unwrap();
    assert_refused(
        anonymous.get_server_info(pb::GetServerInfoRequest {}).await,
        Code::Unauthenticated,
        &["token"],
    );
    let mut c = client::connect(&url, Some("tok-123")).await.unwrap();
    let id = create(&mut c, 0).await;
    assert!(
        step(&mut c, id, "pickNplaceAonB(book, table2)")
            .await
            .outcome
            .unwrap()
            .ok
    );
    drop((c, anonymous));
    let (ok, logs) = terminate(child);
    assert!(ok, "exit status after SIGTERM; logs:\n{logs}");
    assert!(
        logs.contains("SIGTERM received") && logs.contains("shut down gracefully"),
        "{logs}"
    );
    assert!(
        logs.contains("created instance"),
        "structured logs name what happened:\n{logs}"
    );
    std::fs::remove_file(token_file).unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn new_state_is_refused_over_the_memory_budget_and_allowed_again_below_it() {
    // The binary counts its heap; the budget sits a few MiB above what it starts with.
    let (probe, url) = spawn(&mut tal_server(&["--addr", "127.0.0.1:0"]));
    let mut c = client::connect(&url, None).await.unwrap();
    let info = c
        .get_server_info(pb::GetServerInfoRequest {})
        .await
        .unwrap()
        .into_inner();
    assert!(info.heap_bytes > 0, "the binary counts its heap");
    assert_eq!(
        info.limits.unwrap().max_memory_bytes,
        4096 << 20,
        "the default budget"
    );
    let budget_mib = (info.heap_bytes >> 20) + 8;
    drop(c);
    terminate(probe);
    let budget = budget_mib.to_string();
    let (child, url) = spawn(&mut tal_server(&[
        "--addr",
        "127.0.0.1:0",
        "--max-memory-mib",
        &budget,
    ]));
    let mut c = client::connect(&url, None).await.unwrap();
    let mut ids = Vec::new();
    let refused = loop {
        match c
            .create_instance(pb::CreateInstanceRequest {
                seed: ids.len() as u64,
                omit_observation: true,
            })
            .await
        {
            Ok(r) => ids.push(r.into_inner().instance_id),
            Err(status) => break status,
        }
        assert!(ids.len() < 2000, "8 MiB hold far fewer than 2000 instances");
    };
    assert_eq!(refused.code(), Code::ResourceExhausted, "{refused}");
    assert!(
        refused.message().contains("--max-memory-mib")
            && refused.message().contains(&format!("{budget} MiB budget")),
        "{refused}"
    );
    assert!(ids.len() > 10, "only {} instances fit in 8 MiB", ids.len());
    let snapshot = c
        .create_snapshot(pb::CreateSnapshotRequest {
            instance_id: ids[0],
        })
        .await;
    assert_eq!(snapshot.unwrap_err().code(), Code::ResourceExhausted);
    for &id in &ids[..ids.len() / 2] {
        c.destroy_instance(pb::DestroyInstanceRequest { instance_id: id })
            .await
            .unwrap();
    }
    create(&mut c, 0).await;
    drop(c);
    terminate(child);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn tal_token_from_the_environment_and_json_logs() {
    let (child, url) = spawn(
        tal_server(&["--addr", "127.0.0.1:0", "--log-format", "json"])
            .env("TAL_TOKEN", "env-token"),
    );
    let mut c = client::connect(&url, Some("env-token")).await.unwrap();
    assert!(
        c.get_server_info(pb::GetServerInfoRequest {})
            .await
            .unwrap()
            .into_inner()
            .auth_required
    );
    drop(c);
    let (ok, logs) = terminate(child);
    assert!(ok, "{logs}");
    for line in logs.lines() {
        let value: serde_json::Value =
            serde_json::from_str(line).unwrap_or_else(|e| panic!("not JSON ({e}): {line}"));
        assert!(
            value.get("level").is_some() && value.get("fields").is_some(),
            "{line}"
        );
    }
}

#[test]
fn bad_flags_are_errors_that_name_the_flag() {
    let run = |args: &[&str]| {
        let out = tal_server(args).output().unwrap();
        (
            out.status.code(),
            String::from_utf8_lossy(&out.stderr).to_string(),
        )
    };
    let (code, err) = run(&["--idle-ttl", "5x"]);
    assert_eq!(code, Some(2));
    assert!(err.contains("--idle-ttl") && err.contains("unit"), "{err}");
    let (code, err) = run(&[
        "--addr",
        "127.0.0.1:0",
        "--token-file",
        "/nonexistent/token",
    ]);
    assert_eq!(code, Some(2));
    assert!(err.contains("--token-file /nonexistent/token"), "{err}");
    let (code, err) = run(&["--addr", "not-an-address"]);
    assert_eq!(code, Some(2));
    assert!(err.contains("--addr"), "{err}");
    let (code, err) = run(&["--tls-cert", "cert.pem"]);
    assert_eq!(code, Some(2));
    assert!(err.contains("--tls-key"), "{err}");
    let (code, err) = run(&[
        "--addr",
        "127.0.0.1:0",
        "--tls-cert",
        "/nonexistent/cert.pem",
        "--tls-key",
        "/nonexistent/key.pem",
    ]);
    assert_eq!(code, Some(2));
    assert!(err.contains("--tls-cert /nonexistent/cert.pem"), "{err}");
    let (code, err) = run(&[
        "--addr",
        "127.0.0.1:0",
        "--snapshot-key-file",
        "/nonexistent/snapshot.key",
    ]);
    assert_eq!(code, Some(2));
    assert!(
        err.contains("--snapshot-key-file") && err.contains("/nonexistent/snapshot.key"),
        "{err}"
    );
    let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = taken.local_addr().unwrap().to_string();
    let (code, err) = run(&["--addr", &addr]);
    assert_eq!(code, Some(2));
    assert!(
        err.contains("cannot listen on") && err.contains(&addr),
        "{err}"
    );
}
