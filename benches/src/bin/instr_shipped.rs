//! Instruction-count harness on the shipped policies, for the guard in `benches/guard.sh`:
//! `instr_shipped OP POLICY ITERS` runs OP ITERS times on the shipped blob POLICY
//! (`half_cheetah` or `walker2d`) over its 32 recorded observations (`firmware/data/`, the
//! same inputs the Cortex-M4F guard counts), after one untimed set-up. OP: `load` | `act` |
//! `relevance_eps` (at the ε the blob carries) | `relevance_zplus` | `assess` (one
//! `Policy::assess` query with the accumulated relevance of the 32 steps, cycling through the
//! table's faults, each at its measured strength and at 0.8 × it: lookup, interpolation, drift)
//! | `detect` (one `Detector::step` on the recorded observation and the action the policy took
//! on it: residual, CUSUMs, isolation, mode estimates, status). `instr_shipped OP POLICY ITERS
//! avx2` counts `act` and relevance on the AVX2 build of the float passes instead of the
//! portable one (the default here, so that the guard's baseline is the SSE2 code whatever CPU
//! it runs on).
use gnrel_firmware_check::{ShippedPolicy, ShippedWork};
use gnrel_runtime::{Kernels, Rule};
use std::hint::black_box;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let usage = "usage: instr_shipped load|act|relevance_eps|relevance_zplus|assess|detect half_cheetah|walker2d ITERS [portable|avx2]";
    let (Some(op), Some(iters)) = (args.get(1), args.get(3).and_then(|s| s.parse::<usize>().ok())) else {
        eprintln!("{usage}");
        std::process::exit(2);
    };
    let (case, mut policy, obs) = gnrel_benches::shipped_or_exit(args.get(2), usage);
    let kernels = match args.get(4).map(String::as_str) {
        None | Some("portable") => Kernels::Portable,
        Some("avx2") => Kernels::Avx2,
        Some(_) => {
            eprintln!("{usage}");
            std::process::exit(2);
        }
    };
    if let Err(e) = policy.set_kernels(kernels) {
        eprintln!("instr_shipped: {e}");
        std::process::exit(2);
    }
    let steps = obs.len();
    let mut w = Box::new(ShippedWork::new());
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
        match op.as_str() {
            "load" => sink += ShippedPolicy::parse(black_box(case.blob)).map(|p| p.epsilon()).unwrap_or(0.0),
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
            _ => {
                eprintln!("{usage}");
                std::process::exit(2);
            }
        }
    }
    println!("{sink}");
}
