//! Instruction-count harness on the shipped policies, for the guard in `benches/guard.sh`:
//! `instr_shipped OP POLICY ITERS` runs OP ITERS times on the shipped blob POLICY
//! (`half_cheetah` or `walker2d`) over its 32 recorded observations (`firmware/data/`, the
//! same inputs the Cortex-M4F guard counts), after one untimed set-up. OP: `load` | `act` |
//! `relevance_eps` (at the ε the blob carries) | `relevance_zplus`.
use gnrel_firmware_check::{ShippedPolicy, ShippedWork};
use gnrel_runtime::Rule;
use std::hint::black_box;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let usage = "usage: instr_shipped load|act|relevance_eps|relevance_zplus half_cheetah|walker2d ITERS";
    let (Some(op), Some(iters)) = (args.get(1), args.get(3).and_then(|s| s.parse::<usize>().ok())) else {
        eprintln!("{usage}");
        std::process::exit(2);
    };
    let (case, policy, obs) = gnrel_benches::shipped_or_exit(args.get(2), usage);
    let steps = obs.len();
    let mut w = Box::new(ShippedWork::new());
    let _ = policy.act(&obs[0], &mut w.ws);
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
            _ => {
                eprintln!("{usage}");
                std::process::exit(2);
            }
        }
    }
    println!("{sink}");
}
