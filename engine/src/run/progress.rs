//! The progress line of a long run on a terminal: percentage, step, simulated time, elapsed
//! and estimated remaining time (indicatif), shown once the run has taken a second.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal;
use std::time::{Duration, Instant};

/// Progress of a run on stderr.
pub(crate) struct Progress {
    /// Shown at all (asked for, and stderr is a terminal).
    enabled: bool,
    /// Macro steps of the run.
    n_steps: u64,
    /// When the run started.
    start: Instant,
    /// The bar, once the run has taken a second.
    bar: Option<ProgressBar>,
    /// Last update of the bar.
    last: Instant,
}

impl Progress {
    /// Progress over `n_steps` macro steps; `enabled`: asked for (shown only on a terminal).
    pub fn new(enabled: bool, n_steps: u64) -> Self {
        Progress {
            enabled: enabled && std::io::stderr().is_terminal(),
            n_steps,
            start: Instant::now(),
            bar: None,
            last: Instant::now(),
        }
    }

    /// After macro step `step`, at simulated time `t` [s]. Redraws at most five times a
    /// second.
    pub fn tick(&mut self, step: u64, t: f64) {
        if !self.enabled || self.last.elapsed() < Duration::from_millis(200) {
            return;
        }
        let elapsed = self.start.elapsed().as_secs_f64();
        if elapsed < 1.0 {
            return;
        }
        self.last = Instant::now();
        let bar = self.bar.get_or_insert_with(|| {
            let bar =
                ProgressBar::with_draw_target(Some(self.n_steps), ProgressDrawTarget::stderr());
            let style = ProgressStyle::with_template("  {percent:>3}%  step {pos}/{len}  {msg}")
                .unwrap_or_else(|_| ProgressStyle::default_bar());
            bar.set_style(style);
            bar
        });
        let frac = step as f64 / self.n_steps.max(1) as f64;
        let eta = elapsed / frac.max(1e-9) * (1.0 - frac);
        bar.set_position(step);
        bar.set_message(format!(
            "t = {t:.3e} s  elapsed {elapsed:.0} s  eta {eta:.0} s"
        ));
    }

    /// End the line (leaves the last state on screen).
    pub fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.abandon();
        }
    }
}
