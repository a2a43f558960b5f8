//! Messages to the user: one logger (the `log` facade) that writes warnings, notes and progress
//! lines to stderr, suspending the progress bar of a run while it does so that a message never
//! tears it. `-q` shows warnings and errors only, `-v` adds debug lines.

use std::io::Write;
use std::sync::Mutex;

static PROGRESS: Mutex<Option<indicatif::ProgressBar>> = Mutex::new(None);

struct Logger;

impl log::Log for Logger {
    fn enabled(&self, m: &log::Metadata) -> bool {
        m.level() <= log::max_level()
    }
    fn log(&self, r: &log::Record) {
        if !self.enabled(r.metadata()) {
            return;
        }
        let prefix = match r.level() {
            log::Level::Error => "error: ",
            log::Level::Warn => "warning: ",
            log::Level::Info => "",
            log::Level::Debug | log::Level::Trace => "debug: ",
        };
        let write = || {
            let _ = writeln!(std::io::stderr().lock(), "{prefix}{}", r.args());
        };
        match PROGRESS.lock().ok().and_then(|p| p.clone()) {
            Some(pb) => pb.suspend(write),
            None => write(),
        }
    }
    fn flush(&self) {
        let _ = std::io::stderr().flush();
    }
}

static LOGGER: Logger = Logger;

/// Installs the logger at `level` (a second call only changes the level).
pub fn init(level: log::LevelFilter) {
    let _ = log::set_logger(&LOGGER);
    log::set_max_level(level);
}

/// The level of `-q`/`-v` counts: -q warnings, none info, -v debug, -vv trace.
pub fn level(quiet: u8, verbose: u8) -> log::LevelFilter {
    match (quiet, verbose) {
        (q, _) if q > 1 => log::LevelFilter::Error,
        (1, _) => log::LevelFilter::Warn,
        (_, 0) => log::LevelFilter::Info,
        (_, 1) => log::LevelFilter::Debug,
        _ => log::LevelFilter::Trace,
    }
}

/// The progress bar that messages suspend (None when the run has ended).
pub fn set_progress(pb: Option<indicatif::ProgressBar>) {
    if let Ok(mut p) = PROGRESS.lock() {
        *p = pb;
    }
}
