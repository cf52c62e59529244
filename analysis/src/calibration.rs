//! `gnrel calibrate`'s fit: a blob's severity thresholds fitted to measured sweeps of its robot
//! ([`fit`]), checked on held-out sweeps, as the manifest records it
//! ([`gnrel_exporter::manifest::Calibration`]).
use crate::faults::FaultsReport;
use crate::levels::{Bands, Point, agreement, fit_thresholds};
use crate::{Error, Result};
use gnrel_exporter::manifest::{Calibration, CalibrationBands, HeldOut, Sweep};
use std::path::{Path, PathBuf};

/// How the thresholds are fitted, as the manifest records it.
pub const METHOD: &str = "thresholds [minor, major, critical] between sorted severity scores maximising the faults whose level (Level::of) is their measured band, pooled over the sweeps";

/// The `(score, measured band)` points of one sweep, refused unless it is of `robot`.
pub fn points(path: &Path, robot: &str) -> Result<Vec<Point>> {
    let r = FaultsReport::read(path)?;
    if r.env != robot {
        return Err(Error::bad_product(path, format!("a sweep of {}, the policy is for {robot}", r.env)));
    }
    Ok(r.points())
}

/// The thresholds under which most faults of the `fitted` sweeps of `robot` print their
/// measured band, starting from `before` (the blob's), and the record of the fit with each
/// `held_out` sweep's agreement before and after. A sweep both fitted and held out is refused.
pub fn fit(robot: &str, before: [f32; 3], fitted: &[PathBuf], held_out: &[PathBuf]) -> Result<([f32; 3], Calibration)> {
    let mut all = Vec::new();
    let mut sweeps = Vec::new();
    for f in fitted {
        let p = points(f, robot)?;
        sweeps.push(Sweep { faults: f.display().to_string(), points: p.len() });
        all.extend(p);
    }
    let (thresholds, matching) = fit_thresholds(&all);
    let mut held = Vec::new();
    for f in held_out {
        if fitted.contains(f) {
            return Err(Error::BadInput(format!(
                "{}: given as --faults and as --held-out; a held-out sweep must not be fitted",
                f.display()
            )));
        }
        let p = points(f, robot)?;
        held.push(HeldOut {
            faults: f.display().to_string(),
            matching_before: agreement(&p, before),
            matching: agreement(&p, thresholds),
            of: p.len(),
        });
    }
    let b = Bands::default();
    let record = Calibration {
        method: METHOD.into(),
        bands: CalibrationBands { negligible: b.negligible, minor: b.minor, major: b.major, critical: b.critical },
        sweeps,
        thresholds_before: before.map(f64::from),
        thresholds: thresholds.map(f64::from),
        matching_before: agreement(&all, before),
        matching,
        of: all.len(),
        held_out: held,
        input_blob: String::new(),
        input_sha256: String::new(),
    };
    Ok((thresholds, record))
}
