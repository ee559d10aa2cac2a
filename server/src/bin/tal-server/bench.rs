//! `tal-server bench`: what the service costs on top of the scene, measured in one run against
//! in-process baselines on the same machine.
//!
//! - Unary latency: the same two cheap, always-successful steps (`moveTo` back and forth)
//!   through a Step RPC over loopback, through the service's step in-process (no gRPC), and
//!   through `Scene::step` + `observe` directly; a no-op RPC shows the transport's floor.
//! - Batch throughput: 64 instances (seeds 0..63) each take the same seeded random executable
//!   actions, once through BatchStep (64 steps per call, in parallel on the server) and once
//!   one after another on one core in-process. Determinism makes both do identical work.

use std::time::{Duration, Instant};

use anyhow::{Context, Result, ensure};
use clap::Args;
use tal_proto::client;
use tal_proto::v1 as pb;
use tal_server::scene::rng::SceneRng;
use tal_server::scene::{Action, ActionSpace, Scene};
use tal_server::service::{HouseCore, RunningServer, ServerConfig};

/// Flags of `tal-server bench`.
#[derive(Args)]
pub struct BenchArgs {
    /// Unary steps timed per path (in 5 rounds, each after 100 warm-up steps).
    #[arg(long, default_value_t = 2000)]
    unary_steps: usize,
    /// Batch rounds (each steps every instance once).
    #[arg(long, default_value_t = 20)]
    rounds: usize,
    /// Instances in the batch.
    #[arg(long, default_value_t = 64)]
    instances: usize,
    /// Repeat the batch comparison this many times and report the median ratio.
    #[arg(long, default_value_t = 3)]
    repeats: usize,
    /// Benchmark this server instead of starting one (`http://host:port`).
    #[arg(long)]
    server: Option<String>,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    json: bool,
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

fn median(mut xs: Vec<f64>) -> f64 {
    xs.sort_by(f64::total_cmp);
    percentile(&xs, 0.5)
}

fn micros(d: Duration) -> f64 {
    d.as_secs_f64() * 1e6
}

/// p50 and p99 of per-call times, µs.
fn latency(mut samples: Vec<f64>) -> (f64, f64) {
    samples.sort_by(f64::total_cmp);
    (percentile(&samples, 0.5), percentile(&samples, 0.99))
}

/// Calls timed before the measured ones, to warm caches and connections.
const WARM_UP: usize = 100;

/// The unary paths take turns this many times.
const UNARY_ROUNDS: usize = 5;

/// Keeps the time since `start` of call `i` unless it was a warm-up call.
fn record(times: &mut Vec<f64>, i: usize, start: Instant) {
    if i >= WARM_UP {
        times.push(micros(start.elapsed()));
    }
}

fn ping_pong(i: usize) -> &'static str {
    if i.is_multiple_of(2) {
        "moveTo(table)"
    } else {
        "moveTo(couch)"
    }
}

fn text_step(instance_id: u64, text: &str) -> pb::StepRequest {
    pb::StepRequest {
        instance_id,
        action: Some(pb::ActionRef {
            action: Some(pb::action_ref::Action::Text(text.to_string())),
        }),
        omit_observation: false,
    }
}

/// The batch of one round: each instance's action of that round, by id.
fn batch_request(ids: &[u64], plans: &[Vec<u32>], round: usize) -> pb::BatchStepRequest {
    let step = |(&instance_id, plan): (&u64, &Vec<u32>)| pb::StepRequest {
        instance_id,
        action: Some(pb::ActionRef {
            action: Some(pb::action_ref::Action::Id(plan[round])),
        }),
        omit_observation: false,
    };
    pb::BatchStepRequest {
        steps: ids.iter().zip(plans).map(step).collect(),
    }
}

/// The seeded random action sequence of one batch instance.
fn random_actions(space: &ActionSpace, seed: u64, rounds: usize) -> Vec<u32> {
    let mut rng = SceneRng::new(seed ^ 0xBE7C);
    (0..rounds)
        .map(|_| space.executable()[rng.below(space.executable().len())])
        .collect()
}

pub fn run(args: BenchArgs) -> Result<()> {
    ensure!(
        args.unary_steps > 0 && args.rounds > 0 && args.instances > 0 && args.repeats > 0,
        "every count must be at least 1"
    );
    // The server runs on its own multi-threaded runtime, as in the binary; the client on a
    // single-threaded one in this thread, as a typical client would.
    let server_runtime = tokio::runtime::Runtime::new().context("starting the server's runtime")?;
    let server = match &args.server {
        Some(_) => None,
        None => Some(server_runtime.block_on(RunningServer::start(ServerConfig::local()))?),
    };
    let url = args
        .server
        .clone()
        .unwrap_or_else(|| server.as_ref().map(RunningServer::url).unwrap_or_default());
    let client_runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .context("starting the client's runtime")?;
    let result = client_runtime.block_on(measure(&args, &url));
    if let Some(server) = server {
        server_runtime.block_on(server.shutdown());
    }
    result
}

async fn measure(args: &BenchArgs, url: &str) -> Result<()> {
    {
        let mut c = client::connect(url, None).await?;
        let threads = c
            .get_server_info(pb::GetServerInfoRequest {})
            .await?
            .into_inner()
            .limits
            .map_or(0, |l| l.physics_threads);

        // Unary latency of the same steps by three paths: the scene called directly, the
        // service's own step in-process (same physics threads, same messages, no gRPC), and a
        // Step RPC; plus a no-op RPC as the transport's floor. The paths take turns in rounds,
        // so that drift on a shared machine hits them alike.
        let mut scene = Scene::new(0);
        let actions: Vec<Action> = (0..2)
            .map(|i| Action::parse(ping_pong(i)).unwrap())
            .collect();
        let core = HouseCore::new(&ServerConfig::local())?;
        let local_id = core
            .create_instance(pb::CreateInstanceRequest {
                seed: 0,
                omit_observation: true,
            })
            .await?
            .instance_id;
        let id = c
            .create_instance(pb::CreateInstanceRequest {
                seed: 0,
                omit_observation: true,
            })
            .await?
            .into_inner()
            .instance_id;
        let [mut direct, mut in_process, mut rpc, mut noop] = [(); 4].map(|_| Vec::new());
        let per_round = args.unary_steps.div_ceil(UNARY_ROUNDS);
        for _ in 0..UNARY_ROUNDS {
            for i in 0..per_round + WARM_UP {
                let t = Instant::now();
                let outcome = scene.step(&actions[i % 2]);
                std::hint::black_box(scene.observe());
                record(&mut direct, i, t);
                ensure!(
                    outcome.result.is_ok(),
                    "the latency workload must succeed: {:?}",
                    outcome.result
                );
            }
            for i in 0..per_round + WARM_UP {
                let t = Instant::now();
                let r = core.step(text_step(local_id, ping_pong(i))).await?;
                record(&mut in_process, i, t);
                ensure!(
                    r.outcome.is_some_and(|o| o.ok) && r.observation.is_some(),
                    "the latency workload must succeed"
                );
            }
            for i in 0..per_round + WARM_UP {
                let t = Instant::now();
                let r = c.step(text_step(id, ping_pong(i))).await?.into_inner();
                record(&mut rpc, i, t);
                ensure!(
                    r.outcome.is_some_and(|o| o.ok) && r.observation.is_some(),
                    "the latency workload must succeed"
                );
            }
            for i in 0..per_round + WARM_UP {
                let t = Instant::now();
                c.clear_goal(pb::ClearGoalRequest { instance_id: id })
                    .await?;
                record(&mut noop, i, t);
            }
        }
        let [direct, in_process, rpc, noop] = [direct, in_process, rpc, noop].map(latency);

        // Batch throughput: one core in-process against BatchStep over loopback.
        let space = ActionSpace::new();
        let plans: Vec<Vec<u32>> = (0..args.instances)
            .map(|i| random_actions(&space, i as u64, args.rounds))
            .collect();
        let steps = (args.instances * args.rounds) as f64;
        let (mut serial_rates, mut core_rates, mut batch_rates, mut ratios) =
            (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for _ in 0..args.repeats {
            let mut scenes: Vec<Scene> =
                (0..args.instances).map(|i| Scene::new(i as u64)).collect();
            let t = Instant::now();
            for round in 0..args.rounds {
                for (scene, plan) in scenes.iter_mut().zip(&plans) {
                    scene.step(&space.get(plan[round]).unwrap());
                    std::hint::black_box(scene.observe());
                }
            }
            let serial = steps / t.elapsed().as_secs_f64();

            let mut local_ids = Vec::new();
            for i in 0..args.instances {
                local_ids.push(
                    core.create_instance(pb::CreateInstanceRequest {
                        seed: i as u64,
                        omit_observation: true,
                    })
                    .await?
                    .instance_id,
                );
            }
            let t = Instant::now();
            for round in 0..args.rounds {
                let results = core
                    .batch_step(batch_request(&local_ids, &plans, round))
                    .await?
                    .results;
                ensure!(results.len() == local_ids.len(), "one result per item");
            }
            let core_batched = steps / t.elapsed().as_secs_f64();
            for instance_id in local_ids {
                core.destroy_instance(pb::DestroyInstanceRequest { instance_id })
                    .await?;
            }

            let mut ids = Vec::new();
            for i in 0..args.instances {
                ids.push(
                    c.create_instance(pb::CreateInstanceRequest {
                        seed: i as u64,
                        omit_observation: true,
                    })
                    .await?
                    .into_inner()
                    .instance_id,
                );
            }
            let t = Instant::now();
            for round in 0..args.rounds {
                let results = c
                    .batch_step(batch_request(&ids, &plans, round))
                    .await?
                    .into_inner()
                    .results;
                ensure!(results.len() == ids.len(), "one result per item");
            }
            let batched = steps / t.elapsed().as_secs_f64();
            core_rates.push(core_batched);
            for instance_id in ids {
                c.destroy_instance(pb::DestroyInstanceRequest { instance_id })
                    .await?;
            }
            serial_rates.push(serial);
            batch_rates.push(batched);
            ratios.push(batched / serial);
        }

        let (serial, core_batched, batched, ratio) = (
            median(serial_rates),
            median(core_rates),
            median(batch_rates),
            median(ratios),
        );
        let overhead = rpc.0 - in_process.0;
        if args.json {
            let report = serde_json::json!({
                "unary_steps": args.unary_steps,
                "scene_step_p50_us": direct.0, "scene_step_p99_us": direct.1,
                "inprocess_step_p50_us": in_process.0, "inprocess_step_p99_us": in_process.1,
                "rpc_step_p50_us": rpc.0, "rpc_step_p99_us": rpc.1,
                "rpc_noop_p50_us": noop.0, "rpc_noop_p99_us": noop.1,
                "rpc_overhead_p50_us": overhead,
                "batch_instances": args.instances, "batch_rounds": args.rounds, "physics_threads": threads,
                "inprocess_one_core_steps_per_sec": serial, "inprocess_batch_steps_per_sec": core_batched, "batch_rpc_steps_per_sec": batched,
                "batch_speedup": ratio,
            });
            println!("{report}");
        } else {
            println!(
                "unary step (moveTo back and forth, with observation), {} steps, µs:",
                args.unary_steps
            );
            println!("                                       p50      p99");
            println!(
                "  Scene::step + observe, direct   {:8.1} {:8.1}",
                direct.0, direct.1
            );
            println!(
                "  service step in-process         {:8.1} {:8.1}",
                in_process.0, in_process.1
            );
            println!(
                "  Step RPC over loopback          {:8.1} {:8.1}",
                rpc.0, rpc.1
            );
            println!(
                "  no-op RPC (ClearGoal)           {:8.1} {:8.1}",
                noop.0, noop.1
            );
            println!("  gRPC overhead (RPC - in-process) p50 {overhead:.1} µs (target ≤ 150)");
            println!(
                "batch step ({} instances × {} rounds of random executable actions, median of {}):",
                args.instances, args.rounds, args.repeats
            );
            println!("  in-process, one core            {serial:8.0} steps/s");
            println!("  service batch in-process        {core_batched:8.0} steps/s");
            println!("  BatchStep over gRPC, {threads} threads {batched:8.0} steps/s");
            println!("  speedup                         {ratio:8.2}×  (target ≥ 1.6)");
        }
        Ok(())
    }
}
