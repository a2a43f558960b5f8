//! The command line: `asphodel run`, `check`, `bench`, `sweep`, `plot`, `report` and
//! `completions`; each subcommand parses its arguments here and calls the module that does the
//! work.

use crate::case::Case;
use crate::driver::{self, RunOptions};
use crate::error::Error;
use crate::simulation::Simulation;
use clap::{Args, Parser, Subcommand};
use std::path::PathBuf;

const EXAMPLES: &str = "Examples:
  asphodel run cases/taylor_green.toml                      # Taylor-Green at dx = 0.05, into out/taylor_green
  asphodel check cases/moving_box.toml --set resolution.dx=0.025   # what a run would cost, running nothing
  asphodel bench cases/taylor_green.toml --set resolution.dx=0.003125 --threads 2   # µs per particle per RHS and step
  asphodel sweep cases/taylor_green.toml --vary resolution.dx=0.05,0.025 --vary shifting.kind=explicit,iips-acs";

#[derive(Parser, Debug)]
#[command(
    name = "asphodel",
    version = concat!(env!("CARGO_PKG_VERSION"), " (", env!("ASPHODEL_GIT_COMMIT"), ")"),
    about = "SPH-ALE solver with implicit iterative particle shifting",
    after_help = EXAMPLES
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
    /// Fewer messages: warnings and errors only, no start-up box, no progress bar (-qq: errors).
    #[arg(short, long, global = true, action = clap::ArgAction::Count)]
    pub quiet: u8,
    /// More messages (-v: debug).
    #[arg(short, long, global = true, action = clap::ArgAction::Count)]
    pub verbose: u8,
}

/// `--field` of `asphodel plot`.
#[derive(clap::ValueEnum, Clone, Copy, Debug)]
pub enum MapFieldArg {
    VOverU,
    Pressure,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Run a case to its end time.
    Run(RunArgs),
    /// Validate a case and print its summary; runs nothing and creates nothing.
    Check(CaseArgs),
    /// Time the case's right-hand side and time step on this machine (µs per particle, phase
    /// shares, particle-steps per second, memory per particle); writes nothing.
    Bench(BenchArgs),
    /// Run the cartesian product of --vary lists, one folder per run, into sweep.csv and figures.
    Sweep(SweepArgs),
    /// Draw figures: a sweep folder's from its sweep.csv; a run folder's C_D(t) (cd.png, from
    /// forces.csv) and |v|/U map of its last snapshot (v_over_u.png); a jet run folder's plate
    /// pressure, stagnation history and pressure map; a snapshot file's map (--field); several
    /// run folders in one figure (--out).
    Plot {
        /// A sweep folder, one or more run folders, or a snapshot (.h5).
        #[arg(required = true)]
        paths: Vec<PathBuf>,
        /// Output PNG (several run folders: default cd.png; a snapshot: default <stem>_v_over_u.png).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Upper end of the colour scale of a map (default: the largest fluid value).
        #[arg(long)]
        vmax: Option<f64>,
        /// What a snapshot's map shows: |v|/U or p/(ρ0U²).
        #[arg(long, value_enum, default_value = "v-over-u")]
        field: MapFieldArg,
    },
    /// Print a shell completion script, e.g. `asphodel completions bash > ~/.local/share/bash-completion/completions/asphodel`.
    Completions {
        #[arg(value_enum)]
        shell: clap_complete::Shell,
    },
    /// Print a readable table of a finished run or sweep folder.
    Report {
        /// A run folder (summary.json) or a sweep folder (sweep.csv).
        dir: PathBuf,
        /// Width of the windows of the C_D means of a run with bodies [s], centred on each whole
        /// second (the last one ends at the end of the run).
        #[arg(long, default_value_t = crate::post::report::DEFAULT_CD_WINDOW)]
        cd_window: f64,
    },
}

#[derive(Args, Debug)]
pub struct SweepArgs {
    #[command(flatten)]
    pub case: CaseArgs,
    /// A key and its values, e.g. --vary resolution.dx=0.05,0.025 (repeatable; cartesian product),
    /// or keys varied together, e.g. --vary resolution.dx:shifting.threshold=0.05:0.004,0.025:0.002.
    #[arg(long = "vary", value_name = "KEY=V1,V2,...", required = true)]
    pub vary: Vec<crate::sweep::Vary>,
    /// Runs side by side (default 1).
    #[arg(long, default_value_t = 1)]
    pub jobs: usize,
    /// Threads per run (default: all cores divided by --jobs).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Sweep folder (default out/sweep_<case file stem>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Keep the runs already completed in the sweep folder (same case, overrides, version and
    /// build commit) instead of running them again, and continue interrupted ones from their last
    /// snapshot: an interrupted sweep goes on where it stopped.
    #[arg(long, conflicts_with = "collect")]
    pub resume: bool,
    /// With --resume: keep (and continue) runs made by another build of asphodel too.
    #[arg(long, requires = "resume")]
    pub any_commit: bool,
    /// Run nothing: print one `asphodel run` command per combination (into the sweep's run
    /// folders), for GNU parallel or a job array; `asphodel sweep --collect` then builds the table.
    #[arg(long, conflicts_with_all = ["resume", "collect"])]
    pub print_commands: bool,
    /// Run nothing: build sweep.csv and the figures from the run folders as they are (a
    /// combination not completed is a row with its status, or "not run").
    #[arg(long)]
    pub collect: bool,
}

#[derive(Args, Debug)]
pub struct BenchArgs {
    #[command(flatten)]
    pub case: CaseArgs,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Right-hand sides of the initial state to time.
    #[arg(long, default_value_t = 20)]
    pub rhs: usize,
    /// Complete time steps to time, after the right-hand sides.
    #[arg(long, default_value_t = 10)]
    pub steps: usize,
    /// Print the report as JSON instead of a table.
    #[arg(long)]
    pub json: bool,
}

#[derive(Args, Debug)]
pub struct CaseArgs {
    /// The case file (TOML).
    pub case: PathBuf,
    /// Override a case key, e.g. --set resolution.dx=0.025 (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
}

#[derive(Args, Debug)]
pub struct RunArgs {
    #[command(flatten)]
    pub case: CaseArgs,
    /// Output folder (default: output.dir, or out/<case name>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Continue from a snapshot of this case (out/<case>/snapshots/snap_NNNNNN.h5).
    #[arg(long, value_name = "SNAPSHOT")]
    pub restart: Option<PathBuf>,
}

fn load(a: &CaseArgs) -> Result<Case, Error> {
    Case::load(&a.case, &a.set)
}

/// SIGINT/SIGTERM set the returned flag: a run finishes its step, writes a snapshot and a
/// summary and exits 130.
fn interrupt_flag() -> Result<std::sync::Arc<std::sync::atomic::AtomicBool>, Error> {
    let flag = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, flag.clone()).map_err(|e| Error::Input(format!("signal handler: {e}")))?;
    }
    Ok(flag)
}

fn at_least_one(key: &str, v: usize) -> Result<(), Error> {
    if v == 0 {
        return Err(Error::InvalidValue {
            origin: "command line".into(),
            key: key.into(),
            value: "0".into(),
            allowed: "must be an integer ≥ 1".into(),
        });
    }
    Ok(())
}

/// The worker pool of `--threads` (default: all cores).
fn thread_pool(threads: Option<usize>) -> Result<rayon::ThreadPool, Error> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads.unwrap_or(0))
        .build()
        .map_err(|e| Error::Input(format!("--threads: {e}")))
}

/// Runs the command; returns the process exit code.
pub fn main_with(cli: Cli) -> i32 {
    // under mpirun every rank runs this; only rank 0 speaks (built with `--features mpi`)
    #[cfg(feature = "mpi")]
    let universe = mpi::initialize();
    #[cfg(feature = "mpi")]
    let world = universe.as_ref().map(|u| mpi::topology::Communicator::duplicate(&u.world()));
    #[cfg(feature = "mpi")]
    let silent = world.as_ref().is_some_and(|w| mpi::traits::Communicator::rank(w) != 0);
    #[cfg(not(feature = "mpi"))]
    let silent = false;
    crate::logging::init(match silent {
        true => log::LevelFilter::Off,
        false => crate::logging::level(cli.quiet, cli.verbose),
    });
    let quiet = cli.quiet > 0 || silent;
    let res = match cli.command {
        Command::Check(a) => load(&a).map(|case| {
            let mut sim = Simulation::new(case);
            println!("{}", crate::output::describe::describe(&mut sim));
        }),
        Command::Bench(a) => (|| {
            at_least_one("--threads", a.threads.unwrap_or(1))?;
            at_least_one("--rhs", a.rhs)?;
            at_least_one("--steps", a.steps)?;
            let case = load(&a.case)?;
            let pool = thread_pool(a.threads)?;
            let report =
                pool.install(|| crate::bench::bench(case, crate::bench::BenchOptions { rhs: a.rhs, steps: a.steps }));
            match a.json {
                true => println!("{}", serde_json::to_string_pretty(&report).unwrap_or_default()),
                false => print!("{}", report.table()),
            }
            Ok(())
        })(),
        Command::Completions { shell } => {
            let mut cmd = <Cli as clap::CommandFactory>::command();
            clap_complete::generate(shell, &mut cmd, "asphodel", &mut std::io::stdout());
            Ok(())
        }
        Command::Sweep(a) => (|| {
            at_least_one("--jobs", a.jobs)?;
            at_least_one("--threads", a.threads.unwrap_or(1))?;
            let out = a.out.clone().unwrap_or_else(|| crate::sweep::default_out(&a.case.case));
            if a.print_commands {
                for c in crate::sweep::commands(&a.case.case, &a.case.set, &a.vary, &out)? {
                    println!("{c}");
                }
                return Ok(());
            }
            if out.exists() && !out.is_dir() {
                return Err(Error::Input(format!("--out {}: exists and is not a folder", out.display())));
            }
            let opts = crate::sweep::SweepOptions {
                jobs: a.jobs,
                threads: a.threads.unwrap_or_else(|| (rayon::current_num_threads() / a.jobs).max(1)),
                out: out.clone(),
                existing: match (a.resume, a.collect) {
                    (_, true) => crate::sweep::Existing::Collect,
                    (true, _) => crate::sweep::Existing::Keep,
                    _ => crate::sweep::Existing::Rerun,
                },
                any_commit: a.any_commit,
                interrupt: Some(interrupt_flag()?),
            };
            let table = crate::sweep::sweep(&a.case.case, &a.case.set, &a.vary, &opts)?;
            print!("{}", crate::post::report::report(&out, crate::post::report::DEFAULT_CD_WINDOW)?);
            log::info!("sweep written to {} (sweep.csv and the figures with data)", out.display());
            // a run that failed makes the sweep fail (after everything is written), so that a
            // script or a scheduler sees it; --collect only tabulates
            let failed = crate::sweep::failed_runs(&table);
            if !failed.is_empty() && !a.collect {
                return Err(Error::SweepFailed {
                    failed: failed.len(),
                    total: table.rows.len(),
                    which: failed.join(", "),
                });
            }
            Ok(())
        })(),
        Command::Plot { paths, out, vmax, field } => plot(&paths, out.as_deref(), vmax, field),
        Command::Report { dir, cd_window } => crate::post::report::report(&dir, cd_window).map(|s| print!("{s}")),
        Command::Run(a) => (|| {
            at_least_one("--threads", a.threads.unwrap_or(1))?;
            let mut case = load(&a.case)?;
            if let Some(o) = &a.out {
                case.output_dir = o.clone();
            }
            if let Some(r) = &a.restart {
                if !r.is_file() {
                    return Err(Error::Input(format!("--restart {}: no such snapshot file", r.display())));
                }
            }
            let opts = RunOptions { quiet, restart: a.restart.clone(), interrupt: Some(interrupt_flag()?) };
            #[cfg(feature = "mpi")]
            if let Some(w) = world.as_ref().filter(|w| mpi::traits::Communicator::size(*w) > 1) {
                // MPI is called from this thread only: the rank's threads are rayon's global pool
                rayon::ThreadPoolBuilder::new()
                    .num_threads(a.threads.unwrap_or(0))
                    .build_global()
                    .map_err(|e| Error::Input(format!("--threads: {e}")))?;
                let Some(report) = crate::distributed::run(case, &opts, w)? else { return Ok(()) };
                let s = &report.summary;
                log::info!("done: {} steps on {} ranks → {}", s["steps"], s["ranks"], report.out_dir.display());
                return Ok(());
            }
            let pool = thread_pool(a.threads)?;
            let report = pool.install(|| driver::run(case, &opts))?;
            let s = &report.summary;
            log::info!(
                "done: {} steps, {:.2} s wall{} → {}",
                s["steps"],
                s["wall_time_s"].as_f64().unwrap_or(0.0),
                s.get("errors")
                    .map(|e| format!(", l2_vx = {:.4e}", e["l2_vx"].as_f64().unwrap_or(f64::NAN)))
                    .unwrap_or_default(),
                report.out_dir.display()
            );
            Ok(())
        })(),
    };
    match res {
        Ok(()) => 0,
        Err(e) => {
            log::error!("{e}");
            e.exit_code()
        }
    }
}

/// `asphodel plot`: see [`Command::Plot`].
fn plot(
    paths: &[PathBuf],
    out: Option<&std::path::Path>,
    vmax: Option<f64>,
    field: MapFieldArg,
) -> crate::error::Result<()> {
    use crate::post::plot;
    if let Some(v) = vmax {
        if !(v.is_finite() && v > 0.0) {
            return Err(Error::InvalidValue {
                origin: "command line".into(),
                key: "--vmax".into(),
                value: v.to_string(),
                allowed: "must be a finite number > 0".into(),
            });
        }
    }
    if let [p] = paths {
        if p.is_file() {
            let (f, name) = match field {
                MapFieldArg::VOverU => (plot::MapField::SpeedRatio, "v_over_u"),
                MapFieldArg::Pressure => (plot::MapField::Pressure, "pressure"),
            };
            let o = out.map(PathBuf::from).unwrap_or_else(|| {
                p.with_file_name(format!("{}_{name}.png", p.file_stem().unwrap_or_default().to_string_lossy()))
            });
            plot::field_map(p, &o, f, vmax)?;
            log::info!("wrote {}", o.display());
            return Ok(());
        }
        if p.join("sweep.csv").is_file() {
            let drawn = plot::all(&crate::post::table::Table::read(&p.join("sweep.csv"))?, p)?;
            log::info!("wrote {} in {}", drawn.join(", "), p.display());
            return Ok(());
        }
    }
    if paths.iter().all(|p| p.join("stagnation.csv").is_file()) {
        return plot_jet(paths, out, vmax);
    }
    let mut series = Vec::new();
    for p in paths {
        if !p.join("forces.csv").is_file() {
            return Err(Error::Input(format!(
                "{}: neither a snapshot file, a sweep folder (sweep.csv) nor a run folder with forces.csv or stagnation.csv",
                p.display()
            )));
        }
        for (body, pts) in plot::read_cd(p)? {
            series.push((if paths.len() > 1 { format!("{} {body}", run_label(p)) } else { body }, pts));
        }
    }
    let cd = match (out, paths) {
        (Some(o), _) => o.to_path_buf(),
        (None, [p]) => p.join("cd.png"),
        (None, _) => PathBuf::from("cd.png"),
    };
    plot::cd_history(&cd, &series)?;
    log::info!("wrote {}", cd.display());
    if let [p] = paths {
        if let Some(last) = crate::output::last_snapshot(p) {
            let o = p.join("v_over_u.png");
            plot::speed_map(&last, &o, vmax)?;
            log::info!("wrote {}", o.display());
        }
    }
    Ok(())
}

/// A run folder's label in overlaid figures: its name.
fn run_label(p: &std::path::Path) -> String {
    p.file_name().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default()
}

/// `asphodel plot` of jet runs: the plate pressure against Taylor's solution (when the runs
/// reached the averaging window), the stagnation history (`stagnation.png`, or `STEM_stagnation.png`
/// beside `--out STEM.png`), and for one run the p/(ρ0U²) map of its last snapshot.
fn plot_jet(paths: &[PathBuf], out: Option<&std::path::Path>, vmax: Option<f64>) -> crate::error::Result<()> {
    use crate::post::plot;
    let runs: Vec<(String, PathBuf)> = paths.iter().map(|p| (run_label(p), p.clone())).collect();
    let plate = match (out, paths) {
        (Some(o), _) => o.to_path_buf(),
        (None, [p]) => p.join("plate_pressure.png"),
        (None, _) => PathBuf::from("plate_pressure.png"),
    };
    if paths.iter().all(|p| p.join("plate_pressure.csv").is_file()) {
        plot::plate_pressure(&plate, &runs)?;
        log::info!("wrote {}", plate.display());
    }
    let stag = match out {
        Some(o) => o.with_file_name(format!("{}_stagnation.png", o.file_stem().unwrap_or_default().to_string_lossy())),
        None => plate.with_file_name("stagnation.png"),
    };
    plot::stagnation(&stag, &runs)?;
    log::info!("wrote {}", stag.display());
    if let [p] = paths {
        if let Some(last) = crate::output::last_snapshot(p) {
            let o = p.join("pressure.png");
            plot::field_map(&last, &o, plot::MapField::Pressure, vmax)?;
            log::info!("wrote {}", o.display());
        }
    }
    Ok(())
}
