//! How many principal components CAG should keep: CAG recall@1/5/10/30 on a dataset's
//! validation samples for each count, under both readings of the action-feature bank (every
//! training edge, an action weighing as its best edge; and the paper's one mean per action):
//! `cargo run --release -p tal-agent --example cag_components_scan -- RUN DATASET SEED [N ...]`
//! (default counts 250 500 800 1000 1200 1500, and "all", no PCA). Each row is the measurement
//! `tal-agent validate` makes, with another count: the bank is derived from the saved AFE as
//! `validate` derives it, and the recall is `validate`'s own function. The README's scan of
//! the bank's components comes from it.

use anyhow::{Result, bail};
use burn::prelude::*;
use tal_agent::harness::dataset;
use tal_agent::harness::kg::KnowledgeGraph;
use tal_agent::harness::run_dir::RunDir;
use tal_agent::methods::tal::cag::Cag;
use tal_agent::models::afe::AfeModel;
use tal_agent::models::checkpoint;
use tal_agent::models::train::Samples;
use tal_agent::models::validate::{RECALL_AT, cag_recall, training_bank};

const DEFAULT_COUNTS: [usize; 6] = [250, 500, 800, 1000, 1200, 1500];

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [run, name, seed, counts @ ..] = args.as_slice() else {
        bail!("usage: cag_components_scan RUN DATASET SEED [COMPONENTS ...]");
    };
    let mut counts: Vec<Option<usize>> = if counts.is_empty() {
        DEFAULT_COUNTS.iter().copied().map(Some).collect()
    } else {
        counts
            .iter()
            .map(|c| c.parse().map(Some))
            .collect::<Result<_, _>>()?
    };
    counts.push(None);
    let run = RunDir::new(run);
    let dir = run.require_models(name, seed.parse()?)?;
    let (afe, meta) = checkpoint::load::<AfeModel>(&dir, &Device::flex())?;
    let kg = KnowledgeGraph::open(&run.require_kg()?)?;
    let samples = Samples::new(
        &kg,
        dataset::load(&run, name, "train")?,
        &dataset::load(&run, name, "val")?,
    )?;
    let edges = training_bank(&afe.afe, &samples, &meta.inputs, &meta.config);
    let means = edges.means();
    println!(
        "{} validation samples; the bank: {} edges of {} actions, {} numbers per feature",
        samples.proposals.1.len(),
        edges.actions.len(),
        means.actions.len(),
        edges.dim
    );
    println!("| bank, reading | components | recall@1 / @5 / @10 / @30 |");
    println!("|---|---|---|");
    for (reading, bank) in [
        ("every edge, an action's best edge", &edges),
        ("one mean per action (the paper's)", &means),
    ] {
        let cags = Cag::with_each_count(bank, &counts)?;
        let recall = cag_recall(
            &afe.afe,
            &cags,
            &samples,
            &meta.inputs,
            &samples.proposals.1,
            &RECALL_AT,
            &meta.config,
        )?;
        for (count, recall) in counts.iter().zip(recall) {
            let count = count.map_or("all (no PCA)".to_string(), |c| c.to_string());
            let recall: Vec<String> = recall.iter().map(|r| format!("{:.1}", 100.0 * r)).collect();
            println!("| {reading} | {count} | {} % |", recall.join(" / "));
        }
    }
    Ok(())
}
