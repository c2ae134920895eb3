//! Progress of a long command: a bar with an ETA on a terminal, a plain line
//! every few seconds otherwise, nothing with `--quiet`.

use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::time::{Duration, Instant};

pub struct Progress {
    bar: Option<ProgressBar>,
    plain: bool,
    last: Instant,
    start: Instant,
    every: Duration,
    what: String,
}

impl Progress {
    /// Progress towards `total` units (e.g. cells or time), labelled `what`.
    pub fn new(total: u64, what: &str, quiet: bool) -> Self {
        let tty = std::io::stderr().is_terminal();
        let bar = (!quiet && tty).then(|| {
            let b = ProgressBar::new(total.max(1));
            b.set_style(
                ProgressStyle::with_template(&format!(
                    "{{elapsed_precise}} [{{bar:40}}] {{pos}}/{{len}} {what} ETA {{eta}} {{msg}}"
                ))
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
            );
            b
        });
        Self {
            bar,
            plain: !quiet && !tty,
            last: Instant::now(),
            start: Instant::now(),
            every: Duration::from_secs(5),
            what: what.to_string(),
        }
    }

    /// Report the current position and a short message.
    pub fn update(&mut self, pos: u64, total: u64, msg: &str) {
        if let Some(b) = &self.bar {
            b.set_length(total.max(1));
            b.set_position(pos.min(total));
            b.set_message(msg.to_string());
        } else if self.plain && self.last.elapsed() >= self.every {
            self.last = Instant::now();
            let el = self.start.elapsed().as_secs_f64();
            let frac = pos as f64 / total.max(1) as f64;
            let eta = if frac > 0.0 {
                el * (1.0 - frac) / frac
            } else {
                f64::NAN
            };
            eprintln!(
                "[{el:8.1} s] {pos}/{total} {} ({:.1}%), ETA {eta:.0} s, {msg}",
                self.what,
                100.0 * frac
            );
        }
    }

    pub fn finish(&mut self, msg: &str) {
        if let Some(b) = self.bar.take() {
            b.finish_with_message(msg.to_string());
        } else if self.plain {
            eprintln!("[{:8.1} s] {msg}", self.start.elapsed().as_secs_f64());
        }
    }
}

/// The library reports progress (e.g. `analyze`) through this bar.
impl spheroid::run::Progress for Progress {
    fn update(&mut self, pos: u64, total: u64, msg: &str) {
        Progress::update(self, pos, total, msg)
    }
    fn finish(&mut self, msg: &str) {
        Progress::finish(self, msg)
    }
}
