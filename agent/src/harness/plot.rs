//! The run's plots, as SVG (plotters): bar charts of counts (exploration, paper Fig. 9) and
//! training curves (losses and validation accuracy per epoch). Written atomically.

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::{Result, anyhow};
use plotters::prelude::*;

use crate::harness::files::write_atomic_with;
use crate::models::train_config::Epoch;

/// A horizontal bar chart of counts, largest first, as SVG.
pub fn bar_chart(path: &Path, title: &str, counts: &BTreeMap<String, u64>) -> Result<()> {
    let mut bars: Vec<(&String, u64)> = counts.iter().map(|(k, &v)| (k, v)).collect();
    bars.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(b.0)));
    let max = bars.first().map_or(1, |b| b.1).max(1);
    let height = 80 + 22 * bars.len().max(1) as u32;
    write_atomic_with(path, |tmp| {
        let root = SVGBackend::new(tmp, (760, height)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(30)
            .y_label_area_size(140)
            .build_cartesian_2d(
                0u64..max + max / 10 + 1,
                (0..bars.len().max(1) - 1).into_segmented(),
            )
            .map_err(|e| anyhow!("{e}"))?;
        // The largest bar at the top: row 0 is drawn at the bottom.
        let names: Vec<String> = bars.iter().rev().map(|b| b.0.clone()).collect();
        chart
            .configure_mesh()
            .disable_y_mesh()
            .light_line_style(WHITE)
            .y_labels(bars.len().max(1))
            .y_label_formatter(&|v| match v {
                SegmentValue::CenterOf(i) => names.get(*i).cloned().unwrap_or_default(),
                _ => String::new(),
            })
            .x_desc("count")
            .draw()
            .map_err(|e| anyhow!("{e}"))?;
        let rows = bars.len();
        chart
            .draw_series(
                Histogram::horizontal(&chart)
                    .style(RGBColor(70, 110, 180).filled())
                    .margin(3)
                    .data(
                        bars.iter()
                            .enumerate()
                            .map(|(rank, (_, v))| (rows - 1 - rank, *v)),
                    ),
            )
            .map_err(|e| anyhow!("{e}"))?;
        root.present().map_err(|e| anyhow!("{e}"))?;
        Ok(())
    })
}

/// Training and validation loss (left axis), validation accuracy and the figure the checkpoint
/// is chosen by (`selection`, right axis) per epoch.
pub fn curves(path: &Path, title: &str, selection: &str, history: &[Epoch]) -> Result<()> {
    let epochs = history.len().max(1) as f32;
    let top = history
        .iter()
        .flat_map(|e| [e.train_loss, e.val_loss])
        .fold(0.0f32, f32::max)
        .max(1e-3)
        * 1.1;
    write_atomic_with(path, |tmp| {
        let root = SVGBackend::new(tmp, (760, 420)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(30)
            .y_label_area_size(50)
            .right_y_label_area_size(50)
            .build_cartesian_2d(0.5f32..epochs + 0.5, 0f32..top)
            .map_err(|e| anyhow!("{e}"))?
            .set_secondary_coord(0.5f32..epochs + 0.5, 0f32..1f32);
        chart
            .configure_mesh()
            .x_desc("epoch")
            .y_desc("loss")
            .draw()
            .map_err(|e| anyhow!("{e}"))?;
        chart
            .configure_secondary_axes()
            .y_desc("validation figures")
            .draw()
            .map_err(|e| anyhow!("{e}"))?;
        let series = |f: fn(&Epoch) -> f32| {
            history
                .iter()
                .map(move |e| (e.epoch as f32, f(e)))
                .collect::<Vec<_>>()
        };
        chart
            .draw_series(LineSeries::new(series(|e| e.train_loss), &BLUE))
            .map_err(|e| anyhow!("{e}"))?
            .label("train loss")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLUE));
        chart
            .draw_series(LineSeries::new(series(|e| e.val_loss), &RED))
            .map_err(|e| anyhow!("{e}"))?
            .label("validation loss")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED));
        chart
            .draw_secondary_series(LineSeries::new(series(|e| e.val_accuracy), &GREEN))
            .map_err(|e| anyhow!("{e}"))?
            .label("validation accuracy")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], GREEN));
        let purple = RGBColor(130, 60, 170);
        chart
            .draw_secondary_series(LineSeries::new(series(|e| e.selection), &purple))
            .map_err(|e| anyhow!("{e}"))?
            .label(format!("validation {selection} (checkpoint choice)"))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], purple));
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|e| anyhow!("{e}"))?;
        root.present().map_err(|e| anyhow!("{e}"))?;
        Ok(())
    })
}
