//! The runtime's relevance against an ε-LRP written from the JSON dump alone
//! (`tests/python/json_lrp.py`, numpy float64, no gnrel code), on `gnrel trace` of every
//! shipped policy: the dump specifies the propagation completely. The arm resting on its goal
//! is the hard case (`closed_loop.rs`, `fetch_reach_resting_relevance_is_its_mu_rounding`):
//! there the f32 μ the runtime acts on differs from the f64 μ by its rounding, so numpy is
//! seeded with the traced μ, and checked unseeded against the μ-rounding bound.
use gnrel_tests::{gnrel, run_python};
use serde_json::{Value, json};

fn policies() -> std::path::PathBuf {
    std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../policies")
}

fn rows(v: &Value) -> Vec<Vec<f64>> {
    v.as_array().expect("rows").iter().map(|r| r.as_array().expect("row").iter().map(|x| x.as_f64().expect("number")).collect()).collect()
}

/// Worst |R_runtime − R_numpy| of any step, as a fraction of that step's max |R|.
fn gap(lines: &[Value], numpy: &Value) -> f64 {
    let mut worst = 0.0f64;
    for (line, want) in lines.iter().zip(numpy["relevance"].as_array().expect("steps")) {
        let (got, want) = (rows(&line["relevance"]), rows(want));
        let max = want.iter().flatten().fold(0.0f64, |m, r| m.max(r.abs())).max(1e-12);
        for (g, w) in got.iter().flatten().zip(want.iter().flatten()) {
            worst = worst.max((g - w).abs() / max);
        }
    }
    worst
}

/// (relevance gap with numpy seeded by the traced μ, gap with numpy's own f64 μ).
fn check(policy: &str, seed: u64, steps: usize) -> (f64, f64) {
    let dir = std::env::temp_dir().join(format!("gnrel-lrp-dump-{}-{seed}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("tmp");
    let out = dir.join("trace.jsonl");
    let o = gnrel()
        .args([
            "trace",
            "--policy",
            &format!("{}/{policy}.gnrl", policies().display()),
            "--steps",
            &steps.to_string(),
            "--seed",
            &seed.to_string(),
            "--force",
            "--out",
        ])
        .arg(&out)
        .output()
        .expect("trace");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let lines: Vec<Value> = std::fs::read_to_string(&out).expect("trace").lines().map(|l| serde_json::from_str(l).expect("line")).collect();
    std::fs::remove_dir_all(&dir).expect("clean");
    assert_eq!(lines.len(), steps);
    // The runtime relevance explains the f32 observation it saw.
    let obs: Vec<Vec<f64>> = lines
        .iter()
        .map(|l| l["obs"].as_array().expect("obs").iter().map(|x| f64::from(x.as_f64().expect("x") as f32)).collect())
        .collect();
    let mu: Vec<&Value> = lines.iter().map(|l| &l["mu"]).collect();
    let dump = policies().join(format!("{policy}.json"));
    let eps = lines[0]["epsilon"].as_f64().expect("epsilon");
    let seeded = run_python("json_lrp.py", &json!({"dump": dump, "obs": obs, "epsilon": eps, "mu": mu}));
    let own = run_python("json_lrp.py", &json!({"dump": dump, "obs": obs, "epsilon": eps}));
    let (a, b) = (gap(&lines, &seeded), gap(&lines, &own));
    eprintln!(
        "{policy} seed {seed}, {steps} steps: relevance vs numpy from the dump, seeded with the runtime's μ {a:e}, with numpy's f64 μ {b:e} × max|R|"
    );
    (a, b)
}

#[test]
fn shipped_relevance_equals_an_lrp_written_from_the_dump() {
    for (policy, seed, steps) in [("half_cheetah", 0, 50), ("walker2d", 0, 50)] {
        let (seeded, own) = check(policy, seed, steps);
        assert!(seeded <= 1e-4 && own <= 1e-4, "{policy}: {seeded} / {own}");
    }
    // The arm: measured 5.8e-6 seeded, 2.0e-3 unseeded (steps 81–93, |μ| 1e-7–1e-5).
    let (seeded, own) = check("fetch_reach", 77, 150);
    assert!(seeded <= 1e-4, "fetch_reach: {seeded}");
    assert!(own <= 1e-2, "fetch_reach unseeded: {own}");
}
