//! Terminal progress bars for long pipeline stages.
//!
//! [`StageBars::update`] has the shape of [`crate::pipeline::PipelineProgress`]: one bar per
//! stage label, created the first time that stage reports, all drawn together.

use std::sync::Mutex;

use indicatif::{MultiProgress, ProgressBar, ProgressStyle};

/// One progress bar per stage label.
#[derive(Default)]
pub struct StageBars {
    multi: MultiProgress,
    bars: Mutex<Vec<(String, ProgressBar)>>,
}

impl StageBars {
    /// No bars yet.
    #[must_use]
    pub fn new() -> Self {
        StageBars::default()
    }

    /// Stage `label` has finished `done` of `total` units of work (callable from any thread).
    pub fn update(&self, label: &str, done: usize, total: usize) {
        let mut bars = self.bars.lock().unwrap_or_else(|e| e.into_inner());
        let index = match bars.iter().position(|(l, _)| l == label) {
            Some(i) => i,
            None => {
                let b = self.multi.add(ProgressBar::new(total as u64));
                b.set_style(
                    ProgressStyle::with_template("{prefix:>12} [{bar:40}] {percent:>3}% {elapsed}")
                        .expect("the template is valid")
                        .progress_chars("=> "),
                );
                b.set_prefix(label.to_string());
                bars.push((label.to_string(), b));
                bars.len() - 1
            }
        };
        let b = &bars[index].1;
        b.set_length(total as u64);
        b.set_position(done as u64);
        if done >= total {
            b.finish();
        }
    }
}
