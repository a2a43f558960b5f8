//! What this machine gives two cores: three kernels that share nothing, run once on one thread
//! and then once on each of two threads at the same time (the same work per thread), so that
//! the second time over the first is the machine's own 1 → 2 threads efficiency for that kind of
//! work. A parallel code's efficiency measured beside it cannot be expected to exceed it.
//!
//!   cargo run --release --example host_cores [REPEATS]
//!
//! - compute: eight independent chains of square roots and multiply–adds in registers;
//! - cache: a 256 kB array (within one core's L2) updated and summed, over and over;
//! - memory: a 128 MB array (beyond the last-level cache) updated and summed, streamed.
//!
//! Prints the best of REPEATS (default 5) and each repeat's ratio: on a shared virtual machine
//! the other tenants move it from run to run.
use std::hint::black_box;
use std::time::Instant;

fn compute(n: u64, seed: f64) -> f64 {
    let mut a: [f64; 8] = std::array::from_fn(|k| seed + k as f64);
    for _ in 0..n {
        for x in a.iter_mut() {
            *x = (*x * 1.000_000_1 + 0.5).sqrt() + 0.25;
        }
    }
    a.iter().sum()
}

fn sweep(len: usize, n: u64, seed: f64) -> f64 {
    let mut v: Vec<f64> = (0..len).map(|k| k as f64 * seed).collect();
    let mut s = 0.0;
    for _ in 0..n {
        for x in v.iter_mut() {
            *x = *x * 0.999 + 1.0;
            s += *x;
        }
        black_box(&mut v);
    }
    s
}

fn cache(n: u64, seed: f64) -> f64 {
    sweep(32_768, n, seed)
}

fn memory(n: u64, seed: f64) -> f64 {
    sweep(16_000_000, n, seed)
}

/// Seconds for `threads` threads each running `f(n, ·)` at once.
fn time(f: Work, n: u64, threads: usize) -> f64 {
    let t0 = Instant::now();
    let handles: Vec<_> = (0..threads).map(|k| std::thread::spawn(move || f(n, k as f64 + 0.5))).collect();
    let s: f64 = handles.into_iter().map(|h| h.join().unwrap()).sum();
    black_box(s);
    t0.elapsed().as_secs_f64()
}

/// A kernel: `f(n, seed)` does n rounds of its work.
type Work = fn(u64, f64) -> f64;

fn main() {
    let repeats: usize = std::env::args().nth(1).map(|s| s.parse().expect("REPEATS: a count")).unwrap_or(5);
    let kernels: [(&str, Work, u64); 3] =
        [("compute", compute, 60_000_000), ("cache", cache, 12_000), ("memory", memory, 25)];
    for (name, f, n) in kernels {
        let (mut best1, mut best2, mut each) = (f64::MAX, f64::MAX, Vec::new());
        for _ in 0..repeats {
            let (t1, t2) = (time(f, n, 1), time(f, n, 2));
            each.push(format!("{:.0}%", 100.0 * t1 / t2));
            (best1, best2) = (best1.min(t1), best2.min(t2));
        }
        println!(
            "{name:8} 1 thread {best1:.3} s, 2 threads (each the same work) {best2:.3} s: efficiency {:.0} % \
             (best of {repeats}; each repeat {})",
            100.0 * best1 / best2,
            each.join(" ")
        );
    }
}
