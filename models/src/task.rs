//! What a robot is asked to do: the constants of a locomotion or reaching task, as a robot
//! file's `[task]` gives them ([`crate::robot_file`]), and the pieces they are made of. The
//! engine that runs a task is [`crate::env::Env`].

/// Episode length limit (gymnasium's `max_episode_steps` for the locomotion environments; the
/// longest episode of any environment: the Fetch arm's are [`fetch::EPISODE_STEPS`]).
pub const MAX_EPISODE_STEPS: usize = 1000;

/// Distribution of a reset noise.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Noise {
    /// `scale · N(0, 1)` (HalfCheetah's and Ant's `qvel`).
    Normal,
    /// `U(−scale, scale)` (every `qpos`; Walker2d's, Hopper's and Swimmer's `qvel`).
    Uniform,
}

/// What the forward reward's velocity is the rate of change of.
#[derive(Clone, Debug, PartialEq)]
pub enum Position {
    /// `qpos[i]` (the planar robots' root slider, Swimmer's front tip).
    Qpos(usize),
    /// The x coordinate of a body's frame, `xpos[body].x` (Ant-v5's `main_body`).
    Body(String),
    /// The qpos of a named one-coordinate joint (a slide or hinge); a robot file's
    /// `joint:NAME`, resolved to [`Position::Qpos`] when the file is checked.
    Joint(String),
}

/// The forward reward `weight · v` with `v = Δx / dt`, or with a target velocity `t`
/// `weight · (t − |v − t|)`: it peaks at `t` and pays less for running faster (a walking gait,
/// not a sprint).
#[derive(Clone, Debug, PartialEq)]
pub struct Forward {
    /// Its weight.
    pub weight: f64,
    /// What x is.
    pub of: Position,
    /// The velocity the term peaks at (m/s; finite, > 0), if any.
    pub target: Option<f64>,
}

impl Forward {
    /// The term for a forward velocity `v`.
    pub fn reward(&self, v: f64) -> f64 {
        match self.target {
            None => self.weight * v,
            Some(t) => self.weight * (t - (v - t).abs()),
        }
    }
}

/// The contact cost `weight · Σ clip(cfrc_ext, lo, hi)²` over every body (Ant-v5).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactCost {
    /// Its weight.
    pub weight: f64,
    /// The interval each contact force is clipped to.
    pub clip: (f64, f64),
}

/// A state element (or elements) a healthy range bounds.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum StateRef {
    /// `qpos[i]`.
    Qpos(usize),
    /// The qpos of a named one-coordinate joint; resolved to [`StateRef::Qpos`] when the
    /// robot file is checked.
    Joint(String),
    /// Every element of gymnasium's `state_vector()[from..]`, `[qpos, qvel][from..]` unclipped.
    State {
        /// The first element.
        from: usize,
    },
    /// The height of a body's frame, `xpos[body].z` (m): a trunk that must stay up.
    Height(String),
    /// How upright a body is: the world-z component of its z axis, `xmat[body][8]` (1 upright,
    /// 0 on its side, −1 upside down).
    Upright(String),
}

impl StateRef {
    /// The body a height or uprightness range reads.
    pub fn body(&self) -> Option<&str> {
        match self {
            StateRef::Height(b) | StateRef::Upright(b) => Some(b),
            _ => None,
        }
    }
}

/// What the control cost `weight · Σ c²` squares.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CtrlCostOf {
    /// The control as commanded (gymnasium's `Σ action²`): torque units for a motor, target
    /// angles for a position servo.
    Ctrl,
    /// The control's offset from its action's center (`robot::ActionLayout`): for a servo,
    /// how far its target is from the home pose.
    Offset,
}

/// One healthy range: `lo < x < hi` (open, Walker2d and Hopper) or `lo ≤ x ≤ hi` (closed,
/// Ant), as gymnasium's code compares.
#[derive(Clone, Debug, PartialEq)]
pub struct HealthRange {
    /// What is bounded.
    pub of: StateRef,
    /// Lower bound.
    pub lo: f64,
    /// Upper bound.
    pub hi: f64,
    /// Whether the bounds are included.
    pub closed: bool,
}

impl HealthRange {
    pub(crate) fn holds(&self, x: f64) -> bool {
        if self.closed { self.lo <= x && x <= self.hi } else { self.lo < x && x < self.hi }
    }
}

/// The "healthy" condition of the robots that can fall: every range holds (and, with
/// `finite`, every element of `[qpos, qvel]` is finite; with `ground_contact`, none of those
/// bodies touches the ground).
#[derive(Clone, Debug, PartialEq)]
pub struct Health {
    /// Reward per step while healthy.
    pub healthy_reward: f64,
    /// Whether the episode ends when the robot is unhealthy.
    pub terminate_when_unhealthy: bool,
    /// Whether every state element must be finite.
    pub finite: bool,
    /// The ranges.
    pub ranges: Vec<HealthRange>,
    /// Bodies that may not touch the ground — a geom of the world body: the floor and anything
    /// fixed to it (a trunk or a head on the floor is a fall, whatever its height says).
    pub ground_contact: Vec<String>,
}

/// What a reaching task's point is.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Point {
    /// A body's frame origin (`xpos`).
    Body(String),
    /// A site (`site_xpos`).
    Site(String),
}

/// A robot file's `reach` template: a point of the robot to a goal sampled uniformly in a box
/// at every reset; reward `−‖point − goal‖` (m) per step, success within `radius`.
#[derive(Clone, Debug, PartialEq)]
pub struct Reach {
    /// The point that must reach the goal.
    pub point: Point,
    /// The goal box's low corner (world frame, m).
    pub goal_low: [f64; 3],
    /// Its high corner.
    pub goal_high: [f64; 3],
    /// The success radius (m).
    pub radius: f64,
}

/// Constants of one robot file's task: a robot file's `[task]` ([`crate::robot_file`]):
/// locomotion (`reach` = `None`) or reaching.
#[derive(Clone, Debug, PartialEq)]
pub struct Task {
    /// MuJoCo steps per environment step.
    pub frame_skip: usize,
    /// Steps of an episode (the time limit, at most [`MAX_EPISODE_STEPS`]).
    pub episode_steps: usize,
    /// The forward-velocity reward.
    pub forward: Forward,
    /// Weight of the control cost `Σ a²`.
    pub ctrl_cost_weight: f64,
    /// What the control cost squares.
    pub ctrl_cost_of: CtrlCostOf,
    /// The keyframe a reset starts from (its qpos, qvel and ctrl, then the reset noise);
    /// `None`: the model's `qpos0` at rest, gymnasium's reset.
    pub keyframe: Option<String>,
    /// The contact cost, for robots that pay one.
    pub contact_cost: Option<ContactCost>,
    /// Scale of the reset noise.
    pub reset_noise_scale: f64,
    /// Distribution of the qpos reset noise.
    pub qpos_noise: Noise,
    /// Distribution of the qvel reset noise.
    pub vel_noise: Noise,
    /// Healthy condition, for robots that can fall.
    pub health: Option<Health>,
    /// The reaching task, for the `reach` template (then the forward reward is unused).
    pub reach: Option<Reach>,
}

impl Task {
    /// The first `joint:NAME` reference still in the task: none once a robot file is loaded
    /// ([`crate::robot_file::check_model`] resolves them to qpos indices on the model) or for
    /// the built-in files, which index qpos directly (tested).
    pub fn unresolved_joint(&self) -> Option<&str> {
        let forward = match &self.forward.of {
            Position::Joint(name) => Some(name.as_str()),
            _ => None,
        };
        let range = || {
            self.health.iter().flat_map(|h| &h.ranges).find_map(|r| if let StateRef::Joint(n) = &r.of { Some(n.as_str()) } else { None })
        };
        forward.or_else(range)
    }
}
