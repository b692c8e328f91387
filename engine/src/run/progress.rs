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
}

impl Progress {
    /// Progress over `n_steps` macro steps; `enabled`: asked for (shown only on a terminal).
    pub fn new(enabled: bool, n_steps: u64) -> Self {
        Progress {
            enabled: enabled && std::io::stderr().is_terminal(),
            n_steps,
            start: Instant::now(),
            bar: None,
        }
    }

    /// After macro step `step`, at simulated time `t` [s].
    pub fn tick(&mut self, step: u64, t: f64) {
        if !self.enabled {
            return;
        }
        if self.bar.is_none() {
            if self.start.elapsed() < Duration::from_secs(1) {
                return;
            }
            let bar = ProgressBar::with_draw_target(
                Some(self.n_steps),
                ProgressDrawTarget::stderr_with_hz(5),
            );
            let style = ProgressStyle::with_template(
                "  {percent:>3}%  step {pos}/{len}  {msg}  elapsed {elapsed}  eta {eta}",
            )
            .unwrap_or_else(|_| ProgressStyle::default_bar());
            bar.set_style(style);
            self.bar = Some(bar);
        }
        if let Some(bar) = &self.bar {
            bar.set_position(step);
            if bar.is_hidden() {
                return;
            }
            bar.set_message(format!("t = {t:.3e} s"));
        }
    }

    /// End the line (leaves the last state on screen).
    pub fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.abandon();
        }
    }
}
