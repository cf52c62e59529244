//! The runtime's and the f64 reference model's side of `benches/compare.sh`: wall time per call
//! of `act`, `act` + full ε-relevance (the runtime at the blob's own capacity `<8, 7, 32, 6, 6>`,
//! as a robot would build it) on the build of the float passes this CPU runs and on the portable
//! one beside it, the reference model's forward pass and relevance, on a shipped
//! policy's 32 recorded observations (`firmware/data/`).
//!
//! `compare POLICY ROUNDS CALLS [--dump FILE]`: `ROUNDS` rounds of `CALLS` calls each; prints one
//! JSON line per row, `{"row", "us": [per-call µs of each round], "rss_kb"}`. `--dump` writes the
//! observations with the runtime's actions, pre-tanh means and relevance of every action to every
//! observation element, for the peers to check they compute the same function
//! (`benches/python/peers.py`).
use gnrel_firmware_check::ShippedWork;
use gnrel_reference::GnPolicy;
use gnrel_runtime::{Kernels, Rule};
use std::hint::black_box;
use std::time::Instant;

/// Peak resident set of this process, kB (`VmHWM`).
fn rss_kb() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| s.lines().find_map(|l| l.strip_prefix("VmHWM:")).and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok()))
        .unwrap_or(0)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let usage = "usage: compare half_cheetah|walker2d ROUNDS CALLS [--dump FILE]";
    let (Some(rounds), Some(calls)) =
        (args.get(2).and_then(|s| s.parse::<usize>().ok()), args.get(3).and_then(|s| s.parse::<usize>().ok()))
    else {
        eprintln!("{usage}");
        std::process::exit(2);
    };
    let (case, policy, obs) = gnrel_benches::shipped_or_exit(args.get(1), usage);
    let name = case.name;
    let steps = obs.len();
    let obs64: Vec<Vec<f64>> = obs.iter().map(|o| o.iter().map(|&x| f64::from(x)).collect()).collect();
    let reference = GnPolicy::from_runtime(&policy);
    let eps = f64::from(policy.epsilon());
    let mut w = Box::new(ShippedWork::new());

    if let Some(i) = args.iter().position(|a| a == "--dump") {
        let path = args.get(i + 1).expect("--dump FILE");
        let na = policy.dims().actions;
        let mut steps_json = Vec::new();
        for o in &obs {
            let action = policy.act(o, &mut w.ws).expect("act").to_vec();
            policy.relevance(&w.ws, &mut w.rw, Rule::BlobEpsilon, &mut w.rel).expect("relevance");
            let mu: Vec<f32> = (0..na).map(|a| w.rel.mu(a)).collect();
            let rel: Vec<Vec<f32>> = (0..na).map(|a| (0..o.len()).map(|j| policy.obs_relevance(&w.rel, a, j)).collect()).collect();
            steps_json.push(format!("{{\"obs\":{o:?},\"action\":{action:?},\"mu\":{mu:?},\"relevance\":{rel:?}}}"));
        }
        let text = format!("{{\"policy\":\"{name}\",\"epsilon\":{},\"steps\":[{}]}}\n", policy.epsilon(), steps_json.join(","));
        std::fs::write(path, text).expect("write the dump");
    }

    let mut sink = 0.0f64;
    // One round of every row after another, so that drift hits all rows alike.
    let mut rows: Vec<(&str, Vec<f64>)> = [
        "runtime act",
        "runtime act + relevance (ε, all actions)",
        "runtime act, portable build (SSE2)",
        "runtime act + relevance, portable build (SSE2)",
        "reference f64 act",
        "reference f64 relevance (ε, all actions)",
    ]
    .into_iter()
    .map(|r| (r, Vec::new()))
    .collect();
    // The same blob on the portable build of the float passes, beside the build this CPU runs
    // (`Kernels::detect`: AVX2 where it has it).
    let mut portable = policy.clone();
    portable.set_kernels(Kernels::Portable).expect("every CPU runs the portable build");
    eprintln!("(runtime build: {})", policy.kernels().name());
    for _ in 0..rounds.max(1) {
        let one = |f: &mut dyn FnMut(usize)| {
            let t = Instant::now();
            for i in 0..calls {
                f(i % steps);
            }
            t.elapsed().as_secs_f64() * 1e6 / calls as f64
        };
        rows[0].1.push(one(&mut |i| sink += f64::from(policy.act(black_box(&obs[i]), &mut w.ws).map_or(0.0, |a| a[0]))));
        rows[1].1.push(one(&mut |i| {
            let _ = policy.act(black_box(&obs[i]), &mut w.ws);
            let _ = policy.relevance(&w.ws, &mut w.rw, Rule::BlobEpsilon, &mut w.rel);
            sink += f64::from(w.rel.get(0, 0));
        }));
        rows[2].1.push(one(&mut |i| sink += f64::from(portable.act(black_box(&obs[i]), &mut w.ws).map_or(0.0, |a| a[0]))));
        rows[3].1.push(one(&mut |i| {
            let _ = portable.act(black_box(&obs[i]), &mut w.ws);
            let _ = portable.relevance(&w.ws, &mut w.rw, Rule::BlobEpsilon, &mut w.rel);
            sink += f64::from(w.rel.get(0, 0));
        }));
        rows[4].1.push(one(&mut |i| sink += reference.forward(black_box(&obs64[i])).action[0]));
        rows[5].1.push(one(&mut |i| sink += reference.relevance(black_box(&obs64[i]), eps).matrix[0][0]));
    }
    let rss = rss_kb();
    for (row, us) in rows {
        println!("{{\"row\":\"{row}\",\"us\":{us:?},\"rss_kb\":{rss}}}");
    }
    eprintln!("(checksum {sink})");
}
