//! `gnrel graph --env NAME | --robot FILE [--xml FILE] [--out FILE.dot|FILE.png [--force]] [--json]`: the robot's
//! graph as tables (or JSON) on stdout; with `--out`, also its picture (DOT, and PNG beside it
//! when Graphviz is installed), each file written whole or not at all.
use super::shared::{bad_input, check_file_outputs, print_stdout, robot_arg};
use anyhow::Result;
use gnrel_files::{Staged, write_atomic};
use gnrel_models::RobotGraph;
use gnrel_models::robot::Robot;
use std::path::{Path, PathBuf};
use std::process::Command;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Robot, e.g. half-cheetah or HalfCheetah-v5 (also walker2d, hopper, ant, swimmer,
    /// fetch-reach); or give the robot with --robot FILE.
    #[arg(long)]
    env: Option<String>,
    /// Read the MJCF from this file instead of gymnasium's (e.g. a modified robot); the
    /// observation layout of --env applies.
    #[arg(long)]
    xml: Option<PathBuf>,
    /// Also write the picture: DOT here, PNG beside it (same name, .png); or a name ending in
    /// .png: the PNG here (Graphviz `dot` needed), the DOT beside it.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Replace existing picture files.
    #[arg(long)]
    force: bool,
    /// Print the graph as JSON instead of tables.
    #[arg(long)]
    json: bool,
}

pub fn run(args: Args, given: Option<&Robot>) -> Result<()> {
    let Some(robot) = robot_arg(args.env.as_deref(), given)? else { bad_input!("--env NAME or --robot FILE is required") };
    let g = match &args.xml {
        Some(path) => RobotGraph::of_robot(&*gnrel_models::sim::load_xml(path)?, &robot)?,
        None => RobotGraph::for_robot(&robot)?,
    };
    let png_asked = args.out.as_ref().is_some_and(|o| o.extension().is_some_and(|e| e.eq_ignore_ascii_case("png")));
    let (dot, png) = args.out.as_ref().map(|o| (o.with_extension("dot"), o.with_extension("png"))).unzip();
    if png_asked && !Command::new("dot").arg("-V").output().is_ok_and(|o| o.status.success()) {
        bad_input!("--out names a PNG, which Graphviz `dot` draws, and `dot` does not run here: install graphviz, or give --out FILE.dot");
    }
    let _locked = match (&dot, &png) {
        (Some(dot), Some(png)) => {
            let inputs: Vec<&Path> = args.xml.iter().map(PathBuf::as_path).collect();
            let names = if png_asked { [("the DOT", dot.as_path()), ("--out", png)] } else { [("--out", dot.as_path()), ("the PNG", png)] };
            check_file_outputs(&inputs, &names, args.force)?
        }
        _ => Vec::new(),
    };
    let text = if args.json { serde_json::to_string_pretty(&g)? + "\n" } else { tables(&g) };
    print_stdout(&text)?;
    let (Some(dot), Some(png)) = (&dot, &png) else { return Ok(()) };
    write_atomic(dot, g.to_dot().as_bytes())?;
    let staged = Staged::new(png)?;
    match Command::new("dot").arg("-Tpng").arg(dot).arg("-o").arg(staged.tmp_path()).status() {
        Ok(s) if s.success() => {
            staged.commit()?;
            eprintln!("wrote {} and {}", dot.display(), png.display());
        }
        Ok(s) if png_asked => anyhow::bail!("wrote {}, but Graphviz dot failed with {s}: no PNG", dot.display()),
        Ok(s) => eprintln!("wrote {} (Graphviz dot failed with {s}; no PNG)", dot.display()),
        Err(_) => eprintln!("wrote {} (Graphviz dot not installed; no PNG)", dot.display()),
    }
    Ok(())
}

fn tables(g: &RobotGraph) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{}: {} nodes, {} edges, {} components, obs {}, actions {}",
        g.robot,
        g.nodes.len(),
        g.edges.len(),
        g.components.len(),
        g.obs.len(),
        g.actions.len()
    );
    let _ = writeln!(
        s,
        "edge features: {} (qpos slots 0..{}, qvel slots {}..{}); node features: {}",
        g.edge_width, g.edge_qpos_slots, g.edge_qpos_slots, g.edge_width, g.node_width
    );
    let _ = writeln!(s, "\nnodes\n  {:>4}  {:<18} component", "id", "body");
    for n in &g.nodes {
        let _ = writeln!(s, "  {:>4}  {:<18} {}", n.body, n.name, n.component.map_or("- (world)".into(), |c| c.to_string()));
    }
    let _ = writeln!(s, "\nedges (sender -> receiver: joints)");
    for (i, e) in g.edges.iter().enumerate() {
        let joints = if e.welded() {
            "welded (zero features)".to_owned()
        } else {
            e.joints
                .iter()
                .map(|j| format!("{} {:?} qpos@{} qvel@{}", j.name, j.kind, j.qpos_adr, j.qvel_adr))
                .collect::<Vec<_>>()
                .join(", ")
        };
        let _ = writeln!(s, "  {:>3}  {} -> {}: {joints}", i, g.nodes[e.sender].name, g.nodes[e.receiver].name);
    }
    let _ = writeln!(s, "\ncomponents\n  {:>4}  {:<18} obs indices", "id", "name");
    for (i, c) in g.components.iter().enumerate() {
        let _ = writeln!(s, "  {:>4}  {:<18} {:?}", i, c.name, c.obs);
    }
    let _ = writeln!(s, "\nobservation map (index -> component, graph slot, source)");
    for (i, f) in g.obs.iter().enumerate() {
        let _ = writeln!(s, "  {:>4}  {:<12} {:<26} {:?}  {:?}", i, g.components[f.component].name, f.label, f.slot, f.source);
    }
    let _ = writeln!(s, "\naction map (index -> actuator, joint, component, action range, gear, kind)");
    for (i, a) in g.actions.iter().enumerate() {
        let _ = writeln!(
            s,
            "  {:>4}  {:<18} {:<18} {:<12} [{}, {}]  {}  {}",
            i,
            a.actuator,
            a.joint,
            g.components[a.component].name,
            a.ctrl_range[0],
            a.ctrl_range[1],
            a.gear,
            a.kind.name()
        );
    }
    s
}
