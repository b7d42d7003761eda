//! The campaign's progress on stderr: on a terminal a bar redrawn in place (`\r`) with runs
//! done / total, the rate and the time left; otherwise (a log, a batch job) a plain line at
//! every [`crate::defaults::CAMPAIGN_PROGRESS_LINES`]-th of the runs; or nothing.

use std::io::Write;
use std::time::Instant;

/// How progress is shown.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Style {
    Bar,
    Lines,
    Off,
}

impl Style {
    /// The bar when stderr is a terminal, lines otherwise.
    pub fn for_stderr() -> Self {
        use std::io::IsTerminal;
        if std::io::stderr().is_terminal() {
            Style::Bar
        } else {
            Style::Lines
        }
    }
}

/// Progress of `total` runs.
#[derive(Debug)]
pub struct Progress {
    style: Style,
    total: usize,
    start: Instant,
    every: usize,
    shown: usize,
}

impl Progress {
    pub fn new(style: Style, total: usize) -> Self {
        let every = total.div_ceil(crate::defaults::CAMPAIGN_PROGRESS_LINES).max(1);
        Self { style, total, start: Instant::now(), every, shown: 0 }
    }

    fn text(&self, done: usize) -> String {
        let secs = self.start.elapsed().as_secs_f64();
        let rate = if secs > 0.0 { done as f64 / secs } else { 0.0 };
        let eta = if rate > 0.0 { format!("{:.0} s", (self.total - done) as f64 / rate) } else { "?".into() };
        format!("{done}/{} runs, {rate:.2} runs/s, ETA {eta}", self.total)
    }

    /// `done` runs of the total are finished.
    pub fn update(&mut self, done: usize) {
        match self.style {
            Style::Off => {}
            Style::Bar => {
                const WIDTH: usize = 30;
                let filled = (done * WIDTH).checked_div(self.total).unwrap_or(WIDTH);
                let bar = format!("{}{}", "#".repeat(filled), "-".repeat(WIDTH - filled));
                let _ = write!(std::io::stderr(), "\r[{bar}] {}   ", self.text(done));
            }
            Style::Lines => {
                if done >= self.shown + self.every || (done == self.total && done > self.shown) {
                    self.shown = done;
                    eprintln!("campaign: {}", self.text(done));
                }
            }
        }
    }

    /// Ends the bar's line.
    pub fn finish(&mut self) {
        if self.style == Style::Bar {
            eprintln!();
        }
    }
}
