#![allow(missing_docs)] // criterion_group! generates undocumented items.
//! criterion: blob load, act, and the full relevance matrix (ε and z⁺), at HalfCheetah- and
//! Walker2d-sized configurations, widths 32 / 64 / 128. `cargo bench -p gnrel-benches`.
use criterion::{BenchmarkId, Criterion, black_box, criterion_group, criterion_main};
use gnrel_benches::setup;
use gnrel_models::robot::{BuiltIn, Robot};
use gnrel_runtime::{Policy, Relevance, RelevanceWorkspace, Rule, Workspace};

fn bench_width<const W: usize>(c: &mut Criterion, robot: &Robot) {
    let (blob, obs, _) = setup(robot, W, 1);
    let name = format!("{}/w{W}", robot.spec().alias);
    let mut g = c.benchmark_group(name);
    g.bench_function(BenchmarkId::from_parameter("load"), |b| b.iter(|| Policy::<8, 7, W, 6, 6>::parse(black_box(blob)).is_ok()));
    let p = Policy::<8, 7, W, 6, 6>::parse(blob).expect("parse");
    let mut ws = Box::new(Workspace::<8, 7, W, 6, 6>::new());
    let mut rw = Box::new(RelevanceWorkspace::<8, 7, W, 6, 6>::new());
    let mut rel = Box::new(Relevance::<8, 7, 6, 6>::new());
    let mut i = 0;
    g.bench_function(BenchmarkId::from_parameter("act"), |b| {
        b.iter(|| {
            i = (i + 1) % obs.len();
            p.act(black_box(&obs[i]), &mut ws).map(|a| a[0]).unwrap_or(0.0)
        })
    });
    for (label, rule) in [("relevance_eps", Rule::Epsilon(1e-6)), ("relevance_zplus", Rule::Z_PLUS)] {
        g.bench_function(BenchmarkId::from_parameter(label), |b| {
            b.iter(|| {
                i = (i + 1) % obs.len();
                let _ = p.act(&obs[i], &mut ws);
                p.relevance(&ws, &mut rw, black_box(rule), &mut rel).is_ok()
            })
        });
    }
    g.finish();
}

fn runtime(c: &mut Criterion) {
    bench_width::<32>(c, &BuiltIn::HalfCheetah.robot());
    bench_width::<64>(c, &BuiltIn::HalfCheetah.robot());
    bench_width::<128>(c, &BuiltIn::HalfCheetah.robot());
    bench_width::<64>(c, &BuiltIn::Walker2d.robot());
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(50).measurement_time(std::time::Duration::from_secs(2)).warm_up_time(std::time::Duration::from_millis(500));
    targets = runtime
}
criterion_main!(benches);
