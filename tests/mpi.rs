//! `mpirun -np K asphodel run` against the serial run of the same build (cargo feature `mpi`;
//! run by the README's test command as `cargo test --release --features mpi --test mpi`).
//!
//! Taylor–Green at Δ/L = 0.00625 (25 600 particles: 2 and 3 ranks each hold 62 % and 45 % of
//! them, so the halo's edge is inside the box; its rows take their owners' state before each
//! Runge–Kutta stage), explicit shifting, 41 steps with a snapshot in between:
//! every rank's owned rows read the rows the serial run reads, in the same order, so the
//! tolerance is zero — the snapshots' state and ids, every diagnostics row and every summary
//! value except the wall-clock and performance counters must be identical to the bit; so must a
//! run interrupted on 2 ranks and restarted from its snapshot on 3, the moving square (walls
//! and a moving body) and the impinging jet (inflow, outflow, a free surface) on 2 and 3 ranks.
//! The
//! ranks are oversubscribed on a 2-core machine; OpenMPI refuses root unless told it is allowed
//! (CI runs as root).
#![cfg(feature = "mpi")]
mod common;
use asphodel::output::snapshot;
use std::path::Path;
use std::process::Command;

const BIN: &str = env!("CARGO_BIN_EXE_asphodel");

fn run(np: Option<usize>, out: &Path, extra: &[&str]) {
    let tg = ["resolution.dx=0.00625", "shifting.kind=explicit", "time.t_end=0.01", "output.dt=0.005"];
    run_case("taylor_green.toml", &[&tg[..], extra].concat(), np, out);
}

/// `asphodel run CASE --set SETS…` on one thread per rank, under `mpirun -np` when `np` is given.
fn run_case(case: &str, sets: &[&str], np: Option<usize>, out: &Path) {
    run_from(case, sets, np, out, None, &[])
}

/// [`run_case`], restarted from `restart` when given, with the environment variables `envs`.
fn run_from(case: &str, sets: &[&str], np: Option<usize>, out: &Path, restart: Option<&Path>, envs: &[(&str, &str)]) {
    let case = common::case_path(case);
    let mut args: Vec<String> = vec![BIN.into(), "-q".into(), "run".into(), case.display().to_string()];
    for s in sets {
        args.extend(["--set".into(), s.to_string()]);
    }
    args.extend(["--threads".into(), "1".into(), "--out".into(), out.display().to_string()]);
    if let Some(r) = restart {
        args.extend(["--restart".into(), r.display().to_string()]);
    }
    let mut cmd = match np {
        Some(n) => {
            let mut c = Command::new("mpirun");
            c.args(["--oversubscribe", "-np", &n.to_string()]).args(&args);
            c
        }
        None => {
            let mut c = Command::new(&args[0]);
            c.args(&args[1..]);
            c
        }
    };
    let st = cmd
        .envs(envs.iter().copied())
        .env("OMPI_ALLOW_RUN_AS_ROOT", "1")
        .env("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1")
        .status()
        .expect("mpirun runs (OpenMPI: scripts/deps.sh)");
    assert!(st.success(), "{cmd:?} failed: {st}");
}

/// The summary without what the clock and the machine decide.
fn summary(dir: &Path) -> serde_json::Value {
    let mut s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    let o = s.as_object_mut().unwrap();
    for k in [
        "wall_time_s",
        "particle_steps_per_s",
        "phases",
        "neighbour_rebuilds",
        "ranks",
        "halo_depth_m",
        "decomposition",
        "held_over_owned",
        "iips_over_ranks",
        "iips_pass_halo_depth_m",
        "iips_pass_retries",
        "iips_pass_room_used",
        "exchange_s",
        "gathered_output_s",
        "git_commit",
    ] {
        o.remove(k);
    }
    if let Some(i) = o.get_mut("iips").and_then(|v| v.as_object_mut()) {
        for k in ["t_assemble", "t_solve", "t_update", "share_of_wall_time"] {
            i.remove(k);
        }
    }
    s
}

fn same_run(a: &Path, b: &Path, what: &str) {
    assert_eq!(summary(a), summary(b), "{what}: summary.json differs");
    // iips.csv less its last three columns, wall times
    let csv = |d: &Path, f: &str| {
        let text = std::fs::read_to_string(d.join(f)).ok()?;
        Some(match f {
            "iips.csv" => text.lines().map(|l| l.rsplitn(4, ',').last().unwrap().to_string() + "\n").collect(),
            _ => text,
        })
    };
    assert!(csv(a, "diagnostics.csv").is_some(), "{what}: no diagnostics.csv");
    // every CSV of the serial run (diagnostics, forces, the jet's stagnation and plate pressure)
    for e in std::fs::read_dir(a).unwrap() {
        let f = e.unwrap().file_name().into_string().unwrap();
        if f.ends_with(".csv") {
            assert_eq!(csv(a, &f), csv(b, &f), "{what}: {f} differs");
        }
    }
    let snaps: Vec<_> = std::fs::read_dir(a.join("snapshots")).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert!(snaps.len() >= 3, "{what}: {} snapshots", snaps.len());
    for name in snaps {
        let (p, q) = (
            snapshot::read(&a.join("snapshots").join(&name)).unwrap(),
            snapshot::read(&b.join("snapshots").join(&name)).unwrap(),
        );
        let bits = |r: &snapshot::ReadBack| -> Vec<u64> {
            let mut v = r.id.clone();
            for i in 0..r.id.len() {
                v.extend(
                    [r.position[i][0], r.position[i][1], r.volume[i], r.mass[i], r.momentum[i][0], r.momentum[i][1]]
                        .map(f64::to_bits),
                );
            }
            v.extend([r.time.to_bits(), r.step]);
            v.extend(r.open_flow.iter().flatten().map(|f| f.to_bits()));
            v
        };
        assert!(bits(&p) == bits(&q), "{what}: {name:?} differs");
    }
    let xmf = |d: &Path| std::fs::read_to_string(d.join("snapshots.xmf")).unwrap();
    assert_eq!(xmf(a), xmf(b), "{what}: snapshots.xmf differs");
}

#[test]
fn two_and_three_ranks_equal_the_serial_run_to_the_bit() {
    let tmp = tempfile::tempdir().unwrap();
    let serial = tmp.path().join("serial");
    run(None, &serial, &[]);
    for np in [2, 3] {
        let d = tmp.path().join(format!("np{np}"));
        run(Some(np), &d, &[]);
        same_run(&serial, &d, &format!("{np} ranks"));
        let s: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(d.join("summary.json")).unwrap()).unwrap();
        assert_eq!(s["ranks"], np, "the summary names the rank count");
        // the halo of one evaluation (two supports, 0.0375 L, and the step's travel, 0.0225 L:
        // 0.06 L) about blocks of L/np: the ranks hold 1 + 2·0.06·np of the particles
        // (1.24, 1.36; a halo for the whole step, 0.135 L, would hold 1.54 and 1.81), so the
        // halo's edge is inside the box and its rows take their owners' stage state
        let held = s["held_over_owned"].as_f64().unwrap();
        let model = 1.0 + 2.0 * s["halo_depth_m"].as_f64().unwrap() * np as f64;
        assert!((held - model).abs() < 0.02, "{np} ranks hold {held} × the particles, the model {model}");
        assert!(held < 1.0 + 0.15 * np as f64, "{np} ranks hold {held} × the particles: a halo for the whole step?");
    }
}

/// `case` with `sets` serially, then on 2 and 3 ranks, each the serial run to the bit
/// ([`same_run`]); `check(serial run's folder)` first makes sure the run tests what it says.
fn agrees_on_two_and_three_ranks(case: &str, sets: &[&str], what: &str, check: impl Fn(&Path)) {
    let tmp = tempfile::tempdir().unwrap();
    let serial = tmp.path().join("serial");
    run_case(case, sets, None, &serial);
    check(&serial);
    for np in [2, 3] {
        let d = tmp.path().join(format!("np{np}"));
        run_case(case, sets, Some(np), &d);
        same_run(&serial, &d, &format!("{what}, {np} ranks"));
        let s: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(d.join("summary.json")).unwrap()).unwrap();
        if summary(&serial).get("iips").is_some_and(|v| !v.is_null()) {
            assert_eq!(s["iips_over_ranks"], "split", "{what}: IIPS ran split over the ranks");
        }
    }
}

/// Walls and a moving body (every rank holds them all): the moving square at Δ/L = 0.1 to
/// t = 1 s (4 900 fluid particles, 206 steps; the square travels 0.47 m and reaches U),
/// explicit shifting, with its force history in forces.csv and C_D in the summary.
#[test]
fn the_moving_square_on_two_and_three_ranks_equals_the_serial_run_to_the_bit() {
    let sets = ["resolution.dx=0.1", "shifting.kind=explicit", "time.t_end=1.0", "output.dt=0.5"];
    agrees_on_two_and_three_ranks("moving_box.toml", &sets, "moving square", |d| {
        assert!(d.join("forces.csv").exists(), "the serial run wrote no forces.csv");
    });
}

/// Inflow and outflow (every rank holds the inlet buffer; the counters are settled over the
/// ranks after every step): the impinging jet at H/Δ = 5 to tU/L = 3 (t = 0.15 s, 1 284 steps,
/// 750 particles converted from the buffer and created, 126 removed at the outlet since
/// t ≈ 0.1 s), with the case's IIPS-ACS split over the ranks (327 activations; the buffer's
/// rows are owned by position, and ACS's exchanges with them settled over the ranks), its
/// stagnation and plate-pressure files and the mass balance in the summary.
#[test]
fn the_jet_on_two_and_three_ranks_equals_the_serial_run_to_the_bit() {
    let sets = ["resolution.dx=0.2", "shifting.kind=iips-acs", "time.t_end=0.15", "output.dt=0.05"];
    agrees_on_two_and_three_ranks("impinging_jet.toml", &sets, "jet", |d| {
        let s = summary(d);
        let removed = &s["open_boundaries"]["removed"];
        assert!(removed.as_u64().is_some_and(|r| r > 0), "the serial jet removed {removed} particles");
        let acts = &s["iips"]["activations"];
        assert!(acts.as_u64().is_some_and(|a| a > 0), "the serial jet had {acts} IIPS activations");
    });
}

/// An IIPS pass that moved particles further than its halo's room runs again from its start
/// on a deeper halo (crate::distributed's `split_pass`): the jet of the test above on 2 ranks,
/// where a test hook (`ASPHODEL_TEST_PASS_ROOM`) makes the first pass on the step's halo fail
/// the room check (its real room, two supports and the step's travel, 1.44 m = 7.2 Δ here, is
/// far from reached). Going
/// back must restore every row, the buffer, the open-boundary counters and the IIPS totals,
/// and the pass again on the deeper halo must be the serial pass: the serial run to the bit.
#[test]
fn an_iips_pass_run_again_on_a_deeper_halo_is_the_serial_pass() {
    let sets = ["resolution.dx=0.2", "shifting.kind=iips-acs", "time.t_end=0.05", "output.dt=0.02"];
    let tmp = tempfile::tempdir().unwrap();
    let (serial, np2) = (tmp.path().join("serial"), tmp.path().join("np2"));
    run_case("impinging_jet.toml", &sets, None, &serial);
    run_from("impinging_jet.toml", &sets, Some(2), &np2, None, &[("ASPHODEL_TEST_PASS_ROOM", "1e-9")]);
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(np2.join("summary.json")).unwrap()).unwrap();
    assert!(summary(&serial)["iips"]["activations"].as_u64().unwrap() > 1, "the jet had no activations");
    // the first activation ran again; the later ones start on the deeper halo it left
    assert_eq!(s["iips_pass_retries"], 1, "passes run again");
    let (pass, step) = (s["iips_pass_halo_depth_m"].as_f64().unwrap(), s["halo_depth_m"].as_f64().unwrap());
    assert!(pass >= 1.5 * step, "the pass's halo {pass} m against the step's {step} m");
    same_run(&serial, &np2, "jet, 2 ranks, the first pass run again");
}

#[test]
fn a_restart_on_another_rank_count_continues_the_serial_run() {
    let tg = ["resolution.dx=0.00625", "shifting.kind=explicit", "output.dt=0.005"];
    restart_on_three_ranks_continues(&tg, ("time.t_end=0.005", "time.t_end=0.01"), "explicit");
}

/// The same with IIPS split over the ranks: Taylor–Green at Δ/L = 0.0125, IIPS-ACS, t = 0.05 s
/// on 2 ranks, then from that snapshot to t = 0.1 s on 3 (the IIPS totals carried through).
#[test]
fn a_restart_on_another_rank_count_continues_the_serial_iips_run() {
    let tg = ["resolution.dx=0.0125", "shifting.kind=iips-acs", "output.dt=0.05"];
    restart_on_three_ranks_continues(&tg, ("time.t_end=0.05", "time.t_end=0.1"), "IIPS-ACS");
}

/// Taylor–Green with `sets` serially to `t_end`, and to `t_half` on 2 ranks and from its
/// snapshot there on 3, in one folder: the summary, every diagnostics row and the last
/// snapshot equal the uninterrupted serial run's to the bit.
fn restart_on_three_ranks_continues(sets: &[&str], (t_half, t_end): (&str, &str), what: &str) {
    let tmp = tempfile::tempdir().unwrap();
    let serial = tmp.path().join("serial");
    run_case("taylor_green.toml", &[sets, &[t_end]].concat(), None, &serial);
    let d = tmp.path().join("np2_np3");
    run_case("taylor_green.toml", &[sets, &[t_half]].concat(), Some(2), &d);
    let snap = d.join("snapshots").join("snap_000001.h5");
    run_from("taylor_green.toml", &[sets, &[t_end]].concat(), Some(3), &d, Some(&snap), &[]);
    let mut a = summary(&serial);
    let mut b = summary(&d);
    for s in [&mut a, &mut b] {
        let o = s.as_object_mut().unwrap();
        o.remove("restart");
        o.remove("wall_time_before_restart_s");
    }
    assert_eq!(a, b, "{what}: the restarted run's summary differs from the uninterrupted one");
    // every row, except that the restart's first row has no step before it (dt = 0), as in a
    // serial restart
    let restart_step = snapshot::read(&snap).unwrap().step.to_string();
    let csv = |d: &Path| -> Vec<String> {
        let text = std::fs::read_to_string(d.join("diagnostics.csv")).unwrap();
        text.lines()
            .map(|l| {
                let mut f: Vec<&str> = l.split(',').collect();
                if f[2] == restart_step {
                    f[1] = "";
                }
                f.join(",")
            })
            .collect()
    };
    assert_eq!(csv(&serial), csv(&d), "{what}: diagnostics.csv differs");
    let last = |d: &Path| snapshot::read(&d.join("snapshots").join("snap_000002.h5")).unwrap();
    let (p, q) = (last(&serial), last(&d));
    assert!(
        p.position == q.position && p.mass == q.mass && p.momentum == q.momentum && p.volume == q.volume,
        "{what}: the last snapshot differs"
    );
    assert_eq!(p.id, q.id);
}

#[test]
fn one_rank_under_mpirun_is_the_serial_run() {
    let tmp = tempfile::tempdir().unwrap();
    let (serial, one) = (tmp.path().join("serial"), tmp.path().join("np1"));
    run(None, &serial, &[]);
    run(Some(1), &one, &[]);
    same_run(&serial, &one, "1 rank");
}

/// IIPS split over the ranks (every rank its rows of S, its part of MINRES and of the field
/// update, the reductions exact over the ranks): Taylor–Green at Δ/L = 0.0125 (6 400 particles;
/// the halo's edge is inside the box on 2 and 3 ranks), IIPS-ACS to t = 0.1 s (102 steps, the
/// first activations of 1–10 outer iterations, two rounds and up to 6 ACS sub-steps), with its
/// iips.csv (less the wall-time columns) and the summary's IIPS counters.
#[test]
fn iips_split_over_two_and_three_ranks_equals_the_serial_run_to_the_bit() {
    let sets = ["resolution.dx=0.0125", "shifting.kind=iips-acs", "time.t_end=0.1", "output.dt=0.05"];
    agrees_on_two_and_three_ranks("taylor_green.toml", &sets, "IIPS", |d| {
        let acts = &summary(d)["iips"]["activations"];
        assert!(acts.as_u64().is_some_and(|a| a >= 10), "the serial run made {acts} activations");
    });
}

/// Localised IIPS split over the ranks (each rank marks the seeds and grows the rings on its
/// rows, its halo taking the owners' marks between the rings): the moving square at Δ/L = 0.1
/// to t = 1 s, IIPS-ACS with `shifting.localise`, the unknowns a part of the fluid.
#[test]
fn localised_iips_split_over_two_and_three_ranks_equals_the_serial_run_to_the_bit() {
    let sets =
        ["resolution.dx=0.1", "shifting.kind=iips-acs", "shifting.localise=true", "time.t_end=1.0", "output.dt=0.5"];
    agrees_on_two_and_three_ranks("moving_box.toml", &sets, "localised IIPS-ACS, moving square", |d| {
        let iips = &summary(d)["iips"];
        assert!(iips["activations"].as_u64().is_some_and(|a| a > 0), "the serial run made no activations");
        let (unknowns, eligible) = (iips["unknowns"].as_u64().unwrap(), iips["eligible"].as_u64().unwrap());
        assert!(unknowns < eligible / 2, "not localised: {unknowns} unknowns of {eligible} eligible");
    });
}

/// IIPS-MLS split over the ranks with walls and a moving body: the moving square at Δ/L = 0.1
/// to t = 1 s (10 activations), the MLS fit and its volume line on each rank's rows.
#[test]
fn iips_mls_with_walls_split_over_two_and_three_ranks_equals_the_serial_run_to_the_bit() {
    let sets = ["resolution.dx=0.1", "shifting.kind=iips-mls", "time.t_end=1.0", "output.dt=0.5"];
    agrees_on_two_and_three_ranks("moving_box.toml", &sets, "IIPS-MLS, moving square", |d| {
        let acts = &summary(d)["iips"]["activations"];
        assert!(acts.as_u64().is_some_and(|a| a > 0), "the serial run made {acts} activations");
    });
}
