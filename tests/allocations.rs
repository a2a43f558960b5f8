//! The right-hand side allocates nothing once its buffers are warm: a counting global allocator
//! around the evaluations of a running simulation, after a few steps of warm-up, for the
//! periodic Taylor–Green case (with IIPS-MLS sharing the neighbour service), the moving box
//! (walls, a moving body) and the impinging jet (inlet buffer, outflow re-layouts, free
//! surface). Everything runs inside one rayon pool, so that the parallel loops are started from
//! a worker thread (a call from outside the pool hands its job to the pool's injector queue,
//! which allocates a block now and then; that is rayon's, not ours).
//!
//! The allocator counts every thread. This file holds one test, so no other test runs beside it.
mod common;
use asphodel::simulation::Simulation;
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicU64, Ordering};

struct Counting;
static ALLOCATIONS: AtomicU64 = AtomicU64::new(0);
static BYTES: AtomicU64 = AtomicU64::new(0);

// SAFETY: forwards every call to the system allocator unchanged; only counts.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        BYTES.fetch_add(l.size() as u64, Ordering::Relaxed);
        unsafe { System.alloc(l) }
    }
    unsafe fn alloc_zeroed(&self, l: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        BYTES.fetch_add(l.size() as u64, Ordering::Relaxed);
        unsafe { System.alloc_zeroed(l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, new: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        BYTES.fetch_add(new as u64, Ordering::Relaxed);
        unsafe { System.realloc(p, l, new) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

/// (allocations, bytes) made by `f`.
fn counted(f: impl FnOnce()) -> (u64, u64) {
    let (a, b) = (ALLOCATIONS.load(Ordering::SeqCst), BYTES.load(Ordering::SeqCst));
    f();
    (ALLOCATIONS.load(Ordering::SeqCst) - a, BYTES.load(Ordering::SeqCst) - b)
}

/// Runs `warm` steps, then `steps` more, counting the allocations of the evaluation that
/// starts each of them (the state's first) and of a second evaluation of the same state after
/// the neighbour candidates are forgotten (so it rebuilds the cell list). Returns the worst
/// count over the evaluations of a state with no more rows than one evaluated before (a state
/// that grew — the jet's inflow — may grow the buffers once), how many of those there were, and
/// the number of cell-list rebuilds they made.
fn worst_evaluation(mut sim: Simulation, warm: usize, steps: usize) -> ((u64, u64), usize, u64) {
    let mut most_rows = 0;
    for _ in 0..warm {
        most_rows = most_rows.max(sim.particles());
        sim.step_once();
    }
    let (mut worst, mut counted_evaluations, mut rebuilds) = ((0, 0), 0, 0);
    for _ in 0..steps {
        for forget in [false, true] {
            if forget {
                sim.rhs.search.invalidate();
            }
            let r0 = sim.rhs.search.rebuilds;
            let c = counted(|| sim.evaluate());
            if sim.particles() <= most_rows {
                worst = worst.max(c);
                counted_evaluations += 1;
                rebuilds += sim.rhs.search.rebuilds - r0;
            }
        }
        most_rows = most_rows.max(sim.particles());
        sim.step_once();
    }
    (worst, counted_evaluations, rebuilds)
}

#[test]
fn evaluations_after_warm_up_allocate_nothing() {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
    let load = |name: &str, o: &[&str]| {
        let o: Vec<String> = o.iter().map(|s| s.to_string()).collect();
        asphodel::case::Case::load(&common::case_path(name), &o).unwrap()
    };
    let cases = [
        ("taylor_green, iips-mls", common::tgv(&["resolution.dx=0.025", "shifting.kind=iips-mls"])),
        ("moving_box", load("moving_box.toml", &["resolution.dx=0.1"])),
        ("impinging_jet", load("impinging_jet.toml", &["resolution.dx=0.2"])),
    ];
    for (name, case) in cases {
        let ((allocs, bytes), evaluations, rebuilds) = pool.install(|| worst_evaluation(Simulation::new(case), 20, 40));
        eprintln!(
            "{name}: {evaluations} evaluations, {rebuilds} with a rebuild; worst {allocs} allocations, {bytes} B"
        );
        assert!(evaluations >= 60 && rebuilds >= 30, "{name}: too few evaluations counted");
        assert_eq!((allocs, bytes), (0, 0), "{name}: an evaluation after warm-up allocated");
    }
}
