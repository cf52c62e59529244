//! Prints the shape figures of a configuration: parameters, weight bytes, blob bytes, MACs
//! of act and of the relevance matrix. `dims ROBOT WIDTH`.
use gnrel_benches::{relevance_macs, setup};
use gnrel_models::robot::Robot;
use gnrel_runtime::{Accumulator, Policy, Relevance, RelevanceWorkspace, Workspace};

/// RAM of the runtime's state types at capacity `<8, 7, W, 6, 6>`.
fn ram<const W: usize>() -> (usize, usize, usize, usize, usize) {
    (
        Workspace::<8, 7, W, 6, 6>::BYTES,
        RelevanceWorkspace::<8, 7, W, 6, 6>::BYTES,
        Relevance::<8, 7, 6, 6>::BYTES,
        Accumulator::<8, 6>::BYTES,
        core::mem::size_of::<Policy<'static, 8, 7, W, 6, 6>>(),
    )
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let robot = Robot::from_name(args.get(1).map_or("half-cheetah", String::as_str)).expect("robot");
    let width: usize = args.get(2).map_or("64", String::as_str).parse().expect("width");
    let (blob, _, d) = setup(&robot, width, 1);
    let (ws, rws, rel, acc, pol) = match width {
        32 => ram::<32>(),
        64 => ram::<64>(),
        128 => ram::<128>(),
        256 => ram::<256>(),
        _ => (0, 0, 0, 0, 0),
    };
    println!(
        "robot={} width={width} params={} weight_bytes={} blob_bytes={} act_flop={} relevance_flop={} workspace_ram={ws} relevance_workspace_ram={rws} relevance_ram={rel} accumulator_ram={acc} policy_ram={pol}",
        robot.id(),
        d.parameters(),
        4 * d.parameters(),
        blob.len(),
        2 * d.act_macs(),
        2 * relevance_macs(&d)
    );
}
