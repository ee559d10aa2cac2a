//! Where CAG's recall is lost: CAG recall@k of a dataset's validation samples (s_i, s_g, a_i)
//! split by how many actions the goal is away, beside a looser recall that counts a hit when
//! *any* action still ahead on the sample's path (a_i, ..., a_last) is among the top k (a plan
//! may take the path's actions in another order):
//! `cargo run --release -p tal-agent --example cag_recall_by_distance -- RUN DATASET SEED`.
//! The ranking is planning's (`Cag::new` with the default reading of the saved bank).

use anyhow::{Result, anyhow};
use burn::prelude::*;
use tal_agent::harness::dataset;
use tal_agent::harness::kg::KnowledgeGraph;
use tal_agent::harness::run_dir::RunDir;
use tal_agent::methods::tal::bank::Bank;
use tal_agent::methods::tal::cag::{BankReading, Cag};
use tal_agent::models::afe::AfeModel;
use tal_agent::models::checkpoint;
use tal_agent::models::train::Graphs;

const AT: [usize; 3] = [1, 10, 30];

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [run, name, seed] = args.as_slice() else {
        anyhow::bail!("usage: cag_recall_by_distance RUN DATASET SEED");
    };
    let run = RunDir::new(run);
    let dir = run.require_models(name, seed.parse()?)?;
    let device = Device::flex();
    let (afe, meta) = checkpoint::load::<AfeModel>(&dir, &device)?;
    let cag = Cag::new(&Bank::load(&dir)?, BankReading::default(), true)?;
    let val = dataset::load(&run, name, "val")?;
    let kg = KnowledgeGraph::open(&run.require_kg()?)?;
    let graphs = Graphs::load(&kg, val.iter().flat_map(|t| t.nodes.iter().copied()))?;
    // (distance) -> [samples, first-action hits per k, any-ahead hits per k]
    let mut rows: std::collections::BTreeMap<usize, (usize, [usize; 3], [usize; 3])> =
        Default::default();
    for task in &val {
        let last = *task.nodes.last().ok_or_else(|| anyhow!("an empty path"))?;
        let steps = task.action_ids.len();
        let from = graphs.batch(task.nodes[..steps].iter().copied(), &meta.inputs, &device);
        let to = graphs.batch(std::iter::repeat_n(last, steps), &meta.inputs, &device);
        let f_t = afe
            .afe
            .forward(&from, &to)
            .into_data()
            .try_to_vec::<f32>()
            .map_err(|e| anyhow!("{e:?}"))?;
        for (i, top) in cag.candidates_many(&f_t, 30).iter().enumerate() {
            let ahead = &task.action_ids[i..];
            let row = rows.entry(steps - i).or_default();
            row.0 += 1;
            for (k, &at) in AT.iter().enumerate() {
                let top = &top[..at.min(top.len())];
                row.1[k] += top.contains(&task.action_ids[i]) as usize;
                row.2[k] += top.iter().any(|a| ahead.contains(a)) as usize;
            }
        }
    }
    println!(
        "| actions to the goal | samples | recall@1 / @10 / @30, the first action | the same, any action ahead |"
    );
    println!("|---|---|---|---|");
    let pct = |h: [usize; 3], n: usize| {
        h.map(|x| format!("{:.1}", 100.0 * x as f64 / n.max(1) as f64))
            .join(" / ")
    };
    let mut total = (0, [0; 3], [0; 3]);
    for (d, (n, first, any)) in &rows {
        println!("| {d} | {n} | {} | {} |", pct(*first, *n), pct(*any, *n));
        total.0 += n;
        for k in 0..3 {
            total.1[k] += first[k];
            total.2[k] += any[k];
        }
    }
    println!(
        "| all | {} | {} | {} |",
        total.0,
        pct(total.1, total.0),
        pct(total.2, total.0)
    );
    Ok(())
}
