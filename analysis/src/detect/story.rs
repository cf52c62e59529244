//! The detector's story of one run, as `gnrel demo` prints it: the onset of the injected fault
//! (the demo knows it; the detector is not told), the alarm with the isolated fault, its mode and
//! its assessment from the blob's table, and each later change of suspect or mode.
use gnrel_models::RobotGraph;
use gnrel_models::fault::{FaultName, Injection};
use gnrel_runtime::host::HostPolicy;
use gnrel_runtime::{Fault, Mode, Status, Verdict};

/// What the demo prints of the detector as the run goes: the onset (the demo knows it), the
/// alarm with the isolated fault and its assessment, and each later change of suspect or mode.
#[derive(Default)]
pub struct Story {
    text: String,
    alarm: Option<u32>,
    last: Option<(Fault, Option<Mode>)>,
    revisions: usize,
}

/// The written name of a suspect in its mode, its strength as estimated
/// (`actuator:fthigh weak k≈0.42`).
fn suspect_name(graph: &RobotGraph, f: Fault, mode: Option<Mode>) -> String {
    let written = FaultName::target(f, graph);
    let Some(m) = mode else { return format!("{written} (mode not told yet)") };
    let strength = match m {
        Mode::Noisy(s) => format!(" σ≈{s:.2}"),
        Mode::Biased(b) => format!(" b≈{b:+.2}"),
        Mode::Weak(k) => format!(" k≈{k:.2}"),
        _ => String::new(),
    };
    format!("{written} {}{strength}", m.family(f))
}

impl Story {
    const MAX_REVISIONS: usize = 5;

    /// Step `t` of the run of `policy` on `graph`, `fault` the injected fault (the demo knows its
    /// onset; the detector is not told), `status` the detector's after the step.
    pub fn step(&mut self, policy: &HostPolicy<'_>, graph: &RobotGraph, fault: Option<Injection>, t: usize, status: Option<&Status>) {
        if let Some(f) = fault.filter(|f| f.onset == t) {
            self.text += &format!("step {t}: fault {} starts (injected; the detector is not told)\n", FaultName::of(f, graph));
        }
        let Some(s) = status else { return };
        let (Some(alarm), Some(sus)) = (s.alarm_step, s.suspect) else { return };
        let now = (sus.fault, sus.mode.map(|m| std::mem::discriminant(&m)));
        let changed = self.last.is_none_or(|(f, m)| (f, m.map(|m| std::mem::discriminant(&m))) != now);
        if self.alarm.is_some() && (!changed || self.revisions >= Self::MAX_REVISIONS) {
            return;
        }
        let verdict = if s.verdict == Verdict::ConditionsChanged { " — conditions changed rather than one fault" } else { "" };
        let what = suspect_name(graph, sus.fault, sus.mode);
        let assessment = match policy.assess(sus.fault, sus.mode.unwrap_or(Mode::Zero), None) {
            Ok(a) => {
                format!(", expected loss {} — {}{}", a.loss_text(), a.level_span(), if sus.mode.is_none() { " (as if lost)" } else { "" })
            }
            Err(e) => format!(" (no assessment: {e})"),
        };
        let onset = format!("onset ≈ step {}", sus.onset);
        if self.alarm.is_none() {
            self.text += &format!("step {t}: ALARM — {what} (p {:.2}, {onset}){assessment}{verdict}\n", s.confidence);
            self.alarm = Some(alarm);
        } else {
            self.revisions += 1;
            self.text += &format!("step {t}: revised — {what} (p {:.2}, {onset}){assessment}{verdict}\n", s.confidence);
        }
        self.last = Some((sus.fault, sus.mode));
    }

    /// What has been told so far: one line per event, each starting `step T:` (a clip writes
    /// the last ones on its frames).
    pub fn told(&self) -> &str {
        &self.text
    }

    /// The story told, after `steps` steps.
    pub fn finish(mut self, graph: &RobotGraph, fault: Option<Injection>, steps: usize) -> String {
        let head = "detector (the runtime's, from the blob's profile; docs/detect.md):\n";
        if self.alarm.is_none() {
            self.text += &format!(
                "no alarm in {steps} steps{}\n",
                match fault {
                    Some(f) if f.onset < steps => format!(" (the fault {} went unnoticed)", FaultName::of(f, graph)),
                    Some(_) => " (the fault's onset was not reached)".into(),
                    None => String::new(),
                }
            );
        }
        format!("{head}{}", self.text.lines().map(|l| format!("  {l}\n")).collect::<String>())
    }
}
