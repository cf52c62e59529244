//! Accumulator (Algorithm 4), the thesis read-out, and fault severity.
mod common;
use common::{blob, leak, random_net, random_obs};
use gnrel_runtime::{Accumulator, Aggregation, Fault, Level, Mode, Policy, Relevance, RelevanceWorkspace, Rule, RunError, Workspace};

type P = Policy<'static, 9, 8, 16, 5, 4>;

#[test]
fn accumulator_is_the_running_mean_and_readout_follows_the_thesis() {
    let net = random_net(5, 6, 3, 0, 12, 3, Aggregation::Sum, 0.2);
    let p = P::parse(leak(blob(&net))).expect("parse");
    let (mut ws, mut rw, mut rel, mut acc) = (Workspace::new(), RelevanceWorkspace::new(), Relevance::new(), Accumulator::new());
    assert_eq!(acc.readout().map(|_| ()), Err(RunError::EmptyAccumulator));
    let mut sum = vec![vec![0.0f64; 5]; 3];
    for step in 0..50 {
        p.act(&random_obs(&net, step), &mut ws).expect("act");
        p.relevance(&ws, &mut rw, Rule::Epsilon(1e-6), &mut rel).expect("relevance");
        acc.add(&rel);
        for (a, row) in sum.iter_mut().enumerate() {
            for (c, s) in row.iter_mut().enumerate() {
                *s += f64::from(rel.get(a, c));
            }
        }
    }
    assert_eq!(acc.steps(), 50);
    for a in 0..3 {
        for c in 0..5 {
            let want = sum[a][c] / 50.0;
            assert!((f64::from(acc.mean(a, c)) - want).abs() <= 1e-4 * want.abs().max(1.0), "mean[{a}][{c}]");
        }
    }
    let r = acc.readout().expect("readout");
    for a in 0..3 {
        let max = (0..5).map(|c| acc.mean(a, c).abs()).fold(0.0, f32::max);
        for c in 0..5 {
            assert!((r.heat(a, c) - acc.mean(a, c).abs() / max).abs() < 1e-6);
        }
        assert!((0..5).any(|c| r.heat(a, c) == 1.0), "each row's maximum is 1");
    }
    for c in 0..5 {
        let want: f32 = (0..3).map(|a| r.heat(a, c)).sum::<f32>() / 3.0;
        assert!((r.entity_importance()[c] - want).abs() < 1e-6);
    }
    for a in 0..3 {
        let want: f32 = (0..5).map(|c| r.heat(a, c)).sum::<f32>() / 5.0;
        assert!((r.joint_importance()[a] - want).abs() < 1e-6);
    }
}

#[test]
fn severity_scores_ranks_and_levels() {
    let net = random_net(9, 5, 2, 0, 8, 2, Aggregation::Mean, 0.1);
    let p = P::parse(leak(blob(&net))).expect("parse");
    let (mut ws, mut rw, mut rel, mut acc) = (Workspace::new(), RelevanceWorkspace::new(), Relevance::new(), Accumulator::new());
    // An independent f64 sum of |R| per step: the severity is each component's (action's) share.
    let mut abs = [[0.0f64; 4]; 2];
    for step in 0..20 {
        p.act(&random_obs(&net, step), &mut ws).expect("act");
        p.relevance(&ws, &mut rw, Rule::Epsilon(1e-6), &mut rel).expect("relevance");
        acc.add(&rel);
        for (a, row) in abs.iter_mut().enumerate() {
            for (c, x) in row.iter_mut().enumerate() {
                *x += f64::from(rel.get(a, c)).abs();
            }
        }
    }
    let total: f64 = abs.iter().flatten().sum();
    let mut ranks = Vec::new();
    let sensor_sum: f32 = (0..4).map(|c| p.severity(&acc, Fault::Sensor(c)).expect("severity").score).sum();
    let actuator_sum: f32 = (0..2).map(|a| p.severity(&acc, Fault::Actuator(a)).expect("severity").score).sum();
    assert!((sensor_sum - 1.0).abs() < 1e-5 && (actuator_sum - 1.0).abs() < 1e-5, "{sensor_sum} {actuator_sum}");
    for a in 0..2 {
        let want = abs[a].iter().sum::<f64>() / total;
        assert!((f64::from(p.severity(&acc, Fault::Actuator(a)).expect("severity").score) - want).abs() < 1e-5);
    }
    for c in 0..4 {
        let s = p.severity(&acc, Fault::Sensor(c)).expect("severity");
        let want = (abs[0][c] + abs[1][c]) / total;
        assert!((f64::from(s.score) - want).abs() < 1e-5, "{} vs {want}", s.score);
        assert!((0.0..=1.0).contains(&s.score));
        assert_eq!(s.of, 4);
        let [minor, major, critical] = p.thresholds();
        let want = if s.score >= critical {
            Level::Critical
        } else if s.score >= major {
            Level::Major
        } else if s.score >= minor {
            Level::Minor
        } else {
            Level::Negligible
        };
        assert_eq!(s.level, want);
        ranks.push(s.rank);
    }
    ranks.sort_unstable();
    assert_eq!(ranks, [1, 2, 3, 4], "ranks are a permutation");
    let r = acc.readout().expect("readout");
    let scores = r.sensor_scores().to_vec();
    let top = (0..4).max_by(|&a, &b| scores[a].total_cmp(&scores[b]).then(b.cmp(&a))).expect("max");
    assert_eq!(p.severity(&acc, Fault::Sensor(top)).expect("severity").rank, 1);
    let s = p.severity(&acc, Fault::Actuator(1)).expect("severity");
    assert_eq!(s.score, r.actuator_scores()[1]);
    assert_eq!(p.severity(&acc, Fault::Actuator(2)).map(|_| ()), Err(RunError::UnknownIndex { what: "action", index: 2, count: 2 }));
    assert!(matches!(p.severity(&acc, Fault::Sensor(4)), Err(RunError::UnknownIndex { what: "component", .. })));
    assert_eq!(Level::Critical.name(), "critical");
}

#[test]
fn a_fault_in_a_mode_scores_its_share_times_the_modes_relative_size() {
    let net = random_net(9, 5, 2, 0, 8, 2, Aggregation::Sum, 0.1);
    let p = P::parse(leak(blob(&net))).expect("parse");
    let (mut ws, mut rw, mut rel, mut acc) = (Workspace::new(), RelevanceWorkspace::new(), Relevance::new(), Accumulator::new());
    assert_eq!(p.severity_in(&acc, Fault::Sensor(0), Mode::Zero).map(|_| ()), Err(RunError::EmptyAccumulator));
    for step in 0..10 {
        p.act(&random_obs(&net, step), &mut ws).expect("act");
        p.relevance(&ws, &mut rw, Rule::Epsilon(1e-6), &mut rel).expect("relevance");
        acc.add(&rel);
    }
    // The weights as the module docs derive them: E|Δx| / E|x| for x ~ N(0, s²).
    let sensor = [
        (Mode::Zero, 1.0),
        (Mode::Stuck, 2f64.sqrt()),
        (Mode::Noisy(0.5), 0.5),
        (Mode::Biased(-2.0), 2.0 * (core::f64::consts::PI / 2.0).sqrt()),
    ];
    let actuator = [(Mode::Zero, 1.0), (Mode::Stuck, 2f64.sqrt()), (Mode::Weak(0.25), 0.75), (Mode::Weak(1.0), 0.0)];
    for c in 0..4 {
        let share = p.severity(&acc, Fault::Sensor(c)).expect("share");
        for (mode, w) in sensor {
            let s = p.severity_in(&acc, Fault::Sensor(c), mode).expect("severity");
            assert!((f64::from(s.score) - f64::from(share.score) * w).abs() < 1e-6, "{mode:?}");
            assert_eq!((s.rank, s.of), (share.rank, share.of), "the rank is the share's");
            assert_eq!(s.level, Level::of(s.score, p.thresholds()));
        }
    }
    for a in 0..2 {
        let share = p.severity(&acc, Fault::Actuator(a)).expect("share");
        for (mode, w) in actuator {
            let s = p.severity_in(&acc, Fault::Actuator(a), mode).expect("severity");
            assert!((f64::from(s.score) - f64::from(share.score) * w).abs() < 1e-6, "{mode:?}");
        }
    }
    assert_eq!(p.severity_in(&acc, Fault::Sensor(0), Mode::Zero), p.severity(&acc, Fault::Sensor(0)), "the thesis mode weighs 1");
    // Modes of the other kind and strengths out of range are typed errors, never a panic.
    for (fault, mode) in [
        (Fault::Actuator(0), Mode::Noisy(0.5)),
        (Fault::Actuator(0), Mode::Biased(1.0)),
        (Fault::Sensor(0), Mode::Weak(0.5)),
        (Fault::Sensor(0), Mode::Noisy(-0.1)),
        (Fault::Sensor(0), Mode::Noisy(f64::NAN)),
        (Fault::Sensor(0), Mode::Biased(f64::INFINITY)),
        (Fault::Actuator(0), Mode::Weak(1.5)),
        (Fault::Actuator(0), Mode::Weak(f64::NAN)),
    ] {
        assert_eq!(p.severity_in(&acc, fault, mode).map(|_| ()), Err(RunError::BadMode), "{fault:?} {mode:?}");
    }
    assert!(matches!(p.severity_in(&acc, Fault::Sensor(4), Mode::Stuck), Err(RunError::UnknownIndex { .. })));
}

/// An assessment's level as every report writes it: one name, or the span its interval reaches.
#[test]
fn a_level_span_is_written_as_one_level_or_its_two_ends() {
    use gnrel_runtime::LevelSpan;
    let one = LevelSpan { level: Level::Major, levels: [Level::Major, Level::Major] };
    assert_eq!(one.to_string(), "major");
    let span = LevelSpan { level: Level::Major, levels: [Level::Minor, Level::Critical] };
    assert_eq!(span.to_string(), "minor–critical");
    // One band at both ends writes the expected loss's level.
    let held = LevelSpan { level: Level::Critical, levels: [Level::Major, Level::Major] };
    assert_eq!(held.to_string(), "critical");
}

/// An assessment's loss as every report writes it: percent, rounded, with its interval.
#[test]
fn a_loss_is_written_in_percent_with_its_interval() {
    let text = gnrel_runtime::LossText { loss: 0.27, interval: [-0.21, 0.754] };
    assert_eq!(text.to_string(), "27 % [-21, 75 %]");
}
