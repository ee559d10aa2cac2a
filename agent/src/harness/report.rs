//! The run's report: Markdown tables shaped like the paper's Tables II and IV (R_S, R_I, R_E
//! per method, and R_S per plan length), our numbers beside the paper's, the ablation tables in
//! the layout of its Tables III and V when ablations were evaluated, and a plot of R_S by plan length per method. It reads only
//! the evaluation summaries, so it can be written again at any time.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use anyhow::{Result, anyhow};
use plotters::prelude::*;

use crate::harness::evaluate::{load_lines, load_summary, solved};
use crate::harness::files::{write_atomic, write_atomic_with};
use crate::harness::journal;
use crate::harness::metrics::{OverSeeds, Summary, paired_loss};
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
        ("I", "tdmpc2") => Some((2.33, 0.00, 97.67)),
        ("I", "tdmpc2-nompc") => Some((9.33, 66.50, 24.17)),
        ("II", "tdmpc2") => Some((0.60, 0.00, 99.40)),
        ("II", "tdmpc2-nompc") => Some((3.86, 85.14, 11.00)),
        ("I", "metadt") => Some((5.33, 0.00, 94.67)),
        ("II", "metadt") => Some((4.71, 3.57, 91.71)),
        _ => None,
    }
}

/// The paper's R_S per plan length (Table III's full TAL row; Table IV), where it gives them.
pub fn paper_by_length(dataset: &str, method: &str) -> Option<BTreeMap<usize, f64>> {
    if method == "tal" {
        return PAPER_ABLATIONS[PAPER_ABLATIONS.len() - 1]
            .on(dataset)
            .map(|(_, by_length)| by_length);
    }
    let (first, values): (usize, &[f64]) = match (dataset, method) {
        ("II", "bc") => (4, &[19.60, 11.67, 7.27, 4.33, 2.93, 1.27, 0.53]),
        ("II", "cql") => (4, &[7.60, 5.20, 5.20, 1.00, 2.60, 0.40, 0.20]),
        ("II", "pt") => (4, &[6.80, 7.00, 5.60, 4.60, 2.20, 1.40, 0.40]),
        ("II", "tdmpc2") => (4, &[1.20, 0.80, 1.20, 0.40, 0.60, 0.00, 0.00]),
        ("II", "tdmpc2-nompc") => (4, &[10.60, 7.20, 4.60, 2.00, 1.80, 0.80, 0.00]),
        ("II", "metadt") => (4, &[11.80, 7.40, 6.00, 3.00, 3.00, 1.60, 0.20]),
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

/// One row of the paper's ablation tables (Table III for Dataset-I, V for Dataset-II).
pub struct PaperAblation {
    /// Our variant's name (what `eval` writes for these switches).
    pub variant: &'static str,
    /// Which of the seven components the row keeps, in the tables' column order: AFE (with
    /// its additivity and cosine losses), GNN, APN, MCAS, early stop, PCA, the all-actions plan.
    pub keeps: [bool; 7],
    /// R_S, R_I, R_E on Dataset-I, then on Dataset-II.
    pub rates: [PaperRates; 2],
    /// R_S per plan length: Dataset-I's lengths 1–10, Dataset-II's 4–10.
    pub by_length: ([f64; 10], [f64; 7]),
}

/// The tables' seven columns, in order.
pub const ABLATION_COLUMNS: [&str; 7] = ["AFE", "GNN", "APN", "MCAS", "ES", "PCA", "A_all"];

/// The paper's ablation rows, in its order; the full TAL row is last.
pub const PAPER_ABLATIONS: [PaperAblation; 8] = [
    PaperAblation {
        variant: "tal-cls-only",
        keeps: [false, true, true, true, true, true, true],
        rates: [(40.17, 15.67, 44.17), (23.51, 26.72, 49.76)],
        by_length: (
            [
                93.33, 81.67, 68.33, 46.67, 33.33, 28.33, 20.00, 20.00, 3.33, 6.67,
            ],
            [49.07, 37.07, 27.80, 21.47, 13.07, 9.73, 6.40],
        ),
    },
    PaperAblation {
        variant: "tal-mlp",
        keeps: [true, false, true, true, true, true, true],
        rates: [(39.50, 11.50, 49.00), (28.73, 27.73, 43.53)],
        by_length: (
            [
                91.11, 75.56, 66.67, 50.56, 33.89, 37.22, 15.56, 14.44, 4.44, 5.56,
            ],
            [56.33, 43.60, 31.80, 27.60, 18.87, 13.93, 9.00],
        ),
    },
    PaperAblation {
        variant: "tal-no-apn",
        keeps: [true, true, false, true, true, true, true],
        rates: [(32.17, 26.50, 41.33), (12.83, 20.20, 66.97)],
        by_length: (
            [
                78.89, 65.00, 57.78, 38.89, 29.44, 22.22, 13.89, 6.67, 1.67, 7.22,
            ],
            [29.73, 19.67, 14.07, 11.07, 7.60, 4.40, 3.27],
        ),
    },
    PaperAblation {
        variant: "tal-no-mcas",
        keeps: [true, true, true, false, true, true, true],
        rates: [(33.00, 22.94, 44.06), (17.61, 37.01, 45.38)],
        by_length: (
            [
                93.33, 72.22, 56.67, 38.33, 31.67, 15.56, 10.00, 7.22, 0.56, 4.44,
            ],
            [42.00, 28.73, 19.27, 14.73, 9.67, 5.27, 3.60],
        ),
    },
    PaperAblation {
        variant: "tal-no-early-stop",
        keeps: [true, true, true, true, false, true, true],
        rates: [(37.06, 2.61, 60.33), (26.80, 10.87, 62.33)],
        by_length: (
            [
                93.33, 79.44, 58.89, 47.78, 36.67, 19.44, 17.22, 10.00, 1.11, 6.67,
            ],
            [56.73, 40.67, 30.00, 23.87, 16.87, 11.73, 7.73],
        ),
    },
    PaperAblation {
        variant: "tal-no-pca",
        keeps: [true, true, true, true, true, false, true],
        rates: [(36.83, 6.00, 57.17), (22.07, 18.35, 59.58)],
        by_length: (
            [
                98.33, 79.44, 63.89, 38.89, 31.67, 19.44, 11.67, 9.44, 5.00, 10.56,
            ],
            [48.73, 34.40, 25.27, 19.00, 12.53, 8.60, 5.93],
        ),
    },
    PaperAblation {
        variant: "tal-no-all",
        keeps: [true, true, true, true, true, true, false],
        rates: [(41.78, 15.00, 43.22), (28.53, 31.16, 43.30)],
        by_length: (
            [
                93.89, 80.00, 68.33, 58.89, 39.44, 25.00, 20.00, 15.00, 7.22, 10.00,
            ],
            [57.40, 44.27, 33.13, 26.47, 18.73, 12.27, 7.47],
        ),
    },
    PaperAblation {
        variant: "tal",
        keeps: [true; 7],
        rates: [(45.78, 15.72, 38.50), (29.96, 27.80, 42.13)],
        by_length: (
            [
                98.33, 81.67, 71.11, 58.89, 51.11, 31.67, 25.00, 17.78, 11.67, 10.56,
            ],
            [59.67, 47.07, 33.87, 28.27, 19.13, 13.20, 8.53],
        ),
    },
];

impl PaperAblation {
    /// The paper's R_S, R_I, R_E and R_S by length on `dataset` (`I` or `II`).
    fn on(&self, dataset: &str) -> Option<(PaperRates, BTreeMap<usize, f64>)> {
        let (k, first, values): (usize, usize, &[f64]) = match dataset {
            "I" => (0, 1, &self.by_length.0),
            "II" => (1, 4, &self.by_length.1),
            _ => return None,
        };
        let by_length = values
            .iter()
            .enumerate()
            .map(|(i, &v)| (first + i, v))
            .collect();
        Some((self.rates[k], by_length))
    }
}

/// Variants of ours with no counterpart in the paper: TAL+ (a search in clones guided by TAL's
/// networks), candidates ranked by the product of the APN's part probabilities (the paper sums
/// them), and plans that go on after a failed action (the paper's end at the first).
const BEYOND_PAPER: [&str; 4] = [
    "tal-plus",
    "tal-product",
    "tal-skip-failed",
    "bc-skip-failed",
];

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

/// A summary's simulated actions per task, `-` where it was written before they were recorded.
fn simulated(s: &Summary) -> String {
    s.simulated_actions_per_task
        .map_or("-".to_string(), |x| format!("{x:.1}"))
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
        let summaries: Vec<Summary> =
            ["tal", "bc", "cql", "pt", "tdmpc2", "tdmpc2-nompc", "metadt"]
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
            "| Method | Seeds | Tasks | R_S (ours) | R_S (paper) | R_I (ours) | R_I (paper) | R_E (ours) | R_E (paper) | Simulated actions per task |"
        )?;
        writeln!(md, "|---|---|---|---|---|---|---|---|---|---|")?;
        for s in &summaries {
            let p = paper_overall(dataset, &s.method);
            let paper = |f: fn(PaperRates) -> f64| p.map_or("-".to_string(), |p| cell(f(p)));
            writeln!(
                md,
                "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
                s.method.to_uppercase(),
                seed_list(&s.seeds),
                s.tasks,
                ours(&s.overall),
                paper(|p| p.0),
                cell(s.R_I),
                paper(|p| p.1),
                cell(s.R_E),
                paper(|p| p.2),
                simulated(s)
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
            "\nWhy unsolved tasks failed: their plans that ended with a failed action, by reason and by the kind of action refused (all seeds; `unrecorded` counts plans of lines written before the action was recorded, `-` a summary written before):\n"
        )?;
        writeln!(
            md,
            "| Method | Failed plans | Reasons, most common first | Refused actions, by kind |"
        )?;
        writeln!(md, "|---|---|---|---|")?;
        for s in &summaries {
            let total: usize = s.failure_reasons.values().sum();
            writeln!(
                md,
                "| {} | {total} | {} | {} |",
                s.method.to_uppercase(),
                most_common(&s.failure_reasons),
                most_common(&s.failed_action_kinds)
            )?;
        }
        ablation_table(&mut md, run, dataset)?;
        let others: Vec<Summary> = BEYOND_PAPER
            .iter()
            .filter_map(|v| load_summary(run, dataset, v).transpose())
            .collect::<Result<_>>()?;
        if !others.is_empty() {
            writeln!(
                md,
                "\nOther variants (beyond the paper; `tal-plus` searches in clones guided by TAL's networks, `product` ranks candidates by the product of the APN's part probabilities, `skip-failed` plans go on after a failed action; a variant may have planned a subset of the test tasks, `eval --per-length`):\n"
            )?;
            writeln!(
                md,
                "| Variant | Seeds | Tasks | R_S | R_I | R_E | Simulated actions per task |"
            )?;
            writeln!(md, "|---|---|---|---|---|---|---|")?;
            for s in &others {
                writeln!(
                    md,
                    "| {} | {} | {} | {} | {} | {} | {} |",
                    s.method,
                    seed_list(&s.seeds),
                    s.tasks / s.seeds.len().max(1),
                    ours(&s.overall),
                    cell(s.R_I),
                    cell(s.R_E),
                    simulated(s)
                )?;
            }
        }
        unfinished_table(&mut md, run, dataset)?;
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

/// The evaluations of the test split that were cut off or are under way, from their journals,
/// so that a row above is not taken for the whole split when a longer evaluation is pending.
fn unfinished_table(md: &mut String, run: &RunDir, dataset: &str) -> Result<()> {
    let journals = journal::journals_in(&run.eval(dataset, "test"))?;
    if journals.is_empty() {
        return Ok(());
    }
    writeln!(
        md,
        "\nEvaluations not finished (their journals; `tal-agent eval` with the same flags and `--resume` plans the rest, and only then replaces the variant's row above, if it has one):\n"
    )?;
    writeln!(md, "| Variant | Seeds | Task plans journalled |")?;
    writeln!(md, "|---|---|---|")?;
    for path in journals {
        let (header, planned) = journal::unfinished(&path)?;
        let seeds: Vec<u64> = header.models.keys().copied().collect();
        writeln!(
            md,
            "| {} | {} | {planned} of {} |",
            header.variant,
            seed_list(&seeds),
            header.task_count * seeds.len()
        )?;
    }
    Ok(())
}

/// The six largest counts, most common first (ties by name), as `name count, ...`; `-` if none.
fn most_common(counts: &BTreeMap<String, usize>) -> String {
    let mut sorted: Vec<(&String, &usize)> = counts.iter().collect();
    sorted.sort_by(|a, b| b.1.cmp(a.1).then(a.0.cmp(b.0)));
    let listed: Vec<String> = sorted
        .iter()
        .take(6)
        .map(|(name, n)| format!("{name} {n}"))
        .collect();
    if listed.is_empty() {
        "-".to_string()
    } else {
        listed.join(", ")
    }
}

/// The ablation table in the paper's layout (Table III, or V for Dataset-II), when any
/// ablation was evaluated: which components each row keeps, R_S ours beside the paper's, R_I
/// and R_E, and R_S per plan length as "ours (paper)".
fn ablation_table(md: &mut String, run: &RunDir, dataset: &str) -> Result<()> {
    let rows: Vec<(&PaperAblation, Summary)> = PAPER_ABLATIONS
        .iter()
        .filter_map(|a| {
            load_summary(run, dataset, a.variant)
                .transpose()
                .map(|r| r.map(|s| (a, s)))
        })
        .collect::<Result<_>>()?;
    if !rows.iter().any(|(a, _)| a.variant != "tal") {
        return Ok(());
    }
    let lengths: Vec<usize> = rows
        .iter()
        .flat_map(|(_, s)| s.by_length.keys().copied())
        .collect::<std::collections::BTreeSet<_>>()
        .into_iter()
        .collect();
    writeln!(
        md,
        "\nAblations, in the layout of the paper's Table {} (✓ kept, ✗ removed; R_S by plan length as ours (paper)):\n",
        if dataset == "II" { "V" } else { "III" }
    )?;
    let head: Vec<String> = ABLATION_COLUMNS
        .iter()
        .map(|c| c.to_string())
        .chain(
            [
                "Seeds",
                "R_S (ours)",
                "R_S (paper)",
                "R_S lost (ours ± paired s.e. / paper)",
                "R_I (ours / paper)",
                "R_E (ours / paper)",
            ]
            .map(String::from),
        )
        .chain(lengths.iter().map(|l| l.to_string()))
        .collect();
    writeln!(md, "| {} |", head.join(" | "))?;
    writeln!(md, "|{}", "---|".repeat(head.len()))?;
    // Each row's loss against full TAL on the same (seed, task) pairs, and the paper's.
    let full = load_lines(run, dataset, "test", "tal")?.map(|l| solved(&l, None));
    let paper_full = PAPER_ABLATIONS
        .iter()
        .find(|a| a.variant == "tal")
        .and_then(|a| a.on(dataset))
        .map(|p| p.0.0);
    for (a, s) in &rows {
        let paper = a.on(dataset);
        let loss = match &full {
            Some(full) if a.variant != "tal" => load_lines(run, dataset, "test", a.variant)?
                .and_then(|l| paired_loss(full, &solved(&l, s.best_set.as_deref()))),
            _ => None,
        };
        let lost = loss.map_or(String::new(), |l| {
            let theirs = paper_full.zip(paper.as_ref().map(|p| p.0.0));
            format!(
                "{:.1} ± {:.1}{}",
                l.points,
                l.standard_error,
                theirs.map_or(String::new(), |(f, p)| format!(" / {:.1}", f - p))
            )
        });
        let pair = |ours: f64, theirs: Option<f64>| {
            theirs.map_or(cell(ours), |p| format!("{} / {}", cell(ours), cell(p)))
        };
        let mut cells: Vec<String> = a
            .keeps
            .iter()
            .map(|&k| if k { "✓" } else { "✗" }.to_string())
            .chain([
                seed_list(&s.seeds),
                ours(&s.overall),
                paper.as_ref().map_or("-".into(), |p| cell(p.0.0)),
                lost,
                pair(s.R_I, paper.as_ref().map(|p| p.0.1)),
                pair(s.R_E, paper.as_ref().map(|p| p.0.2)),
            ])
            .chain(lengths.iter().map(|l| {
                let theirs = paper.as_ref().and_then(|p| p.1.get(l).copied());
                match (s.by_length.get(l), theirs) {
                    (Some(o), Some(p)) => format!("{} ({})", cell(o.R_S), cell(p)),
                    (Some(o), None) => cell(o.R_S),
                    (None, _) => "-".into(),
                }
            }))
            .collect();
        if let Some(best) = &s.best_set {
            // Without MCAS each set is a plan of its own; the best is reported.
            cells[3] = format!("✗ (best set {best})");
        }
        writeln!(md, "| {} |", cells.join(" | "))?;
    }
    Ok(())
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::harness::evaluate::tests::line;
    use crate::harness::evaluate::{PlanLine, TaskLine, save_results, summary_of};
    use crate::harness::lockstep::Outcome::{Error, Success};
    use crate::harness::metrics::Timing;

    /// Saves a variant's lines on Dataset-I's test split with the summary `eval` writes of
    /// them, and returns that summary.
    fn save_variant(run: &RunDir, method: &str, lines: &mut [TaskLine]) -> Summary {
        for l in lines.iter_mut() {
            l.method = method.into();
        }
        let summary = summary_of(lines, "I", "test", method, false);
        save_results(run, &summary, &Timing::default(), lines).unwrap();
        summary
    }

    /// `n` lines of seed 0, the first `solved` of them solved, the others ended by an error.
    fn lines(n: usize, solved: usize) -> Vec<TaskLine> {
        (0..n)
            .map(|k| {
                let outcome = if k < solved { Success } else { Error };
                line(0, k + 1, outcome)
            })
            .collect()
    }

    #[test]
    fn variants_beyond_the_paper_are_listed_with_their_task_counts_and_budgets() {
        let root = std::env::temp_dir().join(format!("tal-report-{}", std::process::id()));
        let run = RunDir::new(&root);
        // A summary written before simulated actions were recorded.
        let mut tal = lines(600, 420);
        let mut old = save_variant(&run, "tal", &mut tal);
        old.simulated_actions_per_task = None;
        save_results(&run, &old, &Timing::default(), &tal).unwrap();
        let mut plus = lines(140, 100);
        for (k, l) in plus.iter_mut().enumerate() {
            l.simulated_actions = 861 + usize::from(k < 6);
        }
        save_variant(&run, "tal-plus", &mut plus);
        write_report(&run, &["I"]).unwrap();
        let md = std::fs::read_to_string(run.report()).unwrap();
        assert!(
            !md.contains("Ablations, in the layout"),
            "no ablation was evaluated: {md}"
        );
        assert!(
            md.contains("| tal-plus | 0 | 140 | 71.43 | 0.00 | 28.57 | 861.0 |"),
            "{md}"
        );
        assert!(
            md.contains("| 30.00 | 38.50 | - |"),
            "a summary from before simulated actions were recorded shows none: {md}"
        );
        std::fs::remove_dir_all(root).unwrap();
    }

    #[test]
    fn the_failure_table_names_reasons_and_refused_action_kinds_and_marks_lines_without_them() {
        let root = std::env::temp_dir().join(format!("tal-report-failed-{}", std::process::id()));
        let run = RunDir::new(&root);
        let failed = |reason: &str, action: Option<&str>| PlanLine {
            chooser: "all".into(),
            outcome: Error,
            steps: 0,
            failure: Some(reason.into()),
            failed_action: action.map(String::from),
        };
        let mut bc = lines(3, 0);
        bc[0].plans = vec![failed("blocked", Some("pushTo(chair, table)"))];
        bc[1].plans = vec![failed("blocked", Some("pushTo(tray2, stick)"))];
        bc[2].plans = vec![failed("hand_full", Some("pickNplaceAonB(apple, table)"))];
        save_variant(&run, "bc", &mut bc);
        let mut old = lines(1, 0);
        old[0].plans = vec![failed("too_far", None)];
        save_variant(&run, "tal", &mut old.clone());
        // A summary written before the kinds were counted.
        let mut before = save_variant(&run, "cql", &mut old);
        before.failed_action_kinds.clear();
        save_results(&run, &before, &Timing::default(), &old).unwrap();
        let md = write_report(&run, &["I"]).unwrap();
        assert!(
            md.contains("| BC | 3 | blocked 2, hand_full 1 | pushTo 2, pickNplaceAonB 1 |"),
            "{md}"
        );
        assert!(
            md.contains("| TAL | 1 | too_far 1 | unrecorded 1 |"),
            "{md}"
        );
        assert!(md.contains("| CQL | 1 | too_far 1 | - |"), "{md}");
        std::fs::remove_dir_all(root).unwrap();
    }

    #[test]
    fn an_evaluation_cut_off_is_listed_with_what_its_journal_holds() {
        use crate::harness::journal::{Header, JOURNAL_FORMAT, Journal, WaveRecord};
        let root = std::env::temp_dir().join(format!("tal-report-journal-{}", std::process::id()));
        let run = RunDir::new(&root);
        save_variant(&run, "tal", &mut lines(4, 2));
        let header = Header {
            format: JOURNAL_FORMAT,
            variant: "tdmpc2".into(),
            wave: 2,
            task_count: 4,
            tasks_sha256: String::new(),
            max_steps: 60,
            labels: vec!["all".into()],
            bank_version: None,
            models: BTreeMap::from([(0, String::new()), (1, String::new())]),
        };
        let (journal, _) =
            Journal::open(&run.eval_journal("I", "test", "tdmpc2"), &header, false).unwrap();
        journal
            .record(&WaveRecord {
                seed: 1,
                wave: 0,
                secs: 3.0,
                stepped: 4,
                lines: lines(2, 0),
            })
            .unwrap();
        let md = write_report(&run, &["I"]).unwrap();
        assert!(md.contains("| tdmpc2 | 0,1 | 2 of 8 |"), "{md}");
        std::fs::remove_dir_all(root).unwrap();
    }

    #[test]
    fn the_ablation_table_gives_each_rows_paired_loss_against_full_tal() {
        let root = std::env::temp_dir().join(format!("tal-report-ablation-{}", std::process::id()));
        let run = RunDir::new(&root);
        // Full TAL solves tasks 1-3 of four, without the APN only task 1; a fifth task only
        // full TAL planned is not a pair.
        let mut full = lines(5, 3);
        full[4].outcome = Success;
        save_variant(&run, "tal", &mut full);
        save_variant(&run, "tal-no-apn", &mut lines(4, 1));
        let md = write_report(&run, &["I"]).unwrap();
        // d = 0, 1, 1, 0: 50 points, standard error sqrt(1/12); the paper's 45.78 − 32.17.
        assert!(md.contains("| 50.0 ± 28.9 / 13.6 |"), "{md}");
        std::fs::remove_dir_all(root).unwrap();
    }
}
