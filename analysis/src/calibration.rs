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

/// A sweep given to the fit, read and checked.
struct Read {
    points: Vec<Point>,
    /// Its file, resolved (the same file by two paths is one sweep).
    file: PathBuf,
    /// SHA-256 of its bytes (the same sweep copied is one sweep).
    digest: String,
}

/// The `(score, measured band)` points of one sweep, refused unless it is a sweep of `robot`:
/// its `env`, and every fault a distinct fault of that robot's graph, of the kind and target
/// it says.
pub fn points(path: &Path, robot: &gnrel_models::robot::Robot) -> Result<Vec<Point>> {
    Ok(read(path, robot)?.points)
}

fn read(path: &Path, robot: &gnrel_models::robot::Robot) -> Result<Read> {
    let (r, bytes) = FaultsReport::read_with_bytes(path)?;
    r.injections(path, robot)?;
    for f in &r.faults {
        if !(f.predicted.score.is_finite() && f.drop_share.is_finite()) {
            return Err(Error::bad_product(path, format!("fault {:?}: a score or loss that is not a finite number", f.fault)));
        }
    }
    let file = std::fs::canonicalize(path).map_err(|e| Error::Io(gnrel_files::IoError::new(path, e)))?;
    Ok(Read { points: r.points(), file, digest: gnrel_exporter::manifest::sha256_hex(&bytes) })
}

/// Refuses a sweep that is another one of `earlier` (the same file by another path, or a copy).
fn distinct(path: &Path, r: &Read, earlier: &[(PathBuf, Read)], role: &str) -> Result<()> {
    match earlier.iter().find(|(_, e)| e.file == r.file || e.digest == r.digest) {
        Some((p, _)) => Err(Error::BadInput(format!(
            "{}: the same sweep as {} ({role}); a sweep counts once, and a held-out sweep must not be fitted",
            path.display(),
            p.display()
        ))),
        None => Ok(()),
    }
}

/// The blob a calibration starts from: where it was read, its bytes, its robot and thresholds.
pub struct Input<'a> {
    /// The blob's path, as given.
    pub path: &'a Path,
    /// Its bytes (digested into the record).
    pub bytes: &'a [u8],
    /// Its robot.
    pub robot: &'a gnrel_models::robot::Robot,
    /// Its thresholds before the fit.
    pub thresholds: [f32; 3],
}

/// The thresholds under which most faults of the `fitted` sweeps of the input's robot print
/// their measured band, and the record of the fit with each `held_out` sweep's agreement
/// before and after. A sweep both fitted and held out is refused.
pub fn fit(input: &Input<'_>, fitted: &[PathBuf], held_out: &[PathBuf]) -> Result<([f32; 3], Calibration)> {
    let (robot, before) = (input.robot, input.thresholds);
    let mut all = Vec::new();
    let mut sweeps = Vec::new();
    let mut read_so_far: Vec<(PathBuf, Read)> = Vec::new();
    for f in fitted {
        let r = read(f, robot)?;
        distinct(f, &r, &read_so_far, "given twice as --faults")?;
        sweeps.push(Sweep { faults: f.display().to_string(), points: r.points.len() });
        all.extend(r.points.iter().copied());
        read_so_far.push((f.clone(), r));
    }
    if all.is_empty() {
        return Err(Error::BadInput("the --faults sweeps hold no faults: there is nothing to fit thresholds to".into()));
    }
    let (thresholds, matching) = fit_thresholds(&all);
    let mut held = Vec::new();
    for f in held_out {
        let r = read(f, robot)?;
        distinct(f, &r, &read_so_far, "fitted, or held out already")?;
        let p = &r.points;
        held.push(HeldOut {
            faults: f.display().to_string(),
            matching_before: agreement(p, before),
            matching: agreement(p, thresholds),
            of: p.len(),
        });
        read_so_far.push((f.clone(), r));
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
        input_blob: input.path.display().to_string(),
        input_sha256: gnrel_exporter::manifest::sha256_hex(input.bytes),
    };
    Ok((thresholds, record))
}
