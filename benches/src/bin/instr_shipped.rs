//! Instruction-count harness on the shipped policies, for the guard in `benches/guard.sh` and the
//! robots' growth table of `benches/growth.sh`: `instr_shipped OP POLICY ITERS [KERNELS]` runs OP
//! ITERS times on the shipped blob POLICY (every case the firmware check embeds: `half_cheetah`,
//! `walker2d`, `fetch_reach`, `ant`, `go1`, `panda` and their `.f16` / `.int8` twins, each at
//! the check's capacities for its robot) over its 32 recorded observations (`firmware/data/`, the
//! same inputs the Cortex-M4F guard counts), after one untimed set-up. OP: `load` | `act` |
//! `relevance_eps` (at the ε the blob carries) | `relevance_zplus` | `assess` (one
//! `Policy::assess` query with the accumulated relevance of the 32 steps, cycling through the
//! table's faults, each at its measured strength and at 0.8 × it: lookup, interpolation, drift)
//! | `detect` (one `Detector::step` on the recorded observation and the action the policy took
//! on it: residual, CUSUMs, isolation, mode estimates, status) | `dims` (prints `nodes edges
//! actions observations components`, counts nothing). KERNELS `avx2` counts `act` and relevance
//! on the AVX2 build of the float passes instead of the portable one (the default here, so that
//! the guard's baseline is the SSE2 code whatever CPU it runs on).
use gnrel_firmware_check::{ANT_DETECTOR_OBS, ANTS, ARMS, CASES, Case, DETECTOR_OBS, GO1_DETECTOR_OBS, GO1S, PANDAS, Work};
use gnrel_runtime::{Kernels, Policy, Rule};
use std::hint::black_box;

const USAGE: &str = "usage: instr_shipped load|act|relevance_eps|relevance_zplus|assess|detect|dims POLICY ITERS [portable|avx2]";

fn exit_usage() -> ! {
    eprintln!("{USAGE}");
    std::process::exit(2);
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let (Some(op), Some(name), Some(iters)) = (args.get(1), args.get(2), args.get(3).and_then(|s| s.parse::<usize>().ok())) else {
        exit_usage()
    };
    let kernels = match args.get(4).map(String::as_str) {
        None | Some("portable") => Kernels::Portable,
        Some("avx2") => Kernels::Avx2,
        Some(_) => exit_usage(),
    };
    let find = |cases: &'static [Case]| cases.iter().find(|c| c.name == name);
    let sink = if let Some(c) = find(&CASES) {
        run::<8, 7, 32, 6, 6, DETECTOR_OBS>(c, op, iters, kernels)
    } else if let Some(c) = find(&ARMS) {
        run::<32, 31, 32, 6, 7, DETECTOR_OBS>(c, op, iters, kernels)
    } else if let Some(c) = find(&ANTS) {
        run::<14, 13, 32, 13, 8, ANT_DETECTOR_OBS>(c, op, iters, kernels)
    } else if let Some(c) = find(&GO1S) {
        run::<14, 13, 32, 13, 12, GO1_DETECTOR_OBS>(c, op, iters, kernels)
    } else if let Some(c) = find(&PANDAS) {
        run::<12, 11, 32, 3, 8, DETECTOR_OBS>(c, op, iters, kernels)
    } else {
        exit_usage()
    };
    println!("{sink}");
}

/// Runs `op` `iters` times on `case` at the capacities `<N, E, W, F, A>` with a detector of `D`
/// features (the firmware check's for that robot).
fn run<const N: usize, const E: usize, const W: usize, const F: usize, const A: usize, const D: usize>(
    case: &Case,
    op: &str,
    iters: usize,
    kernels: Kernels,
) -> f32 {
    let obs = gnrel_benches::observations(case);
    let mut policy = Policy::<N, E, W, F, A>::parse(case.blob).expect("shipped blob");
    if let Err(e) = policy.set_kernels(kernels) {
        eprintln!("instr_shipped: {e}");
        std::process::exit(2);
    }
    if op == "dims" {
        let d = policy.dims();
        println!("{} {} {} {} {}", d.nodes, d.edges, d.actions, d.obs, d.components);
        return 0.0;
    }
    let steps = obs.len();
    let mut w = Box::new(Work::<N, E, W, F, A, D>::new());
    let _ = policy.act(&obs[0], &mut w.ws);
    // The live accumulator of `assess`: the 32 recorded steps' relevance.
    for o in &obs {
        let _ = policy.act(o, &mut w.ws);
        let _ = policy.relevance(&w.ws, &mut w.rw, Rule::BlobEpsilon, &mut w.rel);
        w.acc.add(&w.rel);
    }
    let queries: Vec<(gnrel_runtime::Fault, gnrel_runtime::Mode)> = policy
        .fault_table()
        .map(|t| t.records().flat_map(|r| [(r.fault, r.mode), (r.fault, gnrel_firmware_check::scaled(r.mode, 0.8))]).collect())
        .unwrap_or_default();
    // The commands of the recorded steps, for `detect`.
    let commands: Vec<Vec<f32>> = obs.iter().map(|o| policy.act(o, &mut w.ws).map(|a| a.to_vec()).unwrap_or_default()).collect();
    let profile = policy.detector();
    if let Some(p) = &profile {
        let _ = w.det.step(p, &obs[0], &commands[0]);
    }
    let mut sink = 0.0f32;
    for i in 0..iters {
        let o = &obs[i % steps];
        match op {
            "load" => sink += Policy::<N, E, W, F, A>::parse(black_box(case.blob)).map(|p| p.epsilon()).unwrap_or(0.0),
            "act" => sink += policy.act(black_box(o), &mut w.ws).map(|a| a[0]).unwrap_or(0.0),
            "relevance_eps" | "relevance_zplus" => {
                let rule = if op == "relevance_eps" { Rule::BlobEpsilon } else { Rule::Z_PLUS };
                let _ = policy.relevance(&w.ws, &mut w.rw, black_box(rule), &mut w.rel);
                sink += w.rel.get(0, 0);
            }
            "detect" if let Some(p) = &profile => {
                sink += w.det.step(p, black_box(o), black_box(&commands[i % steps])).map(|s| s.confidence).unwrap_or(0.0);
            }
            "assess" if !queries.is_empty() => {
                let (fault, mode) = queries[i % queries.len()];
                sink += policy.assess(black_box(fault), black_box(mode), Some(&w.acc)).map(|a| a.loss).unwrap_or(0.0);
            }
            _ => exit_usage(),
        }
    }
    sink
}
