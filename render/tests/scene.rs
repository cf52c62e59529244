//! MuJoCo's offscreen renderer draws the robot, and the heat of a component reaches its geoms.
use gnrel_models::RobotGraph;
use gnrel_models::robot::BuiltIn;
use gnrel_render::{RenderError, Scene, heat_colour};

/// Pixels whose colour differs between two frames by more than a rounding of the encoder.
fn differing(a: &[u8], b: &[u8]) -> usize {
    a.chunks(3).zip(b.chunks(3)).filter(|(p, q)| p.iter().zip(*q).any(|(x, y)| x.abs_diff(*y) > 24)).count()
}

#[test]
fn the_robot_is_drawn_in_the_colour_of_its_heat() {
    let robot = BuiltIn::HalfCheetah.robot();
    let model = gnrel_models::sim::load_robot(&robot).expect("model");
    let graph = RobotGraph::for_robot(&robot).expect("graph");
    let components = graph.components.len();
    let (w, h) = (160_u32, 120_u32);
    let mut scene = Scene::new(&model, &graph, w, h).expect("an EGL context (scripts/setup.sh installs Mesa's)");
    assert_eq!(scene.size(), (w, h));
    let qpos = model.qpos0().to_vec();
    let cold = scene.draw(&qpos, &vec![0.0; components]).expect("draw").to_vec();
    let hot = scene.draw(&qpos, &vec![1.0; components]).expect("draw").to_vec();
    assert_eq!(cold.len(), (w * h * 3) as usize);
    // Not a blank frame: the floor, the sky and the robot give it contrast.
    let mean = cold.iter().map(|&v| f64::from(v)).sum::<f64>() / cold.len() as f64;
    let var = cold.iter().map(|&v| (f64::from(v) - mean).powi(2)).sum::<f64>() / cold.len() as f64;
    assert!(var.sqrt() > 20.0, "a flat frame: mean {mean:.0}, spread {:.1}", var.sqrt());
    // The robot is in view: the pixels that change with its heat are its own, ≥ 3 % of the frame.
    let robot_pixels = differing(&cold, &hot);
    assert!(robot_pixels * 100 > 3 * (w * h) as usize, "only {robot_pixels} of {} pixels are the robot's", w * h);
    // And hot is red: where they differ, the hot frame is redder than blue.
    let red = hot.chunks(3).zip(cold.chunks(3)).filter(|(p, q)| p[0] > p[2] && q[2] > q[0]).count();
    assert!(red * 2 > robot_pixels, "{red} of {robot_pixels} robot pixels turned red");
    // Drawing is a function of the state: the same state, the same pixels.
    assert_eq!(scene.draw(&qpos, &vec![0.0; components]).expect("draw"), cold.as_slice());
    // One component hot: fewer pixels change than with all of them.
    let mut one = vec![0.0; components];
    one[0] = 1.0;
    let some = differing(&cold, scene.draw(&qpos, &one).expect("draw"));
    assert!(some > 0 && some < robot_pixels, "{some} pixels changed for one of {components} components, {robot_pixels} for all");
}

#[test]
fn a_state_or_size_that_does_not_fit_is_refused() {
    let robot = BuiltIn::HalfCheetah.robot();
    let model = gnrel_models::sim::load_robot(&robot).expect("model");
    let graph = RobotGraph::for_robot(&robot).expect("graph");
    let components = graph.components.len();
    assert!(matches!(Scene::new(&model, &graph, 4000, 3000), Err(RenderError::TooLarge { .. })));
    assert!(matches!(Scene::new(&model, &graph, 0, 100), Err(RenderError::TooLarge { .. })));
    let mut scene = Scene::new(&model, &graph, 64, 48).expect("scene");
    let qpos = model.qpos0().to_vec();
    assert!(matches!(scene.draw(&qpos[1..], &vec![0.0; components]), Err(RenderError::State { .. })));
    assert!(matches!(scene.draw(&qpos, &[0.0]), Err(RenderError::State { .. })));
    assert!(scene.draw(&qpos, &vec![f32::NAN; components]).is_ok(), "a heat that is not a number is drawn as the coldest");
}

#[test]
fn heat_runs_from_blue_to_red_and_names_are_checked() {
    let [r0, _, b0] = heat_colour(0.0);
    let [r1, _, b1] = heat_colour(1.0);
    assert!(b0 > r0 && r1 > b1);
    assert_eq!(heat_colour(-3.0), heat_colour(0.0));
    assert_eq!(heat_colour(7.0), heat_colour(1.0));
    assert_eq!(gnrel_render::frame_size("480x360"), Ok((480, 360)));
    for bad in ["480", "481x360", "8x8", "480x", "x360", "5000x360"] {
        assert!(gnrel_render::frame_size(bad).is_err(), "{bad}");
    }
    assert!(gnrel_render::clip_name("a/b.MP4", "mp4").is_ok());
    assert!(gnrel_render::clip_name("a/b.gif", "mp4").is_err());
}
