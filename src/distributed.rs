//! `asphodel run` over MPI ranks (cargo feature `mpi`; `mpirun -np K asphodel run case.toml`).
//!
//! Every rank steps its part of the decomposition of [`crate::decomposition`] — its block and a
//! halo of the supports one evaluation reads plus the step's travel — with the unchanged
//! engine. Per step the ranks take the smallest offered Δt (an all-reduce, exact) and the
//! interrupt flag (an all-reduce), exchange the ids of the halo's rows with their owners
//! ([`Halo`], one all-to-all), before each Runge–Kutta stage after the first give their halo
//! the owners' stage state (one all-to-all of six words per halo row,
//! [`Simulation::advance_between`](crate::simulation::Simulation::advance_between)), and after
//! the step send each rank the particles it owns and holds next (one all-to-all). Because every
//! owned row reads the same rows in the same order as the serial run, the state is the serial
//! run's to the bit.
//!
//! The observers see every step, as in a serial run, through reductions over the ranks: each
//! rank sums its own rows' part of the diagnostics, the bodies' forces and the jet's plate
//! probes into exact sums ([`Partial`]), one all-reduce merges them, and rank 0 hands the
//! serial run's totals to the serial observers (crate::simulation::Simulation::partial). Only
//! a snapshot and the last state are gathered: the owned particles go to rank 0, which
//! evaluates the gathered state with the serial engine and writes the snapshot and, at the end,
//! the summary. The files are therefore those of a serial run: one HDF5 file per output time,
//! the same `snapshots.xmf`, `diagnostics.csv` and `summary.json` (which adds `ranks`; its
//! `phases` are rank 0's part of the stepping).
//!
//! `--restart` reads the snapshot on every rank, which keeps its rows of it, so a run restarts
//! on any rank count. Walls, bodies and the jet's inlet buffer are held by every rank; the
//! force on a body is summed over the ranks' own fluid rows, and the inflow and outflow
//! counters are settled over the ranks after every step (one all-reduce of the buffer's masses
//! and one exchange of the removals: [`Comm::settle`]). IIPS is split over the ranks
//! ([`Halo`], crate::shifting::across): each rank its rows of S and of MINRES, its halo
//! refreshed from the owners (the inlet buffer's rows too, owned by position), the reductions
//! exact over the ranks, ACS's exchanges with the buffer settled like a step's; the settings
//! crate::decomposition::split_iips names run it on the gathered state, the same on every
//! rank. Either way the result is the serial run's to the bit.

use crate::case::Case;
use crate::decomposition::{self, Blocks, Exchange, Particle, Rank};
use crate::driver::{self, RunOptions, RunReport};
use crate::error::{Error, Result};
use crate::open_boundary::Ledger;
use crate::output::observers::{Snapshots, StepInfo};
use crate::output::summary;
use crate::shifting::across::Across;
use crate::shifting::exact_sum::ExactSum;
use crate::shifting::pass::refresh_state;
use crate::simulation::Partial;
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
    fn all_reduce<T: Equivalence + Default>(&self, x: T, op: SystemOperation) -> T {
        let t = Instant::now();
        let mut y = T::default();
        self.world.all_reduce_into(&x, &mut y, op);
        self.count(t);
        y
    }
    pub fn min(&self, x: f64) -> f64 {
        self.all_reduce(x, SystemOperation::min())
    }
    pub fn max(&self, x: f64) -> f64 {
        self.all_reduce(x, SystemOperation::max())
    }
    pub fn any(&self, b: bool) -> bool {
        self.all_reduce(b as u32, SystemOperation::max()) > 0
    }
    pub fn sum(&self, x: f64) -> f64 {
        self.all_reduce(x, SystemOperation::sum())
    }
    /// The exact totals over the ranks of each rank's `sums` (the same number on every rank).
    pub fn exact_sums(&self, sums: &[ExactSum]) -> Vec<ExactSum> {
        let t = Instant::now();
        let (d, special) = ExactSum::to_words(sums);
        let (mut dt, mut st) = (d.clone(), special.clone());
        self.world.all_reduce_into(&d[..], &mut dt[..], SystemOperation::sum());
        self.world.all_reduce_into(&special[..], &mut st[..], SystemOperation::sum());
        self.count(t);
        ExactSum::from_words(&dt, &st)
    }

    /// Every rank's `part` of the reductions merged: the exact sums added and the maxima taken
    /// on every rank, the fluid near the jet's plate gathered on rank 0.
    pub fn merged(&self, part: Partial) -> Partial {
        let t = Instant::now();
        let mut maxima = part.maxima;
        self.world.all_reduce_into(&part.maxima[..], &mut maxima[..], SystemOperation::max());
        self.count(t);
        let near: Vec<u64> = part.plate.iter().flat_map(|q| q.words()).collect();
        let out: Vec<Vec<u64>> = (0..self.size()).map(|r| if r == 0 { near.clone() } else { Vec::new() }).collect();
        let plate = self.all_to_all(&out).concat().chunks_exact(5).map(crate::plate::NearPlate::from_words).collect();
        Partial { sums: self.exact_sums(&part.sums), maxima, plate }
    }

    /// The step's ledger over all ranks from this rank's share, as
    /// [`crate::decomposition::settle`] makes it: the buffer rows' given masses summed over the
    /// ranks (one of them non-zero per row, so the sum is exact), the removals gathered and put
    /// in id order ([`crate::decomposition::settled`]).
    pub fn settle(&self, share: Ledger) -> Ledger {
        let t = Instant::now();
        let given: Vec<f64> = share.given.iter().map(|&(_, g)| g).collect();
        let mut total = vec![0.0; given.len()];
        self.world.all_reduce_into(&given[..], &mut total[..], SystemOperation::sum());
        self.count(t);
        let zero = Vec2::zeros();
        let mine: Vec<Particle> =
            share.removed.iter().map(|&(_, id, mass)| Particle { id, x: zero, vol: 0.0, mass, mom: zero }).collect();
        let removed = self.exchange(&vec![mine; self.size()]).iter().map(|p| (0, p.id, p.mass)).collect();
        let given = share.given.iter().zip(&total).map(|(&(x, _), &g)| (x, g)).collect();
        decomposition::settled(given, removed, share.converted)
    }
    fn count(&self, since: Instant) {
        self.spent.set(self.spent.get() + since.elapsed().as_secs_f64());
    }
    /// Sends `out[r]` to rank r and returns what every rank sent here, rank by rank.
    pub fn exchange(&self, out: &[Vec<Particle>]) -> Vec<Particle> {
        let words: Vec<Vec<u64>> = out
            .iter()
            .map(|m| {
                let mut w = Vec::with_capacity(m.len() * WORDS);
                m.iter().for_each(|p| pack(p, &mut w));
                w
            })
            .collect();
        self.all_to_all(&words).iter().flat_map(|w| w.chunks_exact(WORDS).map(unpack)).collect()
    }

    /// Sends `out[r]` to rank r and returns what each rank sent here, by rank.
    pub fn all_to_all(&self, out: &[Vec<u64>]) -> Vec<Vec<u64>> {
        let t = Instant::now();
        let send: Vec<u64> = out.concat();
        let counts: Vec<Count> = out.iter().map(|m| m.len() as Count).collect();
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
        let got = rcounts.iter().zip(&rd).map(|(&n, &d)| recv[d as usize..(d + n) as usize].to_vec()).collect();
        self.count(t);
        got
    }
}

/// A rank's halo and who owns it, for the refreshes of the Runge–Kutta stages and of the IIPS
/// pass split over the ranks ([`crate::shifting::across`]: each rank runs it on its rows,
/// assembles and reduces the unknowns it owns, and takes the rest from their owners). A rank's
/// halo rows are owned by the rank whose block holds them, and both sides list the rows they
/// exchange in id order (their rows ascend in id), so a refresh is one all-to-all. Valid until
/// the rows change (the exchange after a step or a pass).
struct Halo<'a, 'b, C: Communicator> {
    comm: &'a Comm<'b, C>,
    owned: Vec<bool>,
    /// For each rank: this rank's owned rows it holds, then the rows this rank holds that it
    /// owns; both in id order.
    send: Vec<Vec<usize>>,
    /// The halo rows by owner, flattened (the order a refresh returns their values in).
    recv: Vec<usize>,
}

impl<'a, 'b, C: Communicator> Halo<'a, 'b, C> {
    /// The exchange lists of `rank`'s rows (one all-to-all of the halo's ids).
    /// The inlet buffer's rows, which every rank holds, are owned by position like the free
    /// rows, so that ACS's exchanges with them are the owner's.
    fn new(comm: &'a Comm<'b, C>, rank: &Rank, blocks: &Blocks) -> Self {
        let (k, n_free) = (comm.size(), rank.sim.n_free());
        let n_fluid = rank.sim.rhs.layout.n_fluid;
        let (x, id) = (&rank.sim.fluid.state.x, &rank.sim.fluid.id);
        let owned: Vec<bool> = (0..n_fluid).map(|i| rank.owns(i, blocks)).collect();
        let mut recv = vec![Vec::new(); k];
        for i in (0..n_fluid).filter(|&i| !owned[i]) {
            recv[blocks.owner(x[i])].push(i);
        }
        let asks: Vec<Vec<u64>> = recv.iter().map(|rows| rows.iter().map(|&i| id[i]).collect()).collect();
        // the free rows ascend in id; the buffer's few rows are searched
        let row_of =
            |want: &u64| id[..n_free].binary_search(want).ok().or_else(|| (n_free..n_fluid).find(|&i| id[i] == *want));
        let send = comm
            .all_to_all(&asks)
            .iter()
            .map(|ids| {
                ids.iter()
                    .map(|want| {
                        let i = row_of(want).expect("a halo row's owner holds it");
                        assert!(owned[i], "particle {want} asked of a rank that does not own it");
                        i
                    })
                    .collect()
            })
            .collect();
        let recv = recv.into_iter().flatten().collect();
        Halo { comm, owned, send, recv }
    }
}

impl<C: Communicator> Across for Halo<'_, '_, C> {
    fn owned(&self) -> Option<&[bool]> {
        Some(&self.owned)
    }
    fn max(&self, x: f64) -> f64 {
        self.comm.max(x)
    }
    fn sum(&self, s: ExactSum) -> ExactSum {
        self.comm.exact_sums(&[s]).pop().expect("one sum")
    }
    fn count(&self, n: u64) -> u64 {
        self.comm.all_reduce(n, SystemOperation::sum())
    }
    fn refresh_rows(&self, width: usize, pack: &dyn Fn(usize, &mut [f64])) -> (&[usize], Vec<f64>) {
        let mut buf = vec![0.0; width];
        let out: Vec<Vec<u64>> = self
            .send
            .iter()
            .map(|rows| {
                let mut w = Vec::with_capacity(rows.len() * width);
                for &i in rows {
                    pack(i, &mut buf);
                    w.extend(buf.iter().map(|v| v.to_bits()));
                }
                w
            })
            .collect();
        let got = self.comm.all_to_all(&out);
        let vals: Vec<f64> = got.iter().flatten().map(|&b| f64::from_bits(b)).collect();
        debug_assert_eq!(self.recv.len() * width, vals.len());
        (&self.recv, vals)
    }
}

/// How many times an IIPS pass runs again on a deeper halo before it goes on with a warning.
const MAX_PASS_RETRIES: usize = 3;

/// The halo of the IIPS passes split over the ranks: as deep as the step's, deepened when a
/// pass moves particles further than its room ([`split_pass`]), and how much of its room the
/// passes have used (for the summary).
struct PassHalo {
    /// The step's halo depth [m].
    step: f64,
    /// The passes' [m] (≥ `step`; kept once deepened).
    depth: f64,
    /// Passes run again on a deeper halo.
    retries: u64,
    /// The largest 2 × excursion / room of the passes that stood.
    used: f64,
}

/// The IIPS pass split over the ranks, on the halo of `halo`. When the pass moves particles
/// further than that halo's room ([`decomposition::pass_room`]: an owned row may then have
/// missed a particle from beyond the halo), every rank goes back to its rows before the pass,
/// takes a halo deep enough for that excursion ([`decomposition::pass_depth`]) and runs the
/// pass again: the same pass from the same start, so the serial run's result to the bit. The
/// deeper halo is kept for the later passes.
fn split_pass<C: Communicator>(
    comm: &Comm<'_, C>,
    rank: &mut Rank,
    blocks: &Blocks,
    halo: &mut PassHalo,
) -> Option<crate::shifting::pass::Activation> {
    let support = crate::kernel::Kernel::support(&rank.sim.rhs.kernel);
    // a test hook (tests/mpi.rs): the room of a pass on the step's halo taken as at most this
    // many metres, so that the pass runs again on a deeper one
    let forced_room =
        std::env::var("ASPHODEL_TEST_PASS_ROOM").ok().and_then(|v| v.parse().ok()).unwrap_or(f64::INFINITY);
    let start = rank.pass_start();
    for attempt in 0.. {
        if halo.depth > halo.step {
            let got = comm.exchange(&rank.outgoing(blocks, halo.depth));
            rank.incoming(got, blocks);
            rank.sim.evaluate();
        }
        let across = Halo::new(comm, rank, blocks);
        let act = rank.sim.regularise_across(&across);
        let excursion = act.as_ref().map_or(0.0, |a| a.report.max_excursion);
        let mut room = decomposition::pass_room(halo.depth, support);
        if halo.depth == halo.step {
            room = room.min(forced_room);
        }
        let step = rank.sim.step;
        if 2.0 * excursion <= room || attempt == MAX_PASS_RETRIES {
            if 2.0 * excursion > room && comm.rank() == 0 {
                log::warn!(
                    "step {step}: IIPS moved a particle by up to {excursion:.3e} m, more than half the \
                     room of its halo ({room:.3e} m) after {MAX_PASS_RETRIES} deeper halos: rows near \
                     the block edges may have missed a neighbour, and the run may leave the serial \
                     run's bits"
                );
            }
            halo.used = halo.used.max(2.0 * excursion / room);
            return act;
        }
        halo.retries += 1;
        halo.depth = decomposition::pass_depth(support, excursion).max(1.5 * halo.depth);
        if comm.rank() == 0 {
            log::info!(
                "step {step}: IIPS moved a particle by up to {excursion:.3e} m, more than half the room \
                 of its halo ({room:.3e} m); it runs again from its start on a halo {:.4} m deep \
                 (kept for the later passes)",
                halo.depth
            );
        }
        rank.back_to(&start, blocks);
    }
    unreachable!()
}

/// Runs `case` over the ranks of `world` with the serial run's output, written by rank 0 through
/// the serial driver's pieces. A failure of rank 0's output ends every rank (a rank alone would
/// wait for the others in the next collective).
pub fn run<C: Communicator>(case: Case, opts: &RunOptions, world: &C) -> Result<Option<RunReport>> {
    let wall = Instant::now();
    let comm = Comm { world, spent: std::cell::Cell::new(0.0) };
    let (k, me) = (comm.size(), comm.rank());
    let out_dir = case.output_dir.clone();
    driver::check_out_dir(&out_dir)?;
    // every rank reads the restart snapshot and keeps its rows of it
    let (mut global, mut blocks, depth, restart_index) =
        decomposition::plan(case, k, opts.restart.as_deref(), Exchange::PerStage)?;
    let mut rank = Rank::new(&global, &blocks, me, depth);
    let particles_initial = global.particles();
    let t_end = global.case.t_end;
    let eps = 1e-12 * t_end;
    // the schedule of the output times is every rank's; only rank 0 writes
    let mut snapshots = Snapshots::new(&global, &out_dir, restart_index);
    let restart_step = restart_index.map(|_| global.step);
    let mut observers = Vec::new();
    let started = match me {
        0 => driver::start_output(&mut global, &snapshots, opts, restart_step).map(|o| observers = o),
        _ => Ok(()),
    };
    if comm.any(started.is_err()) {
        started?;
        return Err(Error::Input("rank 0 could not start the output (see its message)".into()));
    }
    // IIPS split over the ranks where the pass allows it (crate::decomposition::split_iips)
    let split = decomposition::split_iips(&global);
    if split {
        rank.keep_pass(&global);
    }
    if me == 0 && !opts.quiet {
        let how = if split { "split over the ranks" } else { "on the gathered state" };
        let iips = if global.shifting.is_some() { format!(", IIPS {how}") } else { String::new() };
        log::info!("{k} MPI ranks, decomposition: {}, halo {depth:.4} m deep{iips}", blocks.kind());
    }
    let mut last_dt = 0.0;
    let mut min_dt: Option<f64> = None;
    let mut failure: Option<Error> = None;
    let mut gathered_s = 0.0;
    // the halo of the IIPS passes, deepened when a pass moves particles further than its room
    let mut pass_halo = PassHalo { step: depth, depth, retries: 0, used: 0.0 };
    loop {
        rank.sim.evaluate();
        // IIPS split over the ranks, or on the gathered state (crate::decomposition)
        let mut activation = Ok(());
        let due = decomposition::iips_due(&global, comm.max(rank.iips_level()), rank.sim.step);
        if due && split {
            let act = split_pass(&comm, &mut rank, &blocks, &mut pass_halo);
            // ACS's exchanges with the inlet buffer, booked as the serial run books them
            if let Some(share) = rank.ledger_share(&blocks) {
                rank.book(&comm.settle(share));
            }
            // the particles IIPS moved go to the ranks that own and hold them now
            let got = comm.exchange(&rank.outgoing(&blocks, depth));
            rank.incoming(got, &blocks);
            rank.sim.evaluate();
            if let (0, Some(act)) = (me, act) {
                global.record_activation(&rank.sim, act.step);
                activation = observers.iter_mut().try_for_each(|o| o.activation(&global, &act));
            }
        } else if due {
            let all = comm.exchange(&vec![rank.owned_particles(); k]);
            let act = decomposition::regularise_global(&mut global, all, &rank.sim);
            rank.take_from(&global, &blocks, depth);
            if let (0, Some(act)) = (me, act) {
                activation = observers.iter_mut().try_for_each(|o| o.activation(&global, &act));
            }
        }
        if comm.any(activation.is_err()) {
            activation?;
            failure = Some(Error::Input("rank 0's output failed (see its message)".into()));
            break;
        }
        let stable = comm.min(rank.offer());
        let (t, step) = (rank.sim.t, rank.sim.step);
        let done = t >= t_end - eps;
        let interrupted =
            comm.any(opts.interrupt.as_ref().is_some_and(|f| f.load(std::sync::atomic::Ordering::Relaxed)));
        let bad = comm.any(rank.sim.check().is_some());
        let due = snapshots.due(t);
        let last = done || interrupted || bad;
        // the observers' reductions over the ranks' own rows, merged on every rank (exact; a
        // wall's pairs with the inlet buffer's rows are counted by their owner by position)
        let mut merged = comm.merged(rank.sim.partial(&|i| rank.owns(i, &blocks)));
        // rank 0's part: the observers at every step, as the serial run's; the whole state
        // gathered for a snapshot and at the end
        let mut output = || -> Result<()> {
            if last || due {
                let out: Vec<Vec<Particle>> =
                    (0..k).map(|r| if r == 0 { rank.owned_particles() } else { Vec::new() }).collect();
                let mut got = comm.exchange(&out);
                if me == 0 {
                    let tg = Instant::now();
                    got.sort_by_key(|p| p.id);
                    global.assemble(decomposition::fluid_of(&got), &rank.sim);
                    global.set_clock(t, step);
                    global.evaluate();
                    if let Some(b) = global.check() {
                        failure = Some(driver::state_failure(&global, b, snapshots.next_index(), "{}"));
                    }
                    gathered_s += tg.elapsed().as_secs_f64();
                }
            }
            if me == 0 {
                global.set_clock(t, step);
                let reduced = merged.finish(&global);
                let info = StepInfo { dt: last_dt, last, reduced: &reduced };
                for o in observers.iter_mut() {
                    o.state(&global, &info)?;
                }
            }
            if (due || interrupted) && !bad {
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
            }
            Ok(())
        };
        let written = output();
        if comm.any(written.is_err()) {
            written?;
            failure = Some(Error::Input("rank 0's output failed (see its message)".into()));
            break;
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
        if interrupted {
            failure = failure.or(Some(Error::Interrupted { step, time: t, snapshot: String::new() }));
            break;
        }
        if done {
            break;
        }
        failure = driver::dt_failure(&global.case, stable, &mut min_dt, (step, t, 0));
        if failure.is_some() {
            break;
        }
        let dt = stable.min(snapshots.next_time() - t).min(t_end - t);
        // the halo's stage state from its owners before each stage (the halo is one
        // evaluation's reach deep, crate::decomposition::halo_depth)
        let halo = Halo::new(&comm, &rank, &blocks);
        let advanced = rank.advance(dt, &blocks, &mut |s| refresh_state(&halo, s));
        if let Some(share) = advanced {
            let settled = comm.settle(share);
            rank.book(&settled);
        }
        last_dt = dt;
        // the blocks are cut again when one holds 10 % more than the mean (from the owned
        // counts); then every rank sees every owned position once
        let owned = rank.owned.iter().filter(|&&o| o).count() as f64;
        // (as Blocks::imbalance counts it)
        if comm.max(owned) * k as f64 / comm.sum(owned).max(1.0) > 1.1 {
            let mine: Vec<Particle> = rank.owned_particles();
            let x: Vec<Vec2> = comm.exchange(&vec![mine; k]).iter().map(|p| p.x).collect();
            blocks = crate::decomposition::Blocks::balanced(&x, k, &global.rhs.domain, depth);
        }
        let got = comm.exchange(&rank.outgoing(&blocks, depth));
        rank.incoming(got, &blocks);
    }
    // the rows all ranks hold over the rows they own, at the end (the halo's overhead + 1)
    let (held, owned) = rank.held_and_owned();
    let held_over_owned = comm.sum(held as f64) / comm.sum(owned as f64).max(1.0);
    if me != 0 {
        return match failure {
            Some(f) => Err(f),
            None => Ok(None),
        };
    }
    let run = summary::RunFacts {
        status: "",
        wall_s: global.prior_wall_s + wall.elapsed().as_secs_f64(),
        particles_initial,
        snapshots: snapshots.count(),
        restart: opts.restart.as_deref(),
        failure: None,
    };
    // the stepping's phases and neighbour rebuilds are rank 0's, plus the IIPS phases of
    // global's pass (global's right-hand side keeps the times of its own evaluations)
    let mut timers = rank.sim.phase_timers();
    timers.merge(&global.timers);
    global.timers = timers;
    global.rhs.search.rebuilds = rank.sim.rhs.search.rebuilds;
    // rank 0's seconds in the collectives (with its waits for the others) and in the gathered
    // evaluations of the output
    let iips_over_ranks = match (&global.shifting, split) {
        (None, _) => serde_json::Value::Null,
        (Some(_), true) => "split".into(),
        (Some(_), false) => "gathered".into(),
    };
    let extra = [
        ("ranks", serde_json::json!(k)),
        ("decomposition", serde_json::json!(blocks.kind())),
        ("halo_depth_m", serde_json::json!(depth)),
        ("held_over_owned", serde_json::json!(held_over_owned)),
        ("iips_over_ranks", iips_over_ranks),
        ("iips_pass_halo_depth_m", serde_json::json!(pass_halo.depth)),
        ("iips_pass_retries", serde_json::json!(pass_halo.retries)),
        ("iips_pass_room_used", serde_json::json!(pass_halo.used)),
        ("exchange_s", serde_json::json!(comm.spent.get())),
        ("gathered_output_s", serde_json::json!(gathered_s)),
    ];
    driver::finish(&global, run, failure, &mut observers, &extra).map(Some)
}
