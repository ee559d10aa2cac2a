//! Where the APN's top-1 is lost: the APN's validation samples (s_i, s_g, a_i) split by how many
//! actions the goal is away (d) and by how many the current state is from the path's start (i;
//! every path starts at exploration's first state). On Dataset-II the training paths are one to
//! three actions long, so a validation sample can be unlike training in its goal (d > 3), in its
//! current state (i > 2), or both; this tells which costs more. Beside top-1 of the first action,
//! "any ahead" counts the APN's first choice right when it is any action still ahead on the
//! path (a plan may take the path's actions in another order):
//! `cargo run --release -p tal-agent --example apn_top1_by_distance -- RUN DATASET SEED`.

use std::collections::BTreeMap;

use anyhow::{Result, anyhow};
use burn::prelude::*;
use tal_agent::harness::dataset;
use tal_agent::harness::kg::KnowledgeGraph;
use tal_agent::harness::run_dir::RunDir;
use tal_agent::harness::samples::ProposalSample;
use tal_agent::models::apn::Apn;
use tal_agent::models::checkpoint;
use tal_agent::models::parts::PARTS_LEN;
use tal_agent::models::train::{Graphs, Objective};

/// Samples per forward pass.
const BATCH: usize = 256;

#[derive(Default)]
struct Hits {
    samples: usize,
    first: usize,
    ahead: usize,
}

impl Hits {
    fn cell(&self) -> String {
        if self.samples == 0 {
            return "".into();
        }
        let pct = |x: usize| 100.0 * x as f64 / self.samples as f64;
        format!("{:.1} / {:.1}", pct(self.first), pct(self.ahead))
    }
}

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [run, name, seed] = args.as_slice() else {
        anyhow::bail!("usage: apn_top1_by_distance RUN DATASET SEED");
    };
    let run = RunDir::new(run);
    let dir = run.require_models(name, seed.parse()?)?;
    let device = Device::flex();
    let (apn, meta) = checkpoint::load::<Apn>(&dir, &device)?;
    let val = dataset::load(&run, name, "val")?;
    let kg = KnowledgeGraph::open(&run.require_kg()?)?;
    let graphs = Graphs::load(&kg, val.iter().flat_map(|t| t.nodes.iter().copied()))?;
    let objective = Objective::new(&graphs, &meta.inputs, &meta.config);
    // Each sample with its (i, d) and the actions still ahead on its path.
    let mut samples = Vec::new();
    for task in &val {
        let steps = task.action_ids.len();
        for i in 0..steps {
            let sample = ProposalSample {
                current: task.nodes[i],
                goal: *task.nodes.last().ok_or_else(|| anyhow!("an empty path"))?,
                action: task.action_ids[i],
            };
            samples.push((sample, i, steps - i, &task.action_ids[i..]));
        }
    }
    let mut by_cell: BTreeMap<(usize, usize), Hits> = BTreeMap::new();
    for chunk in samples.chunks(BATCH) {
        let batch: Vec<ProposalSample> = chunk.iter().map(|s| s.0).collect();
        let (_, p) = objective.apn(&apn, &batch);
        let p = p
            .into_data()
            .try_to_vec::<f32>()
            .map_err(|e| anyhow!("{e:?}"))?;
        for (k, (sample, i, d, ahead)) in chunk.iter().enumerate() {
            let first = objective.apn_ranked(&p[k * PARTS_LEN..(k + 1) * PARTS_LEN], 1);
            let hits = by_cell.entry((*d, *i)).or_default();
            hits.samples += 1;
            hits.first += (first.first() == Some(&sample.action)) as usize;
            hits.ahead += first.first().is_some_and(|a| ahead.contains(a)) as usize;
        }
    }
    let sum = |keep: &dyn Fn(usize, usize) -> bool| {
        let mut total = Hits::default();
        for (&(d, i), h) in &by_cell {
            if keep(d, i) {
                total.samples += h.samples;
                total.first += h.first;
                total.ahead += h.ahead;
            }
        }
        total
    };
    let max_d = by_cell.keys().map(|k| k.0).max().unwrap_or(0);
    let max_i = by_cell.keys().map(|k| k.1).max().unwrap_or(0);
    println!("APN top-1, the first action / any action ahead (%), {name} val, seed {seed}\n");
    println!("| actions to the goal (d) | samples | top-1 / any ahead |");
    println!("|---|---|---|");
    for d in 1..=max_d {
        let h = sum(&|dd, _| dd == d);
        println!("| {d} | {} | {} |", h.samples, h.cell());
    }
    let all = sum(&|_, _| true);
    println!("| all | {} | {} |\n", all.samples, all.cell());
    println!("| actions from the start (i) | samples | top-1 / any ahead |");
    println!("|---|---|---|");
    for i in 0..=max_i {
        let h = sum(&|_, ii| ii == i);
        println!("| {i} | {} | {} |", h.samples, h.cell());
    }
    println!("\ntop-1 of the first action by d (rows) and i (columns):\n");
    let header: Vec<String> = (0..=max_i).map(|i| i.to_string()).collect();
    println!("| d \\ i | {} |", header.join(" | "));
    println!("|---|{}", "---|".repeat(max_i + 1));
    for d in 1..=max_d {
        let cells: Vec<String> = (0..=max_i)
            .map(|i| match by_cell.get(&(d, i)) {
                Some(h) if h.samples > 0 => {
                    format!("{:.0}", 100.0 * h.first as f64 / h.samples as f64)
                }
                _ => String::new(),
            })
            .collect();
        println!("| {d} | {} |", cells.join(" | "));
    }
    Ok(())
}
