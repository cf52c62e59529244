//! The RAM figures the docs state (HalfCheetah capacities `<8, 7, W, 6, 6>`): an act-only
//! robot needs only the `Workspace`; relevance adds its own scratch and result; the detector
//! its own state.
use gnrel_runtime::{Accumulator, Detector, Relevance, RelevanceWorkspace, Workspace};

#[test]
fn documented_ram_figures() {
    let figures = [
        ("Workspace w64", Workspace::<8, 7, 64, 6, 6>::BYTES),
        ("Workspace w32", Workspace::<8, 7, 32, 6, 6>::BYTES),
        ("RelevanceWorkspace w64", RelevanceWorkspace::<8, 7, 64, 6, 6>::BYTES),
        ("RelevanceWorkspace w32", RelevanceWorkspace::<8, 7, 32, 6, 6>::BYTES),
        ("Relevance", Relevance::<8, 7, 6, 6>::BYTES),
        ("Accumulator", Accumulator::<8, 6>::BYTES),
        ("Detector 17 obs", Detector::<17, 8, 6>::BYTES),
        ("Detector 32 obs (the firmware's)", Detector::<32, 8, 6>::BYTES),
    ];
    for (name, bytes) in figures {
        eprintln!("{name}: {bytes} B");
    }
    assert_eq!(figures.map(|f| f.1)[..6], [17_856, 9_152, 34_584, 17_368, 2_472, 408]);
    assert!(figures[6].1 < 2_800 && figures[7].1 < 5_000, "detector RAM");
}
