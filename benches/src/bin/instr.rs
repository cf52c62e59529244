//! Instruction-count harness for callgrind: `instr OP ROBOT WIDTH ITERS` runs OP ITERS times
//! after set-up. `benches/instructions.sh` runs it under callgrind at two ITERS and divides
//! the difference, so set-up cost cancels. OP: load | act | relevance_eps | relevance_zplus
//! | act_relevance_eps (act then relevance). Relevance is counted at the blob's own ε
//! (`Rule::BlobEpsilon`, 1e-2), as the shipped blobs carry. Capacities `<16, 16, W, 16, 8>`
//! (the host's) so that every robot fits; `benches/growth.sh` sweeps widths and robots.
//! `instr OP ROBOT WIDTH ITERS 20` counts at 20 action lanes `<16, 16, W, 16, 20>` instead, which
//! ROBOT `humanoid` (the Humanoid body tree, 17 actions: `gnrel_benches::setup_humanoid`) needs.
use gnrel_benches::{setup, setup_humanoid};
use gnrel_models::robot::Robot;
use gnrel_runtime::{Policy, Relevance, RelevanceWorkspace, Rule, Workspace};
use std::hint::black_box;

fn run<const W: usize, const A: usize>(op: &str, robot: Option<Robot>, iters: usize) -> f32 {
    let (blob, obs, _) = robot.map_or_else(|| setup_humanoid(W, 1), |r| setup(&r, W, 1));
    let p = Policy::<16, 16, W, 16, A>::parse(blob).expect("parse (humanoid needs 20 action lanes)");
    let mut ws = Box::new(Workspace::<16, 16, W, 16, A>::new());
    let mut rw = Box::new(RelevanceWorkspace::<16, 16, W, 16, A>::new());
    let mut rel = Box::new(Relevance::<16, 16, 16, A>::new());
    let mut sink = 0.0f32;
    // One forward pass outside the counted loop, so relevance alone can be counted.
    let _ = p.act(&obs[0], &mut ws);
    for i in 0..iters {
        let o = &obs[i % obs.len()];
        match op {
            "load" => sink += Policy::<16, 16, W, 16, A>::parse(black_box(blob)).map(|q| q.epsilon()).unwrap_or(0.0),
            "act" => sink += p.act(black_box(o), &mut ws).map(|a| a[0]).unwrap_or(0.0),
            "relevance_eps" => {
                let _ = p.relevance(&ws, &mut rw, black_box(Rule::BlobEpsilon), &mut rel);
                sink += rel.get(0, 0);
            }
            "relevance_zplus" => {
                let _ = p.relevance(&ws, &mut rw, black_box(Rule::Z_PLUS), &mut rel);
                sink += rel.get(0, 0);
            }
            other => panic!("unknown op {other}"),
        }
    }
    sink
}

fn by_width<const A: usize>(op: &str, robot: Option<Robot>, width: &str, iters: usize) -> f32 {
    match width {
        "16" => run::<16, A>(op, robot, iters),
        "32" => run::<32, A>(op, robot, iters),
        "64" => run::<64, A>(op, robot, iters),
        "128" => run::<128, A>(op, robot, iters),
        "256" => run::<256, A>(op, robot, iters),
        w => panic!("unsupported width {w} (16, 32, 64, 128, 256)"),
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if !(5..=6).contains(&args.len()) {
        eprintln!("usage: instr OP ROBOT WIDTH ITERS [LANES: 8 (default) | 20]");
        std::process::exit(2);
    }
    let robot = (args[2] != "humanoid").then(|| Robot::from_name(&args[2]).expect("robot"));
    let iters: usize = args[4].parse().expect("iters");
    let s = match args.get(5).map_or("8", String::as_str) {
        "8" => by_width::<8>(&args[1], robot, &args[3], iters),
        "20" => by_width::<20>(&args[1], robot, &args[3], iters),
        l => panic!("unsupported lane count {l} (8, 20)"),
    };
    println!("{s}");
}
