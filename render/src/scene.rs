//! One robot state drawn by MuJoCo's offscreen renderer, its components tinted by their heat.
use crate::RenderError;
use gnrel_models::RobotGraph;
use mujoco_rs::prelude::*;
use mujoco_rs::renderer::MjRenderer;

/// The colour of a heat in \[0, 1\] (blue, cyan, yellow, red: a component's relevance share over
/// the largest share of the step).
pub fn heat_colour(heat: f32) -> [f32; 3] {
    const STOPS: [[f32; 3]; 4] = [[0.19, 0.27, 0.82], [0.10, 0.75, 0.85], [0.98, 0.84, 0.20], [0.90, 0.15, 0.10]];
    let x = if heat.is_finite() { heat.clamp(0.0, 1.0) } else { 0.0 } * (STOPS.len() - 1) as f32;
    let i = (x as usize).min(STOPS.len() - 2);
    let f = x - i as f32;
    let (a, b) = (STOPS[i], STOPS[i + 1]);
    [a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1]), a[2] + f * (b[2] - a[2])]
}

/// The radius of the robot at its initial pose: the largest distance of a geom of a body other
/// than the world's from the root body's centre of mass, plus the geom's bounding radius (the
/// model's own extent counts the floor).
fn robot_radius(model: &MjModel) -> f64 {
    let mut data = MjData::new(model);
    data.forward();
    let centre = data.subtree_com().get(1).copied().unwrap_or_default();
    let far = model
        .geom_bodyid()
        .iter()
        .zip(data.geom_xpos())
        .zip(model.geom_rbound())
        .filter(|((b, _), _)| **b > 0)
        .map(|((_, x), r)| ((x[0] - centre[0]).powi(2) + (x[1] - centre[1]).powi(2) + (x[2] - centre[2]).powi(2)).sqrt() + r)
        .fold(0.0_f64, f64::max);
    if far.is_finite() && far > 0.05 { far } else { model.stat().extent }
}

/// A renderer of one robot: a copy of its compiled model (whose geom colours it changes), the
/// offscreen renderer, and which component each geom belongs to.
pub struct Scene {
    model: MjModel,
    renderer: MjRenderer,
    /// Each geom's colour as compiled.
    base: Vec<[f32; 4]>,
    /// The component of each geom: its body's node's in the robot's graph (none for the
    /// world's).
    component: Vec<Option<usize>>,
    components: usize,
    size: (u32, u32),
}

impl Scene {
    /// A `width × height` renderer of `model` (the robot's, as it runs: `Env::model`) with
    /// `graph` (its components, by body), its camera tracking the robot's root body. Refused when no
    /// OpenGL context can be made ([`RenderError::NoGl`]) or the frame is larger than the
    /// model's offscreen buffer.
    pub fn new(model: &MjModel, graph: &RobotGraph, width: u32, height: u32) -> Result<Self, RenderError> {
        let global = &model.vis().global;
        let (max_width, max_height) = (u32::try_from(global.offwidth).unwrap_or(0), u32::try_from(global.offheight).unwrap_or(0));
        if width == 0 || height == 0 || width > max_width || height > max_height {
            return Err(RenderError::TooLarge { width, height, max_width, max_height });
        }
        let mut model = model.clone();
        // A 1,024-pixel shadow map and no multisampling: on Mesa's software renderer they halve
        // the Go1's time per 480×360 frame (0.80 s → 0.39 s; docs/render.md, "Cost").
        let q = &mut model.vis_mut().quality;
        (q.shadowsize, q.offsamples) = (1024, 0);
        // The root body (body 1) is tracked; a model of the world alone gets the free camera.
        let mut camera = if model.ffi().nbody > 1 { MjvCamera::new_tracking(1) } else { MjvCamera::new_free(&model) };
        camera.distance = 3.2 * robot_radius(&model);
        camera.elevation = -18.0;
        camera.azimuth = 135.0;
        let renderer = MjRenderer::builder()
            .width(width)
            .height(height)
            .camera(camera)
            .build(&model)
            .map_err(|e| RenderError::NoGl(format!("{e}: {e:?}")))?;
        let base = model.geom_rgba().to_vec();
        let component = model
            .geom_bodyid()
            .iter()
            .map(|&b| usize::try_from(b).ok().and_then(|b| graph.nodes.get(b)).and_then(|n| n.component))
            .collect();
        Ok(Scene { model, renderer, base, component, components: graph.components.len(), size: (width, height) })
    }

    /// Width and height of a frame.
    pub fn size(&self) -> (u32, u32) {
        self.size
    }

    /// Draws the robot at `qpos`, component `c`'s geoms in [`heat_colour`]`(heat[c])` (their
    /// own alpha kept: a hidden collision geom stays hidden): RGB, row-major from the top.
    pub fn draw(&mut self, qpos: &[f64], heat: &[f32]) -> Result<&[u8], RenderError> {
        let want = self.model.ffi().nq as usize;
        if qpos.len() != want || heat.len() != self.components {
            return Err(RenderError::State { got: qpos.len(), want, heat: heat.len(), components: self.components });
        }
        for ((rgba, base), c) in self.model.geom_rgba_mut().iter_mut().zip(&self.base).zip(&self.component) {
            *rgba = match c {
                Some(c) => {
                    let [r, g, b] = heat_colour(heat[*c]);
                    [r, g, b, base[3]]
                }
                None => *base,
            };
        }
        let mut data = MjData::new(&self.model);
        data.qpos_mut().copy_from_slice(qpos);
        data.forward();
        let draw = |e: mujoco_rs::renderer::RendererError| RenderError::Draw(format!("{e}: {e:?}"));
        self.renderer.sync_data(&mut data).map_err(draw)?;
        self.renderer.render().map_err(draw)?;
        self.renderer.rgb_flat().ok_or_else(|| RenderError::Draw("the renderer kept no RGB image".into()))
    }
}
