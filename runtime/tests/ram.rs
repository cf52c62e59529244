//! The RAM figures the docs state (HalfCheetah capacities `<8, 7, W, 6, 6>`): an act-only
//! robot needs only the `Workspace`; relevance adds its own scratch and result.
use gnrel_runtime::{Accumulator, Relevance, RelevanceWorkspace, Workspace};

#[test]
fn documented_ram_figures() {
    let figures = [
        ("Workspace w64", Workspace::<8, 7, 64, 6, 6>::BYTES),
        ("Workspace w32", Workspace::<8, 7, 32, 6, 6>::BYTES),
        ("RelevanceWorkspace w64", RelevanceWorkspace::<8, 7, 64, 6, 6>::BYTES),
        ("RelevanceWorkspace w32", RelevanceWorkspace::<8, 7, 32, 6, 6>::BYTES),
        ("Relevance", Relevance::<8, 7, 6, 6>::BYTES),
        ("Accumulator", Accumulator::<8, 6>::BYTES),
    ];
    for (name, bytes) in figures {
        eprintln!("{name}: {bytes} B");
    }
    assert_eq!(figures.map(|f| f.1), [17_856, 9_152, 34_584, 17_368, 2_440, 408]);
}
