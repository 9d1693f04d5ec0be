//! Progress of a run on stderr (indicatif), or nothing.
//!
//! Shown only when asked for (the CLI asks when stderr is a terminal and
//! `--quiet` is not given); a hidden bar costs one branch per update.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressState, ProgressStyle};

/// Points read of the total, stretches done, throughput and ETA.
#[derive(Debug, Clone)]
pub struct Progress {
    bar: ProgressBar,
    stretches: u64,
    done: u64,
}

impl Progress {
    /// A bar over `total_points` (from the headers; `None` when a header
    /// gives no count) for a run of `stretches` stretches, drawn on stderr
    /// when `show`.
    pub fn new(show: bool, total_points: Option<u64>, stretches: usize) -> Self {
        let bar = if show {
            let b = ProgressBar::with_draw_target(total_points, ProgressDrawTarget::stderr());
            let style = if total_points.is_some() {
                "diagnose {bar:30} {human_pos}/{human_len} points, {rate}, {msg}, eta {eta}"
            } else {
                "diagnose {spinner} {human_pos} points, {rate}, {msg}"
            };
            b.set_style(
                ProgressStyle::with_template(style)
                    .unwrap_or_else(|_| ProgressStyle::default_bar())
                    .with_key("rate", |s: &ProgressState, w: &mut dyn std::fmt::Write| {
                        let _ = write!(w, "{:.2} M points/s", s.per_sec() / 1e6);
                    }),
            );
            b
        } else {
            ProgressBar::hidden()
        };
        let p = Progress {
            bar,
            stretches: stretches as u64,
            done: 0,
        };
        p.message();
        p
    }

    /// A progress that shows nothing.
    pub fn hidden() -> Self {
        Progress::new(false, None, 0)
    }

    fn message(&self) {
        if !self.bar.is_hidden() {
            self.bar
                .set_message(format!("{}/{} stretches", self.done, self.stretches));
        }
    }

    /// `n` more points read.
    pub fn points(&self, n: usize) {
        self.bar.inc(n as u64);
    }

    /// One more stretch diagnosed.
    pub fn stretch_done(&mut self) {
        self.done += 1;
        self.message();
    }

    /// A new pass over the points (e.g. writing the point file): the count
    /// starts again from zero, with `what` as the message.
    pub fn phase(&self, what: &str) {
        if !self.bar.is_hidden() {
            self.bar.reset();
            self.bar.set_message(what.to_string());
        }
    }

    /// Removes the bar.
    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}
