//! The progress line of runs going on together (`simulate`, `report`): on stderr, rewritten
//! once a second on a terminal, a line every 10 s into a file or pipe.

use std::io::Write as _;
use std::sync::Mutex;
use std::time::Instant;

/// Progress of the runs going on together, on stderr, once a second after the first second.
pub struct Progress {
    quiet: bool,
    /// Whether stderr is a terminal: there one line, rewritten every second; into a file or pipe
    /// (a CI log) a line every 10 s, not carriage returns. Asked once (a system call), not at
    /// every sample the runs report.
    terminal: bool,
    t_end: f64,
    labels: Vec<String>,
    /// Time of the last report, current time of each run, whether anything was printed.
    state: Mutex<(Instant, Vec<f64>, bool)>,
}

impl Progress {
    pub(crate) fn new(quiet: bool, t_end: f64, labels: Vec<String>) -> Progress {
        let n = labels.len();
        Progress {
            quiet,
            terminal: std::io::IsTerminal::is_terminal(&std::io::stderr()),
            t_end,
            labels,
            state: Mutex::new((Instant::now(), vec![0.0; n], false)),
        }
    }

    pub(crate) fn report(&self, run: usize, t: f64) {
        if self.quiet {
            return;
        }
        let Ok(mut st) = self.state.lock() else {
            return;
        };
        st.1[run] = t;
        let terminal = self.terminal;
        let every = if terminal { 1.0 } else { 10.0 };
        if st.0.elapsed().as_secs_f64() > every {
            st.0 = Instant::now();
            st.2 = terminal;
            let parts: Vec<String> =
                st.1.iter()
                    .zip(&self.labels)
                    .map(|(t, l)| format!("{l}: t = {t:.3} s ({:.0}%)", 100.0 * t / self.t_end))
                    .collect();
            if terminal {
                eprint!("\r  {} of {} s   ", parts.join(", "), self.t_end);
            } else {
                eprintln!("  {} of {} s", parts.join(", "), self.t_end);
            }
            let _ = std::io::stderr().flush();
        }
    }

    pub(crate) fn finish(&self) {
        if let Ok(st) = self.state.lock() {
            if st.2 {
                eprintln!();
            }
        }
    }
}
