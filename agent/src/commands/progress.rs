//! The progress bar every long stage shows (indicatif): elapsed time, what it is doing, the bar,
//! the count in the stage's unit, the rate and the time left. One style, so that every stage
//! reads the same; hidden when the stage prints JSON.

use indicatif::{ProgressBar, ProgressStyle};

/// A bar of `len` `unit`s (0 when the length is set later), hidden when `hidden`.
pub fn bar(len: u64, unit: &str, hidden: bool) -> ProgressBar {
    let bar = if hidden {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(len)
    };
    let template = format!(
        "{{elapsed_precise}} {{msg}} [{{bar:30}}] {{pos}}/{{len}} {unit} ({{per_sec}}, {{eta}} left)"
    );
    bar.set_style(
        ProgressStyle::with_template(&template)
            .expect("a valid template")
            .progress_chars("=> "),
    );
    bar
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_unit_makes_a_valid_bar() {
        for unit in ["rounds", "tasks", "samples"] {
            let b = bar(10, unit, true);
            b.inc(3);
            assert_eq!(b.position(), 3);
        }
    }
}
