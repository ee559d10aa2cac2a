//! `tal-server bench`: what the service costs on top of the scene, measured in one run against
//! in-process baselines on the same machine.
//!
//! - Unary latency: the same two cheap, always-successful steps (`moveTo` back and forth)
//!   through a Step RPC over loopback and through `Scene::step` + `observe` in-process.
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
use tal_server::service::{RunningServer, ServerConfig};

/// Flags of `tal-server bench`.
#[derive(Args)]
pub struct BenchArgs {
    /// Unary steps timed per path (after 100 warm-up steps).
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

fn ping_pong(i: usize) -> &'static str {
    if i % 2 == 0 { "moveTo(table)" } else { "moveTo(couch)" }
}

fn text_step(instance_id: u64, text: &str) -> pb::StepRequest {
    pb::StepRequest {
        instance_id,
        action: Some(pb::ActionRef { action: Some(pb::action_ref::Action::Text(text.to_string())) }),
        omit_observation: false,
    }
}

/// The seeded random action sequence of one batch instance.
fn random_actions(space: &ActionSpace, seed: u64, rounds: usize) -> Vec<u32> {
    let mut rng = SceneRng::new(seed ^ 0xBE7C);
    (0..rounds).map(|_| space.executable()[rng.below(space.executable().len())]).collect()
}

pub fn run(args: BenchArgs) -> Result<()> {
    ensure!(args.unary_steps > 0 && args.rounds > 0 && args.instances > 0 && args.repeats > 0, "every count must be at least 1");
    let runtime = tokio::runtime::Runtime::new().context("starting the runtime")?;
    runtime.block_on(async {
        let server = RunningServer::start(ServerConfig::local()).await?;
        let mut c = client::connect(&server.url(), None).await?;
        let threads = server.core().server_info().limits.map_or(0, |l| l.physics_threads);

        // Unary latency, in-process then over loopback.
        let mut scene = Scene::new(0);
        let actions: Vec<Action> = (0..2).map(|i| Action::parse(ping_pong(i)).unwrap()).collect();
        let mut inproc = Vec::with_capacity(args.unary_steps);
        for i in 0..args.unary_steps + 100 {
            let t = Instant::now();
            let outcome = scene.step(&actions[i % 2]);
            std::hint::black_box(scene.observe());
            ensure!(outcome.result.is_ok(), "the latency workload must succeed: {:?}", outcome.result);
            if i >= 100 {
                inproc.push(micros(t.elapsed()));
            }
        }
        let id = c.create_instance(pb::CreateInstanceRequest { seed: 0, omit_observation: true }).await?.into_inner().instance_id;
        let mut rpc = Vec::with_capacity(args.unary_steps);
        for i in 0..args.unary_steps + 100 {
            let t = Instant::now();
            let r = c.step(text_step(id, ping_pong(i))).await?.into_inner();
            if i >= 100 {
                rpc.push(micros(t.elapsed()));
            }
            ensure!(r.outcome.is_some_and(|o| o.ok) && r.observation.is_some(), "the latency workload must succeed");
        }
        let (in_p50, in_p99) = latency(inproc);
        let (rpc_p50, rpc_p99) = latency(rpc);

        // Batch throughput: one core in-process against BatchStep over loopback.
        let space = ActionSpace::new();
        let plans: Vec<Vec<u32>> = (0..args.instances).map(|i| random_actions(&space, i as u64, args.rounds)).collect();
        let steps = (args.instances * args.rounds) as f64;
        let (mut serial_rates, mut batch_rates, mut ratios) = (Vec::new(), Vec::new(), Vec::new());
        for _ in 0..args.repeats {
            let mut scenes: Vec<Scene> = (0..args.instances).map(|i| Scene::new(i as u64)).collect();
            let t = Instant::now();
            for round in 0..args.rounds {
                for (scene, plan) in scenes.iter_mut().zip(&plans) {
                    scene.step(&space.get(plan[round]).unwrap());
                    std::hint::black_box(scene.observe());
                }
            }
            let serial = steps / t.elapsed().as_secs_f64();

            let mut ids = Vec::new();
            for i in 0..args.instances {
                ids.push(c.create_instance(pb::CreateInstanceRequest { seed: i as u64, omit_observation: true }).await?.into_inner().instance_id);
            }
            let t = Instant::now();
            for round in 0..args.rounds {
                let batch = pb::BatchStepRequest {
                    steps: ids
                        .iter()
                        .zip(&plans)
                        .map(|(&instance_id, plan)| pb::StepRequest {
                            instance_id,
                            action: Some(pb::ActionRef { action: Some(pb::action_ref::Action::Id(plan[round])) }),
                            omit_observation: false,
                        })
                        .collect(),
                };
                let results = c.batch_step(batch).await?.into_inner().results;
                ensure!(results.len() == ids.len(), "one result per item");
            }
            let batched = steps / t.elapsed().as_secs_f64();
            for instance_id in ids {
                c.destroy_instance(pb::DestroyInstanceRequest { instance_id }).await?;
            }
            serial_rates.push(serial);
            batch_rates.push(batched);
            ratios.push(batched / serial);
        }
        server.shutdown().await;

        let (serial, batched, ratio) = (median(serial_rates), median(batch_rates), median(ratios));
        if args.json {
            let report = serde_json::json!({
                "unary_steps": args.unary_steps,
                "inprocess_step_p50_us": in_p50, "inprocess_step_p99_us": in_p99,
                "rpc_step_p50_us": rpc_p50, "rpc_step_p99_us": rpc_p99,
                "rpc_overhead_p50_us": rpc_p50 - in_p50,
                "batch_instances": args.instances, "batch_rounds": args.rounds, "physics_threads": threads,
                "inprocess_one_core_steps_per_sec": serial, "batch_rpc_steps_per_sec": batched,
                "batch_speedup": ratio,
            });
            println!("{report}");
        } else {
            println!("unary step (moveTo back and forth, with observation), {} steps:", args.unary_steps);
            println!("  in-process      p50 {in_p50:8.1} µs   p99 {in_p99:8.1} µs");
            println!("  gRPC loopback   p50 {rpc_p50:8.1} µs   p99 {rpc_p99:8.1} µs");
            println!("  overhead        p50 {:8.1} µs   (target ≤ 150)", rpc_p50 - in_p50);
            println!(
                "batch step ({} instances × {} rounds of random executable actions, median of {}):",
                args.instances, args.rounds, args.repeats
            );
            println!("  in-process, one core        {serial:8.0} steps/s");
            println!("  BatchStep over gRPC ({threads} thr) {batched:8.0} steps/s");
            println!("  speedup                     {ratio:8.2}×   (target ≥ 1.6)");
        }
        Ok(())
    })
}
