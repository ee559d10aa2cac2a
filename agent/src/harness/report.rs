//! The run's report: Markdown tables shaped like the paper's Tables II and IV (R_S, R_I, R_E
//! per method, and R_S per plan length), our numbers beside the paper's, the ablation table
//! when ablations were evaluated, and a plot of R_S by plan length per method. It reads only
//! the evaluation summaries, so it can be written again at any time.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use anyhow::{Result, anyhow};
use plotters::prelude::*;

use crate::harness::evaluate::load_summary;
use crate::harness::files::{write_atomic, write_atomic_with};
use crate::harness::metrics::{OverSeeds, Summary};
use crate::harness::run_dir::RunDir;

/// The paper's R_S, R_I and R_E of one row of its tables, in percent.
pub type PaperRates = (f64, f64, f64);

/// The paper's R_S, R_I, R_E (Tables II and IV).
pub fn paper_overall(dataset: &str, method: &str) -> Option<PaperRates> {
    match (dataset, method) {
        ("I", "tal") => Some((45.78, 15.72, 38.50)),
        ("I", "bc") => Some((23.56, 58.67, 17.78)),
        ("I", "cql") => Some((10.50, 71.67, 17.83)),
        ("I", "pt") => Some((8.67, 88.00, 3.33)),
        ("II", "tal") => Some((29.96, 27.90, 42.13)),
        ("II", "bc") => Some((6.80, 76.79, 16.41)),
        ("II", "cql") => Some((3.17, 74.57, 22.26)),
        ("II", "pt") => Some((3.06, 86.66, 10.29)),
        _ => None,
    }
}

/// The paper's R_S per plan length (Table III's full TAL row; Table IV), where it gives them.
pub fn paper_by_length(dataset: &str, method: &str) -> Option<BTreeMap<usize, f64>> {
    let (first, values): (usize, &[f64]) = match (dataset, method) {
        ("I", "tal") => (
            1,
            &[
                98.33, 81.67, 71.11, 58.89, 51.11, 31.67, 25.00, 17.78, 11.67, 10.56,
            ],
        ),
        ("II", "tal") => (4, &[59.67, 47.07, 33.87, 28.27, 19.13, 13.20, 8.53]),
        ("II", "bc") => (4, &[19.60, 11.67, 7.27, 4.33, 2.93, 1.27, 0.53]),
        ("II", "cql") => (4, &[7.60, 5.20, 5.20, 1.00, 2.60, 0.40, 0.20]),
        ("II", "pt") => (4, &[6.80, 7.00, 5.60, 4.60, 2.20, 1.40, 0.40]),
        _ => return None,
    };
    Some(
        values
            .iter()
            .enumerate()
            .map(|(k, &v)| (first + k, v))
            .collect(),
    )
}

/// The paper's Dataset-I ablations (Table III): variant, R_S, R_I, R_E.
const PAPER_ABLATIONS: [(&str, f64, f64, f64); 5] = [
    ("tal-no-apn", 32.17, 26.50, 41.33),
    ("tal-no-mcas", 33.00, 22.94, 44.06),
    ("tal-no-early-stop", 37.06, 2.61, 60.33),
    ("tal-no-pca", 36.83, 6.00, 57.17),
    ("tal-no-all", 41.78, 15.00, 43.22),
];

/// Variants of ours with no counterpart in the paper: candidates ranked by the product of the
/// APN's part probabilities (the paper sums them), and plans that go on after a failed action
/// (the paper's end at the first).
const BEYOND_PAPER: [&str; 3] = ["tal-product", "tal-skip-failed", "bc-skip-failed"];

fn seed_list(seeds: &[u64]) -> String {
    seeds
        .iter()
        .map(|x| x.to_string())
        .collect::<Vec<_>>()
        .join(",")
}

fn cell(x: f64) -> String {
    format!("{x:.2}")
}

fn ours(o: &OverSeeds) -> String {
    if o.per_seed.len() > 1 {
        format!("{:.2} ± {:.2}", o.R_S, o.R_S_std)
    } else {
        cell(o.R_S)
    }
}

/// Writes `RUN_DIR/report.md` and `RUN_DIR/report_success_by_length.svg` from the summaries of
/// `datasets`; returns the Markdown.
pub fn write_report(run: &RunDir, datasets: &[&str]) -> Result<String> {
    let mut md = String::new();
    writeln!(md, "# TAL report: {}\n", run.root().display())?;
    writeln!(
        md,
        "R_S success, R_I incorrect (step limit), R_E error (an action failed), in percent of test tasks; ours are the mean over seeds (± the standard deviation of R_S when there are several).\n"
    )?;
    let mut curves: Vec<(String, BTreeMap<usize, f64>)> = Vec::new();
    let mut any = false;
    for &dataset in datasets {
        // The paper's methods that we have, TAL first.
        let summaries: Vec<Summary> = ["tal", "bc", "cql", "pt"]
            .iter()
            .filter_map(|m| load_summary(run, dataset, m).transpose())
            .collect::<Result<_>>()?;
        if summaries.is_empty() {
            continue;
        }
        any = true;
        writeln!(md, "## Dataset-{dataset}\n")?;
        writeln!(
            md,
            "| Method | Seeds | Tasks | R_S (ours) | R_S (paper) | R_I (ours) | R_I (paper) | R_E (ours) | R_E (paper) |"
        )?;
        writeln!(md, "|---|---|---|---|---|---|---|---|---|")?;
        for s in &summaries {
            let p = paper_overall(dataset, &s.method);
            let paper = |f: fn(PaperRates) -> f64| p.map_or("-".to_string(), |p| cell(f(p)));
            writeln!(
                md,
                "| {} | {} | {} | {} | {} | {} | {} | {} | {} |",
                s.method.to_uppercase(),
                seed_list(&s.seeds),
                s.tasks,
                ours(&s.overall),
                paper(|p| p.0),
                cell(s.R_I),
                paper(|p| p.1),
                cell(s.R_E),
                paper(|p| p.2)
            )?;
        }
        let lengths: Vec<usize> = summaries
            .iter()
            .flat_map(|s| s.by_length.keys().copied())
            .collect::<std::collections::BTreeSet<_>>()
            .into_iter()
            .collect();
        writeln!(md, "\nR_S by the length of the dataset's plan:\n")?;
        writeln!(
            md,
            "| Method | {} |",
            lengths
                .iter()
                .map(|l| l.to_string())
                .collect::<Vec<_>>()
                .join(" | ")
        )?;
        writeln!(
            md,
            "|---|{}|",
            lengths.iter().map(|_| "---").collect::<Vec<_>>().join("|")
        )?;
        for s in &summaries {
            let row = |get: &dyn Fn(usize) -> Option<f64>| {
                lengths
                    .iter()
                    .map(|&l| get(l).map_or("-".to_string(), cell))
                    .collect::<Vec<_>>()
                    .join(" | ")
            };
            writeln!(
                md,
                "| {} (ours) | {} |",
                s.method.to_uppercase(),
                row(&|l| s.by_length.get(&l).map(|o| o.R_S))
            )?;
            if let Some(p) = paper_by_length(dataset, &s.method) {
                writeln!(
                    md,
                    "| {} (paper) | {} |",
                    s.method.to_uppercase(),
                    row(&|l| p.get(&l).copied())
                )?;
            }
            curves.push((
                format!("{} Dataset-{dataset}", s.method.to_uppercase()),
                s.by_length.iter().map(|(&l, o)| (l, o.R_S)).collect(),
            ));
        }
        writeln!(
            md,
            "\nWhy unsolved tasks failed: their plans that ended with a failed action, by reason (all seeds):\n"
        )?;
        writeln!(md, "| Method | Failed plans | Reasons, most common first |")?;
        writeln!(md, "|---|---|---|")?;
        for s in &summaries {
            let mut reasons: Vec<(&String, &usize)> = s.failure_reasons.iter().collect();
            reasons.sort_by(|a, b| b.1.cmp(a.1).then(a.0.cmp(b.0)));
            let total: usize = reasons.iter().map(|r| *r.1).sum();
            let listed: Vec<String> = reasons
                .iter()
                .take(6)
                .map(|(r, n)| format!("{r} {n}"))
                .collect();
            writeln!(
                md,
                "| {} | {total} | {} |",
                s.method.to_uppercase(),
                if listed.is_empty() {
                    "-".to_string()
                } else {
                    listed.join(", ")
                }
            )?;
        }
        let variants = PAPER_ABLATIONS
            .iter()
            .map(|&(v, s, i, e)| (v, (dataset == "I").then_some((s, i, e))))
            .chain(BEYOND_PAPER.iter().map(|&v| (v, None)));
        let ablations: Vec<(Summary, Option<PaperRates>)> = variants
            .filter_map(|(v, paper)| {
                load_summary(run, dataset, v)
                    .transpose()
                    .map(|r| r.map(|x| (x, paper)))
            })
            .collect::<Result<_>>()?;
        if !ablations.is_empty() {
            writeln!(
                md,
                "\nAblations and other variants (no retraining; `product` ranks candidates by the product of the APN's part probabilities, `skip-failed` plans go on after a failed action):\n"
            )?;
            writeln!(
                md,
                "| Variant | Seeds | R_S (ours) | R_S (paper) | R_I (ours) | R_E (ours) |"
            )?;
            writeln!(md, "|---|---|---|---|---|---|")?;
            for (s, p) in &ablations {
                let set = s
                    .best_set
                    .as_ref()
                    .map_or(String::new(), |b| format!(" (best set {b})"));
                writeln!(
                    md,
                    "| {}{set} | {} | {} | {} | {} | {} |",
                    s.method,
                    seed_list(&s.seeds),
                    ours(&s.overall),
                    p.map_or("-".into(), |p| cell(p.0)),
                    cell(s.R_I),
                    cell(s.R_E)
                )?;
            }
        }
        writeln!(md)?;
    }
    anyhow::ensure!(
        any,
        "{}: no evaluation summaries; run `tal-agent eval` first",
        run.root().display()
    );
    let plot = run.report_plot();
    success_plot(&plot, &curves)?;
    writeln!(md, "![R_S by plan length](report_success_by_length.svg)")?;
    write_atomic(&run.report(), md.as_bytes())?;
    Ok(md)
}

/// R_S against plan length, one line per method and dataset.
fn success_plot(path: &Path, curves: &[(String, BTreeMap<usize, f64>)]) -> Result<()> {
    let longest = curves
        .iter()
        .flat_map(|c| c.1.keys().copied())
        .max()
        .unwrap_or(1)
        .max(1);
    write_atomic_with(path, |tmp| {
        let root = SVGBackend::new(tmp, (760, 420)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
        let mut chart = ChartBuilder::on(&root)
            .caption("Success rate by plan length", ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(30)
            .y_label_area_size(50)
            .build_cartesian_2d(0.5f64..longest as f64 + 0.5, 0f64..100f64)
            .map_err(|e| anyhow!("{e}"))?;
        chart
            .configure_mesh()
            .x_desc("actions in the dataset's plan")
            .y_desc("R_S (%)")
            .draw()
            .map_err(|e| anyhow!("{e}"))?;
        for (k, (name, points)) in curves.iter().enumerate() {
            let color = Palette99::pick(k).to_rgba();
            let series: Vec<(f64, f64)> = points.iter().map(|(&l, &r)| (l as f64, r)).collect();
            chart
                .draw_series(LineSeries::new(series.clone(), color.stroke_width(2)))
                .map_err(|e| anyhow!("{e}"))?
                .label(name.clone())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2))
                });
            chart
                .draw_series(series.iter().map(|&p| Circle::new(p, 3, color.filled())))
                .map_err(|e| anyhow!("{e}"))?;
        }
        chart
            .configure_series_labels()
            .border_style(BLACK)
            .background_style(WHITE.mix(0.8))
            .draw()
            .map_err(|e| anyhow!("{e}"))?;
        root.present().map_err(|e| anyhow!("{e}"))?;
        Ok(())
    })
}
