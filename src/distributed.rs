//! `asphodel run` over MPI ranks (cargo feature `mpi`; `mpirun -np K asphodel run case.toml`).
//!
//! Every rank steps its part of the decomposition of [`crate::decomposition`] — its slab and a
//! halo deep enough for a whole step — with the unchanged engine, and the ranks meet three times
//! per step: the smallest offered Δt (an all-reduce, exact), the interrupt flag (an all-reduce),
//! and one all-to-all of the particles each rank needs next. Because every owned row reads the
//! same rows in the same order as the serial run, the state is the serial run's to the bit.
//!
//! Output is gathered: at every step the serial run's observers would look at (the diagnostics
//! interval, the snapshot times, the last step) the owned particles go to rank 0, which
//! evaluates the gathered state with the serial engine and hands it to the serial observers, the
//! snapshot writer and, at the end, the summary. The files are therefore those of a serial run:
//! one HDF5 file per output time, the same `snapshots.xmf`, `diagnostics.csv` and
//! `summary.json` (which adds `ranks`; its `phases` are rank 0's part of the stepping). Gathering
//! costs one serial evaluation per observed step on rank 0: cheap at the default intervals of a
//! few hundred ranks' worth of particles, and the first thing to replace (by observers that
//! reduce over ranks) for large runs.
//!
//! `--restart` reads the snapshot on every rank, which keeps its rows of it, so a run restarts
//! on any rank count. Not yet: IIPS, walls and bodies, open boundaries (refused with exit 2 by
//! [`crate::decomposition::plan`]).

use crate::case::Case;
use crate::decomposition::{self, Particle, Rank};
use crate::driver::{RunOptions, RunReport};
use crate::error::{Error, Result};
use crate::output::observers::{self, Snapshots, StepInfo};
use crate::output::{self, summary};
use crate::Vec2;
use mpi::collective::SystemOperation;
use mpi::datatype::{Partition, PartitionMut};
use mpi::traits::*;
use mpi::Count;
use std::time::Instant;

/// Words of one particle in a message.
const WORDS: usize = 7;

fn pack(p: &Particle, out: &mut Vec<u64>) {
    out.extend([p.id, p.x[0].to_bits(), p.x[1].to_bits(), p.vol.to_bits(), p.mass.to_bits()]);
    out.extend([p.mom[0].to_bits(), p.mom[1].to_bits()]);
}

fn unpack(w: &[u64]) -> Particle {
    let f = |k: usize| f64::from_bits(w[k]);
    Particle { id: w[0], x: Vec2::new(f(1), f(2)), vol: f(3), mass: f(4), mom: Vec2::new(f(5), f(6)) }
}

/// The collectives a decomposed run needs, over one communicator, and the wall time spent in
/// them (waiting for the other ranks included).
pub struct Comm<'a, C: Communicator> {
    pub world: &'a C,
    pub spent: std::cell::Cell<f64>,
}

impl<C: Communicator> Comm<'_, C> {
    pub fn rank(&self) -> usize {
        self.world.rank() as usize
    }
    pub fn size(&self) -> usize {
        self.world.size() as usize
    }
    pub fn min(&self, x: f64) -> f64 {
        let t = Instant::now();
        let mut y = 0.0;
        self.world.all_reduce_into(&x, &mut y, SystemOperation::min());
        self.count(t);
        y
    }
    pub fn max(&self, x: f64) -> f64 {
        let t = Instant::now();
        let mut y = 0.0;
        self.world.all_reduce_into(&x, &mut y, SystemOperation::max());
        self.count(t);
        y
    }
    pub fn any(&self, b: bool) -> bool {
        let t = Instant::now();
        let mut y = 0u32;
        self.world.all_reduce_into(&(b as u32), &mut y, SystemOperation::max());
        self.count(t);
        y > 0
    }
    fn count(&self, since: Instant) {
        self.spent.set(self.spent.get() + since.elapsed().as_secs_f64());
    }
    /// Sends `out[r]` to rank r and returns what every rank sent here, rank by rank.
    pub fn exchange(&self, out: &[Vec<Particle>]) -> Vec<Particle> {
        let t = Instant::now();
        let mut send = Vec::with_capacity(out.iter().map(|m| m.len() * WORDS).sum());
        out.iter().flatten().for_each(|p| pack(p, &mut send));
        let counts: Vec<Count> = out.iter().map(|m| (m.len() * WORDS) as Count).collect();
        let mut rcounts = vec![0 as Count; self.size()];
        self.world.all_to_all_into(&counts[..], &mut rcounts[..]);
        let displs = |c: &[Count]| c.iter().scan(0, |a, &n| Some(std::mem::replace(a, *a + n))).collect::<Vec<Count>>();
        let (sd, rd) = (displs(&counts), displs(&rcounts));
        let mut recv = vec![0u64; rcounts.iter().sum::<Count>() as usize];
        {
            let sp = Partition::new(&send[..], &counts[..], &sd[..]);
            let mut rp = PartitionMut::new(&mut recv[..], &rcounts[..], &rd[..]);
            self.world.all_to_all_varcount_into(&sp, &mut rp);
        }
        let got = recv.chunks_exact(WORDS).map(unpack).collect();
        self.count(t);
        got
    }
}

/// Runs `case` over the ranks of `world` with the serial run's output, written by rank 0.
pub fn run<C: Communicator>(case: Case, opts: &RunOptions, world: &C) -> Result<Option<RunReport>> {
    let wall = Instant::now();
    let comm = Comm { world, spent: std::cell::Cell::new(0.0) };
    let (k, me) = (comm.size(), comm.rank());
    let out_dir = case.output_dir.clone();
    // every rank reads the restart snapshot and keeps its rows of it
    let (mut global, mut slabs, depth, restart_index) = decomposition::plan(case, k, opts.restart.as_deref())?;
    let mut rank = Rank::new(&global, &slabs, me, depth);
    let particles_initial = global.particles();
    let t_end = global.case.t_end;
    let eps = 1e-12 * t_end;
    let every = global.case.diagnostics_every.max(1);
    // the schedule of the output times is every rank's; only rank 0 writes
    let mut snapshots = Snapshots::new(&global, &out_dir, restart_index);
    let restart_step = restart_index.map(|_| global.step);
    let mut observers = Vec::new();
    if me == 0 {
        if out_dir.exists() && !out_dir.is_dir() {
            return Err(Error::Input(format!("output.dir = {}: exists and is not a folder", out_dir.display())));
        }
        let header = output::describe::describe(&mut global);
        if !opts.quiet {
            log::info!("{header}");
            log::info!("{k} MPI ranks, slabs along x, halo {depth:.4} m deep");
        }
        std::fs::create_dir_all(snapshots.dir())
            .map_err(|e| Error::Input(format!("output.dir: cannot create {}: {e}", out_dir.display())))?;
        let resolved = crate::case::resolved::resolved_toml(&global.case)?;
        output::write_atomic(&out_dir.join("case.resolved.toml"), resolved.as_bytes())?;
        if let Some(p) = &opts.restart {
            log::info!("restarted from {} at t = {} s, step {}", p.display(), global.t, global.step);
        }
        observers = observers::observers(&global, &out_dir, restart_step, opts.quiet)?;
    }
    let (mut t, mut step, mut last_dt) = (global.t, global.step, 0.0);
    let mut min_dt: Option<f64> = None;
    let mut failure: Option<Error> = None;
    let mut gathered_s = 0.0;
    loop {
        let stable = comm.min(rank.evaluate_and_offer());
        let done = t >= t_end - eps;
        let interrupted =
            comm.any(opts.interrupt.as_ref().is_some_and(|f| f.load(std::sync::atomic::Ordering::Relaxed)));
        let bad = comm.any(rank.sim.check().is_some());
        let due = snapshots.due(t);
        let last = done || interrupted || bad;
        // the owned particles to rank 0 where the serial run's observers or output look
        if last || due || step % every == 0 {
            let out: Vec<Vec<Particle>> =
                (0..k).map(|r| if r == 0 { rank.owned_particles() } else { Vec::new() }).collect();
            let mut got = comm.exchange(&out);
            if me == 0 {
                let tg = Instant::now();
                got.sort_by_key(|p| p.id);
                global.replace_fluid(decomposition::fluid_of(&got));
                (global.t, global.step) = (t, step);
                global.evaluate();
                let reduced = global.reduce();
                let info = StepInfo { dt: last_dt, last, reduced: &reduced };
                for o in observers.iter_mut() {
                    o.state(&global, &info)?;
                }
                if let Some((i, q, v, why)) = global.check() {
                    let path = out_dir.join("failed_state.h5");
                    let written = global.write_snapshot(&path, snapshots.next_index(), "{}").is_ok();
                    failure = Some(Error::Numerical {
                        step,
                        time: t,
                        id: global.fluid.id[i],
                        quantity: q.into(),
                        value: v,
                        why,
                        snapshot: if written {
                            format!("; failing state in {}", path.display())
                        } else {
                            String::new()
                        },
                    });
                }
                gathered_s += tg.elapsed().as_secs_f64();
            }
        }
        if bad {
            failure = failure.or(Some(Error::Numerical {
                step,
                time: t,
                id: 0,
                quantity: "state".into(),
                value: f64::NAN,
                why: "on another rank (see rank 0's message)".into(),
                snapshot: String::new(),
            }));
            break;
        }
        if due || interrupted {
            if me == 0 {
                let path = snapshots.write(&global, &global.run_totals(wall.elapsed().as_secs_f64()))?;
                for o in observers.iter_mut() {
                    o.flush()?;
                }
                if interrupted {
                    failure = Some(Error::Interrupted { step, time: t, snapshot: path.display().to_string() });
                }
            } else {
                snapshots.skip();
            }
            if interrupted {
                failure = failure.or(Some(Error::Interrupted { step, time: t, snapshot: String::new() }));
                break;
            }
        }
        if done {
            break;
        }
        let min_dt = *min_dt.get_or_insert_with(|| global.case.min_dt.unwrap_or(1e-3 * stable));
        if stable.is_nan() || stable < min_dt {
            failure = Some(Error::Numerical {
                step,
                time: t,
                id: 0,
                quantity: "dt".into(),
                value: stable,
                why: format!("stable time step below guard.min_dt = {min_dt:e} s"),
                snapshot: String::new(),
            });
            break;
        }
        let dt = stable.min(snapshots.next_time() - t).min(t_end - t);
        rank.sim.advance(dt);
        (t, step, last_dt) = (t + dt, step + 1, dt);
        // the slabs are cut again when one holds 10 % more than the mean (from the owned
        // counts); then every rank sees every owned position once
        let owned = rank.owned.iter().filter(|&&o| o).count() as f64;
        if comm.max(owned) > 1.1 * particles_initial as f64 / k as f64 {
            let mine: Vec<Particle> = rank.owned_particles();
            let x: Vec<Vec2> = comm.exchange(&vec![mine; k]).iter().map(|p| p.x).collect();
            slabs = crate::decomposition::Slabs::balanced(&x, k, &global.rhs.domain);
        }
        let got = comm.exchange(&rank.outgoing(&slabs, depth));
        rank.incoming(me, got, &slabs, t, step);
    }
    if me != 0 {
        return match failure {
            Some(f) => Err(f),
            None => Ok(None),
        };
    }
    let status = match &failure {
        None => "completed",
        Some(Error::Interrupted { .. }) => "interrupted",
        Some(_) => "failed",
    };
    let run = summary::RunFacts {
        status,
        wall_s: global.prior_wall_s + wall.elapsed().as_secs_f64(),
        particles_initial,
        snapshots: snapshots.count(),
        restart: opts.restart.as_deref(),
        failure: failure.as_ref().map(|f| f.to_string()),
    };
    // the stepping's phases are rank 0's; the output evaluations are in global's own timers
    global.timers = rank.sim.phase_timers();
    let mut summary = summary::summary(&global, &run);
    summary["ranks"] = serde_json::json!(k);
    // rank 0's seconds in the collectives (with its waits for the others) and in the gathered
    // evaluations of the output
    summary["exchange_s"] = serde_json::json!(comm.spent.get());
    summary["gathered_output_s"] = serde_json::json!(gathered_s);
    for o in observers.iter_mut() {
        o.finish(&global, &mut summary)?;
    }
    output::write_atomic(&out_dir.join("summary.json"), serde_json::to_string_pretty(&summary).unwrap().as_bytes())?;
    match failure {
        Some(f) => Err(f),
        None => Ok(Some(RunReport { out_dir, summary })),
    }
}
