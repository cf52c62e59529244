//! `gnrel compare BASE.gnrl OTHER.gnrl --out DIR [--episodes N] [--seed S] [--every K]
//! [--faults BASE/faults.json OTHER/faults.json]`: two blobs of one robot side by side — a
//! quantised twin against its f32 source, a retrained policy against the shipped one. Writes
//! `DIR/compare.json` (`gnrel_analysis::compare::CompareReport`) and prints its summary:
//! actions and relevance on the same recorded inputs, both closed loops on the same seeds, and,
//! with `--faults`, how much of what the runtime prints about faults is preserved (Kendall's τ
//! of the scores, the share of unchanged levels, the faults that changed).
use super::shared::{BadInput, PolicyFile, bad_input, check_outputs, print_stdout};
use anyhow::Result;
use gnrel_analysis::compare::{Blob, compare, faults_agreement};
use gnrel_analysis::faults::FaultsReport;
use gnrel_exporter::manifest::sha256_hex;
use gnrel_files::{ReportDir, Staged};
use gnrel_models::robot::Robot;
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The reference blob (.gnrl).
    base: PathBuf,
    /// The blob compared with it (same robot and network).
    other: PathBuf,
    /// The report directory (compare.json).
    #[arg(long)]
    out: PathBuf,
    /// Closed-loop episodes of each blob (and of BASE's recorded inputs).
    #[arg(long, default_value_t = 10)]
    episodes: usize,
    /// Seed of the first episode (episode k uses seed + k).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Compare on every K-th observation of BASE's episodes.
    #[arg(long, default_value_t = 5)]
    every: usize,
    /// Two `gnrel faults` sweeps, BASE's then OTHER's, on the same seeds and episodes.
    #[arg(long, num_args = 2, value_names = ["BASE_FAULTS", "OTHER_FAULTS"])]
    faults: Vec<PathBuf>,
    /// Replace an existing report.
    #[arg(long)]
    force: bool,
}

pub fn run(a: Args, given: Option<&Robot>) -> Result<()> {
    if !(1..=super::shared::MAX_EPISODES).contains(&a.episodes) {
        bad_input!("--episodes must be in 1..={}, got {}", super::shared::MAX_EPISODES, a.episodes);
    }
    if a.every == 0 {
        bad_input!("--every must be at least 1");
    }
    let out = a.out.join("compare.json");
    let mut inputs = vec![a.base.as_path(), a.other.as_path()];
    inputs.extend(a.faults.iter().map(PathBuf::as_path));
    check_outputs(&inputs, &[("compare.json", out.as_path())], a.force)?;
    let (fb, fo) = (PolicyFile::read(&a.base)?, PolicyFile::read(&a.other)?);
    let (pb, po) = (fb.parse()?, fo.parse()?);
    let (nb, no) = (a.base.display().to_string(), a.other.display().to_string());
    let robot = super::shared::robot_of(&pb, &nb, given)?;
    if super::shared::robot_of(&po, &no, given)? != robot || pb.dims() != po.dims() {
        bad_input!("{no} is not a policy of {nb}'s robot and network ({})", pb.robot());
    }
    let faults = match a.faults.as_slice() {
        [] => None,
        [sb, so] => {
            let (rb, rbo) = (FaultsReport::read(sb)?, FaultsReport::read(so)?);
            for (r, path, blob, name) in [(&rb, sb, &fb, &nb), (&rbo, so, &fo, &no)] {
                if r.policy_sha256.as_deref() != Some(sha256_hex(blob.bytes()).as_str()) {
                    return Err(BadInput(format!("{}: not a sweep of {name} (its policy_sha256 is another blob's)", path.display())).into());
                }
            }
            Some(faults_agreement(&rb, &sb.display().to_string(), &rbo, &so.display().to_string())?)
        }
        _ => bad_input!("--faults takes two sweeps: BASE's then OTHER's"),
    };
    let _dir = ReportDir::open(&a.out)?;
    check_outputs(&inputs, &[("compare.json", out.as_path())], a.force)?;
    let base = Blob { policy: &pb, name: nb, bytes: fb.bytes() };
    let other = Blob { policy: &po, name: no, bytes: fo.bytes() };
    let report = compare(&base, &other, &robot, (a.episodes, a.seed), a.every, faults)?;
    gnrel_files::commit_all(vec![Staged::holding(&out, report.to_json().as_bytes())?])?;
    print_stdout(&format!("{}report: {}\n", report.text(), out.display()))
}
