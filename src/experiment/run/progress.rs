//! The progress display of one run: a bar on a terminal, a line every tenth otherwise.

use std::io::IsTerminal;

pub(super) struct Progress {
    bar: Option<indicatif::ProgressBar>,
    total: u64,
    next_line: u64,
    label: String,
    quiet: bool,
}

impl Progress {
    pub(super) fn new(label: &str, total: u64, quiet: bool) -> Progress {
        let bar = (!quiet && std::io::stderr().is_terminal()).then(|| {
            let b = indicatif::ProgressBar::new(total);
            b.set_style(
                indicatif::ProgressStyle::with_template("{msg:>10} [{bar:40}] {pos}/{len} steps, {per_sec}, eta {eta}")
                    .unwrap()
                    .progress_chars("=> "),
            );
            b.set_message(label.to_string());
            b
        });
        Progress { bar, total, next_line: 0, label: label.into(), quiet }
    }

    pub(super) fn update(&mut self, done: u64, extra: &str) {
        if let Some(b) = &self.bar {
            b.set_position(done);
        } else if !self.quiet && done >= self.next_line {
            eprintln!(
                "{}: step {done}/{} ({:.0} %) {extra}",
                self.label,
                self.total,
                100.0 * done as f64 / self.total.max(1) as f64
            );
            self.next_line = done + (self.total / 10).max(1);
        }
    }

    pub(super) fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}
