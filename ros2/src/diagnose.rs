//! One `DiagnosticStatus` per component of the blob from what the runtime said of a step: the
//! level mapping of docs/ros2.md.
//!
//! * **ERROR** on the component of the fault the detector's alarm isolates (a sensor fault's
//!   component; an actuator's, the component of the joint it drives, from the blob's actions
//!   table), with the fault, its mode and strength, onset, alarm step, confidence and the
//!   assessment of that fault in that mode from the blob's fault table ([`HostPolicy::assess`]).
//! * **WARN** on every other component when the runtime says the table's assessment may not
//!   hold: the verdict is `conditions_changed`, or the relevance drift of the last window is over
//!   the table's threshold; on every component when an alarm names no suspect.
//! * **OK** otherwise; **STALE** ([`stale`]) for every component when the inputs stop.
use crate::monitor::Observed;
use crate::msg::{DiagnosticArray, DiagnosticStatus, Header, KeyValue, Level, Time};
use gnrel_runtime::host::HostPolicy;
use gnrel_runtime::{Fault, Mode, Suspect, Verdict};

/// Where a step is: its index in the run, its episode and its step within the episode (the
/// detector's clock: its onsets and alarm steps count from the episode's start).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct At {
    /// Step of the run (a trace's `step`).
    pub step: u64,
    /// Episode (a trace's `episode`).
    pub episode: u64,
    /// Step within the episode (a trace's `t`).
    pub t: u64,
}

/// The status name of component `c`: `gnrel/<name>`.
pub fn status_name(policy: &HostPolicy<'_>, c: usize) -> String {
    format!("gnrel/{}", policy.components().get(c).copied().unwrap_or("?"))
}

/// A fault as gnrel's reports write it, in the blob's names (`sensor:torso`,
/// `actuator:bthigh`; an index out of range as the index).
pub fn fault_name(policy: &HostPolicy<'_>, fault: Fault) -> String {
    let target = match fault {
        Fault::Sensor(c) => policy.components().get(c).map_or_else(|| c.to_string(), |n| (*n).to_owned()),
        Fault::Actuator(a) => policy.actions().get(a).map_or_else(|| a.to_string(), |x| x.actuator.to_owned()),
    };
    format!("{}:{target}", fault.kind())
}

/// The component a fault is in: a sensor fault's own, an actuator's the component of the joint
/// it drives (`None` out of range).
pub fn component_of(policy: &HostPolicy<'_>, fault: Fault) -> Option<usize> {
    match fault {
        Fault::Sensor(c) => (c < policy.dims().components).then_some(c),
        Fault::Actuator(a) => policy.actions().get(a).map(|x| x.component),
    }
}

/// The message array of one step, stamped `stamp`.
pub fn array(stamp: Time, status: Vec<DiagnosticStatus>) -> DiagnosticArray {
    DiagnosticArray { header: Header { stamp, frame_id: String::new() }, status }
}

/// Why every component warns, if one of the runtime's read-outs says so.
fn warning(policy: &HostPolicy<'_>, o: &Observed) -> Option<String> {
    let s = &o.status;
    match (s.verdict, s.suspect) {
        (Verdict::ConditionsChanged, sus) => {
            return Some(format!(
                "conditions changed: no single fault explains what the detector sees{}",
                sus.map(|x| format!(" (its best, {}, explains {:.0} %)", fault_name(policy, x.fault), 100.0 * s.explained))
                    .unwrap_or_default()
            ));
        }
        (Verdict::Fault, None) => return Some(format!("alarm at step {}, no suspect isolated", s.alarm_step.unwrap_or(0))),
        _ => {}
    }
    o.drift
        .filter(|d| d.exceeded())
        .map(|d| format!("assessment unreliable: conditions changed (relevance drift {:.3} over the table's {:.3})", d.value, d.threshold))
}

/// The key-values every status of a step carries.
fn common(o: &Observed, at: At, c: usize) -> Vec<KeyValue> {
    let s = &o.status;
    let mut v = vec![
        KeyValue::new("step", at.step),
        KeyValue::new("episode", at.episode),
        KeyValue::new("t", at.t),
        KeyValue::new("verdict", s.verdict.name()),
        KeyValue::new("relevance_share", o.shares.get(c).copied().unwrap_or(0.0)),
        KeyValue::new("conditions", s.conditions),
    ];
    if let Some(d) = o.drift {
        v.push(KeyValue::new("drift", d.value));
        v.push(KeyValue::new("drift_threshold", d.threshold));
    }
    v
}

/// The ERROR status's message and key-values for the isolated `sus`.
fn isolated(policy: &HostPolicy<'_>, o: &Observed, sus: &Suspect) -> (String, Vec<KeyValue>) {
    let s = &o.status;
    let f = sus.fault;
    let name = fault_name(policy, f);
    let mut v = vec![KeyValue::new("fault", &name)];
    let told = match sus.mode {
        Some(m) => {
            v.push(KeyValue::new("mode", m.family(f)));
            if let Some(x) = m.strength() {
                v.push(KeyValue::new("strength", x));
            }
            format!("{name} {:.2}", m.written(f))
        }
        None => {
            v.push(KeyValue::new("mode", "not told yet"));
            format!("{name} (mode not told yet)")
        }
    };
    v.push(KeyValue::new("onset", sus.onset));
    v.push(KeyValue::new("alarm_step", s.alarm_step.map_or_else(String::new, |a| a.to_string())));
    v.push(KeyValue::new("confidence", s.confidence));
    v.push(KeyValue::new("score", sus.score));
    // The assessment of the fault in the mode told; one not told yet as if lost (`gnrel demo`'s).
    let assessed = match (policy.fault_table(), policy.assess(f, sus.mode.unwrap_or(Mode::Zero), None)) {
        (None, _) => {
            v.push(KeyValue::new("assessment", "none: the blob carries no fault table"));
            "no assessment: the blob carries no fault table".to_owned()
        }
        (Some(_), Err(e)) => {
            v.push(KeyValue::new("assessment", format!("none: {e}")));
            format!("no assessment: {e}")
        }
        (Some(_), Ok(a)) => {
            v.push(KeyValue::new("expected_loss", a.loss));
            v.push(KeyValue::new("interval_lo", a.interval[0]));
            v.push(KeyValue::new("interval_hi", a.interval[1]));
            v.push(KeyValue::new("level", a.level_span().to_string()));
            v.push(KeyValue::new("source", a.source.name()));
            if let Some(x) = a.success_lost {
                v.push(KeyValue::new("success_lost", x));
            }
            if sus.mode.is_none() {
                v.push(KeyValue::new("assessed_as", format!("{} (as if lost)", Mode::Zero.family(f))));
            }
            format!("expected loss {}, {}{}", a.loss_text(), a.level_span(), if sus.mode.is_none() { " (as if lost)" } else { "" })
        }
    };
    let message = format!("{told}: {assessed} (p {:.2}, onset step {})", s.confidence, sus.onset);
    (message, v)
}

/// The statuses of one step (docs/ros2.md): one per component of the blob, in its order.
pub fn statuses(policy: &HostPolicy<'_>, o: &Observed, at: At) -> Vec<DiagnosticStatus> {
    let s = &o.status;
    let warn = warning(policy, o);
    let error = match (s.verdict, s.suspect) {
        (Verdict::Fault, Some(sus)) => component_of(policy, sus.fault).map(|c| (c, sus)),
        _ => None,
    };
    let robot = policy.robot();
    (0..policy.dims().components)
        .map(|c| {
            let mut values = common(o, at, c);
            let (level, message) = match (&error, &warn) {
                (Some((ec, sus)), _) if *ec == c => {
                    let (m, v) = isolated(policy, o, sus);
                    values.extend(v);
                    (Level::Error, m)
                }
                (_, Some(w)) => (Level::Warn, w.clone()),
                (Some((ec, _)), None) => (Level::Ok, format!("nominal; the alarm is on {}", status_name(policy, *ec))),
                (None, None) => (Level::Ok, "nominal".to_owned()),
            };
            DiagnosticStatus { level: level.byte(), name: status_name(policy, c), message, hardware_id: robot.to_owned(), values }
        })
        .collect()
}

/// Every component STALE: the inputs stopped (`why`), after step `last` if any.
pub fn stale(policy: &HostPolicy<'_>, why: &str, last: Option<At>) -> Vec<DiagnosticStatus> {
    (0..policy.dims().components)
        .map(|c| {
            let mut values = vec![KeyValue::new("reason", why)];
            if let Some(at) = last {
                values.push(KeyValue::new("last_step", at.step));
            }
            DiagnosticStatus {
                level: Level::Stale.byte(),
                name: status_name(policy, c),
                message: format!("stale: {why}"),
                hardware_id: policy.robot().to_owned(),
                values,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use gnrel_runtime::{Drift, Status};

    fn blob() -> Vec<u8> {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../policies/half_cheetah.gnrl");
        std::fs::read(path).expect("the shipped HalfCheetah blob")
    }

    fn observed(verdict: Verdict, suspect: Option<Suspect>, drift: Option<Drift>) -> Observed {
        let status = Status {
            t: 10,
            verdict,
            alarm_step: (verdict != Verdict::Nominal).then_some(9),
            suspect,
            runner_up: None,
            confidence: 0.75,
            explained: 0.5,
            elevated: 0,
            conditions: 1.0,
        };
        Observed { status, action: vec![0.0; 6], shares: vec![1.0 / 7.0; 7], drift }
    }

    fn levels(v: &[DiagnosticStatus]) -> Vec<u8> {
        v.iter().map(|s| s.level).collect()
    }

    fn value<'a>(s: &'a DiagnosticStatus, key: &str) -> Option<&'a str> {
        s.values.iter().find(|kv| kv.key == key).map(|kv| kv.value.as_str())
    }

    const AT: At = At { step: 10, episode: 0, t: 10 };

    #[test]
    fn levels_follow_the_verdict_the_suspect_and_the_drift() {
        let bytes = blob();
        let p = HostPolicy::parse(&bytes).expect("parses");
        let bthigh = p.actuator_fault("bthigh").expect("an actuator");
        let c = component_of(&p, bthigh).expect("its component");
        assert_eq!(status_name(&p, c), "gnrel/bthigh");
        let sus = Suspect { fault: bthigh, mode: Some(Mode::Zero), score: 1.2, isolation: 3.0, onset: 7 };

        // Nominal, with a suspect below the alarm: all OK.
        let v = statuses(&p, &observed(Verdict::Nominal, Some(sus), None), AT);
        assert_eq!(levels(&v), vec![0; 7]);
        assert_eq!(value(&v[0], "step"), Some("10"));
        assert!(v.iter().all(|s| s.hardware_id == "HalfCheetah-v5"));

        // The alarm: ERROR on bthigh with its assessment, OK elsewhere.
        let v = statuses(&p, &observed(Verdict::Fault, Some(sus), None), AT);
        let want: Vec<u8> = (0..7).map(|i| if i == c { 2 } else { 0 }).collect();
        assert_eq!(levels(&v), want);
        let e = &v[c];
        assert_eq!(
            (value(e, "fault"), value(e, "mode"), value(e, "onset"), value(e, "alarm_step")),
            (Some("actuator:bthigh"), Some("blocked"), Some("7"), Some("9"))
        );
        assert_eq!(value(e, "strength"), None, "blocked has no strength");
        let a = p.assess(bthigh, Mode::Zero, None).expect("the table assesses it");
        assert_eq!(value(e, "expected_loss"), Some(a.loss.to_string().as_str()));
        assert!(e.message.starts_with("actuator:bthigh blocked: expected loss"), "{}", e.message);

        // A weak actuator: its strength.
        let weak = Suspect { mode: Some(Mode::Weak(0.25)), ..sus };
        let v = statuses(&p, &observed(Verdict::Fault, Some(weak), None), AT);
        assert_eq!((value(&v[c], "mode"), value(&v[c], "strength")), (Some("weak"), Some("0.25")));

        // Drift over the threshold: the others WARN, the isolated one stays ERROR.
        let over = Some(Drift { value: 0.5, threshold: 0.1 });
        let v = statuses(&p, &observed(Verdict::Fault, Some(sus), over), AT);
        let want: Vec<u8> = (0..7).map(|i| if i == c { 2 } else { 1 }).collect();
        assert_eq!(levels(&v), want);
        let v = statuses(&p, &observed(Verdict::Nominal, None, over), AT);
        assert_eq!(levels(&v), vec![1; 7]);
        assert!(v[0].message.starts_with("assessment unreliable"), "{}", v[0].message);
        let under = Some(Drift { value: 0.05, threshold: 0.1 });
        assert_eq!(levels(&statuses(&p, &observed(Verdict::Nominal, None, under), AT)), vec![0; 7]);

        // Conditions changed: every component WARNs, none is ERROR.
        let v = statuses(&p, &observed(Verdict::ConditionsChanged, Some(sus), None), AT);
        assert_eq!(levels(&v), vec![1; 7]);
        assert!(v[0].message.starts_with("conditions changed"), "{}", v[0].message);

        // Stale.
        let v = stale(&p, "the trace ended", Some(AT));
        assert_eq!(levels(&v), vec![3; 7]);
        assert_eq!(value(&v[3], "last_step"), Some("10"));
    }

    #[test]
    fn a_sensor_fault_is_its_own_component() {
        let bytes = blob();
        let p = HostPolicy::parse(&bytes).expect("parses");
        let f = p.sensor_fault("ffoot").expect("a component");
        assert_eq!(fault_name(&p, f), "sensor:ffoot");
        assert_eq!(component_of(&p, f), Some(f.index()));
        let sus = Suspect { fault: f, mode: Some(Mode::Noisy(0.5)), score: 2.0, isolation: 3.0, onset: 7 };
        let v = statuses(&p, &observed(Verdict::Fault, Some(sus), None), AT);
        assert_eq!(v[f.index()].level, 2);
        assert_eq!((value(&v[f.index()], "mode"), value(&v[f.index()], "strength")), (Some("noisy"), Some("0.5")));
        assert_eq!(component_of(&p, Fault::Sensor(99)), None);
        assert_eq!(fault_name(&p, Fault::Actuator(99)), "actuator:99");
    }
}
