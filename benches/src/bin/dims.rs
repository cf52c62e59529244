//! Prints the shape figures of a configuration: parameters, weight bytes, blob bytes, MACs
//! of act and of the relevance matrix. `dims ROBOT WIDTH`.
use gnrel_benches::{relevance_macs, setup};
use gnrel_models::robot::Robot;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let robot = Robot::from_name(args.get(1).map_or("half-cheetah", String::as_str)).expect("robot");
    let width: usize = args.get(2).map_or("64", String::as_str).parse().expect("width");
    let (blob, _, d) = setup(robot, width, 1);
    println!(
        "robot={} width={width} params={} weight_bytes={} blob_bytes={} act_flop={} relevance_flop={}",
        robot.id(),
        d.parameters(),
        4 * d.parameters(),
        blob.len(),
        2 * d.act_macs(),
        2 * relevance_macs(&d)
    );
}
