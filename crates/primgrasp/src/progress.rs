//! Progress of long work: an indicatif bar on a terminal, plain lines (every 10 %) otherwise,
//! nothing with `--quiet`. Always on stderr, so stdout stays the result.

use std::io::IsTerminal;

/// One task's progress.
pub struct Progress {
    bar: Option<indicatif::ProgressBar>,
    plain: bool,
    what: String,
    unit: &'static str,
    total: u64,
    done: u64,
    last_tenth: u64,
}

impl Progress {
    /// Starts a task of `total` steps counted in `unit`.
    pub fn new(what: &str, unit: &'static str, total: u64, quiet: bool) -> Self {
        let tty = std::io::stderr().is_terminal();
        let bar = (!quiet && tty).then(|| {
            let b = indicatif::ProgressBar::new(total);
            let style = indicatif::ProgressStyle::with_template(
                "{msg} [{bar:30}] {pos}/{len} {prefix} ({elapsed}, {eta} left)",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
            .progress_chars("=> ");
            b.set_style(style);
            b.set_message(what.to_string());
            b.set_prefix(unit);
            b
        });
        Progress {
            bar,
            plain: !quiet && !tty,
            what: what.to_string(),
            unit,
            total,
            done: 0,
            last_tenth: 0,
        }
    }

    /// Work of unknown length (planning): a spinner with the elapsed time on a terminal, one
    /// plain line otherwise, nothing when `quiet`.
    pub fn spinner(what: &str, quiet: bool) -> Self {
        let tty = std::io::stderr().is_terminal();
        let bar = (!quiet && tty).then(|| {
            let b = indicatif::ProgressBar::new_spinner();
            let style = indicatif::ProgressStyle::with_template("{spinner} {msg} ({elapsed})")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_spinner());
            b.set_style(style);
            b.set_message(what.to_string());
            b.enable_steady_tick(std::time::Duration::from_millis(100));
            b
        });
        if !quiet && !tty {
            eprintln!("{what} …");
        }
        Progress {
            bar,
            plain: false,
            what: what.to_string(),
            unit: "",
            total: 0,
            done: 0,
            last_tenth: 0,
        }
    }

    /// Sets the steps done.
    pub fn set(&mut self, done: u64) {
        self.done = done.min(self.total);
        if let Some(b) = &self.bar {
            b.set_position(self.done);
        } else if self.plain && self.total > 0 {
            let tenth = self.done * 10 / self.total;
            if tenth > self.last_tenth {
                self.last_tenth = tenth;
                eprintln!("{}: {}/{} {}", self.what, self.done, self.total, self.unit);
            }
        }
    }

    /// One more step done.
    pub fn inc(&mut self) {
        self.set(self.done + 1);
    }

    /// Ends the task (a bar is cleared; plain output already printed its last line).
    pub fn finish(self) {
        if let Some(b) = self.bar {
            b.finish_and_clear();
        }
    }
}
