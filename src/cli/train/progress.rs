//! The training run's progress on stderr: a bar on a terminal, a line every 10,000 steps in a
//! log; SIGINT and SIGTERM ask the run to stop after its checkpoint.
use crate::cli::shared::progress_bar;
use anyhow::Result;
use gnrel_trainer::run::Progress;
use indicatif::ProgressBar;
use std::io::IsTerminal;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// The bar and the stop flag.
pub struct Bar {
    bar: ProgressBar,
    plain: bool,
    last: u64,
    /// Set by SIGINT or SIGTERM.
    stop: Arc<AtomicBool>,
}

impl Bar {
    /// A bar of `steps` steps, with the stop signals registered: they ask the loop to finish its
    /// step and checkpoint (it then returns an error that says how to resume).
    pub fn new(steps: u64) -> Result<Self> {
        let stop = Arc::new(AtomicBool::new(false));
        for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
            signal_hook::flag::register(signal, Arc::clone(&stop))?;
        }
        Ok(Bar { bar: progress_bar(steps), plain: !std::io::stderr().is_terminal(), last: 0, stop })
    }
    /// Clears the bar.
    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}

impl Progress for Bar {
    fn step(&mut self, step: u64, total: u64, sps: f64, recent: Option<f64>) {
        let ret = recent.map_or("–".into(), |r| format!("{r:.1}"));
        if self.plain {
            // Not a terminal (a log file): one line every 10,000 steps.
            if (step / 10_000 > self.last / 10_000 && sps > 0.0) || step == total {
                eprintln!("step {step}/{total}  {sps:.0} steps/s  recent return {ret}");
            }
        } else if step.is_multiple_of(100) || step == total {
            self.bar.set_position(step);
            self.bar.set_message(format!("{sps:.0} steps/s  recent return {ret}"));
        }
        self.last = step;
    }
    fn line(&mut self, text: &str) {
        if self.plain {
            eprintln!("{text}");
        } else {
            self.bar.println(text);
        }
    }
    fn stop_requested(&self) -> bool {
        self.stop.load(Ordering::Relaxed)
    }
}
