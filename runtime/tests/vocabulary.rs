//! The fault vocabulary's one name and one parser: every mode of either kind is read back from
//! what it writes, and what no mode writes is refused.
use gnrel_runtime::{Fault, Mode};

#[test]
fn every_mode_reads_back_from_what_it_writes() {
    let (s, a) = (Fault::Sensor(2), Fault::Actuator(1));
    let cases = [
        (s, Mode::Zero, "occluded"),
        (a, Mode::Zero, "blocked"),
        (s, Mode::Stuck, "stuck"),
        (a, Mode::Stuck, "stuck"),
        (s, Mode::Noisy(0.5), "noisy=0.5"),
        (s, Mode::Biased(-1.25), "bias=-1.25"),
        (a, Mode::Weak(0.3), "weak=0.3"),
        (a, Mode::Locked, "locked"),
        (a, Mode::Limp, "limp"),
    ];
    for (fault, mode, text) in cases {
        assert_eq!(mode.written(fault).to_string(), text);
        assert_eq!(Mode::parse(fault, text), Some(mode), "{text}");
    }
    assert_eq!(format!("{:.2}", Mode::Noisy(0.53125).written(s)), "noisy=0.53");
    assert_eq!(format!("{:.2}", Mode::Locked.written(a)), "locked");
}

#[test]
fn what_no_mode_writes_is_refused() {
    let (s, a) = (Fault::Sensor(0), Fault::Actuator(0));
    for (fault, text) in [
        (s, "blocked"),
        (a, "occluded"),
        (a, "noisy=0.5"),
        (s, "weak=0.5"),
        (s, "locked"),
        (a, "weak=1.5"),
        (s, "noisy=-1"),
        (s, "bias=101"),
        (s, "noisy=nan"),
        (s, "noisy="),
        (s, "stuck=1"),
        (a, "zero"),
        (s, "biased=1"),
    ] {
        assert_eq!(Mode::parse(fault, text), None, "{text}");
    }
}

/// The detector's parameter list names every field once, in kebab-case for its flag, and each
/// entry reads and sets its own field only; a text that is not a number of the field's type is
/// refused, the field unchanged.
#[test]
fn every_detector_parameter_is_listed_once_and_sets_its_own_field() {
    use gnrel_runtime::DetectorParams;
    let params = DetectorParams::PARAMS;
    for (i, p) in params.iter().enumerate() {
        assert_eq!(p.flag, p.name.replace('_', "-"));
        assert!(params[..i].iter().all(|q| q.name != p.name), "{} twice", p.name);
        let mut set = DetectorParams::DEFAULT;
        assert!((p.set)(&mut set, "7"));
        for q in &params {
            let want = if q.name == p.name { 7.0 } else { (q.get)(&DetectorParams::DEFAULT) };
            assert_eq!((q.get)(&set), want, "setting {} changed {}", p.name, q.name);
        }
        assert!(!(p.set)(&mut set, "seven") && (p.get)(&set) == 7.0);
    }
    // Eight fields, eight entries: a new field without an entry fails here.
    assert_eq!(params.len(), 8);
    assert_eq!(core::mem::size_of::<DetectorParams>(), 7 * 4 + 4);
}
