//! Progress of a long run on stderr: indicatif's bar (rate and time left) on a terminal, a
//! line at every whole percent when stderr goes to a log, or nothing.

/// How a run shows its progress on stderr.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ProgressStyle {
    /// Nothing shown.
    Off,
    /// A bar redrawn in place, for a terminal.
    Bar,
    /// A line at every whole percent, for a log file.
    Lines,
}

impl ProgressStyle {
    /// A bar on a terminal, lines otherwise.
    pub fn for_stderr() -> ProgressStyle {
        if std::io::IsTerminal::is_terminal(&std::io::stderr()) {
            ProgressStyle::Bar
        } else {
            ProgressStyle::Lines
        }
    }
}

/// One tick per unit of work (an interleaved iteration of an experiment, an iteration of a run).
pub struct Progress {
    style: ProgressStyle,
    label: String,
    bar: Option<indicatif::ProgressBar>,
    done: u64,
    total: u64,
    percent: u64,
}

impl Progress {
    /// A progress of `total` steps labelled `label`.
    pub fn new(style: ProgressStyle, label: &str, total: u64) -> Progress {
        let bar = (style == ProgressStyle::Bar).then(|| {
            let bar = indicatif::ProgressBar::new(total);
            // The template is a constant; should it ever not parse, the default style is kept.
            if let Ok(look) = indicatif::ProgressStyle::with_template("{prefix} [{bar:40}] {pos}/{len} ({per_sec}, {eta} left)") {
                bar.set_style(look.progress_chars("#>-"));
            }
            bar.set_prefix(label.to_string());
            bar
        });
        Progress { style, label: label.into(), bar, done: 0, total, percent: 0 }
    }

    /// One step done.
    pub fn tick(&mut self) {
        self.done += 1;
        match self.style {
            ProgressStyle::Off => {}
            ProgressStyle::Bar => {
                if let Some(bar) = &self.bar {
                    bar.inc(1);
                }
            }
            ProgressStyle::Lines => {
                let percent = self.done * 100 / self.total.max(1);
                if percent > self.percent {
                    self.percent = percent;
                    eprintln!("{}: {percent}% ({}/{})", self.label, self.done, self.total);
                }
            }
        }
    }

    /// Clears the bar (lines and silence need nothing).
    pub fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}
