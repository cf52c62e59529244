//! Typed errors of the robot-model crate. Every message names what was wrong and what is
//! accepted or how to fix it.
use std::path::PathBuf;

/// Everything that can go wrong while loading, describing or simulating a robot.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// The name matches no supported robot.
    #[error("unknown environment '{name}'; valid names: {valid}")]
    UnknownRobot {
        /// What the user asked for.
        name: String,
        /// The accepted names, comma separated.
        valid: String,
    },
    /// A robot file that cannot be used: `key` is the TOML key (`-` for the file as a whole).
    #[error("robot file {path}: {}{why}", at_key(key))]
    RobotFile {
        /// The robot file.
        path: PathBuf,
        /// The key that is wrong.
        key: String,
        /// What is wrong.
        why: String,
    },
    /// A policy (or run, or report) of one robot given with another robot's file.
    #[error("robot mismatch: {why}")]
    RobotMismatch {
        /// What differs.
        why: String,
    },
    /// A component (body) name that the robot does not have.
    #[error("unknown component '{name}' of {robot}; valid components: {valid}")]
    UnknownComponent {
        /// The robot's gymnasium id.
        robot: String,
        /// What the user asked for.
        name: String,
        /// The valid names, comma separated.
        valid: String,
    },
    /// An actuator name that the robot does not have.
    #[error("unknown actuator '{name}' of {robot}; valid actuators: {valid}")]
    UnknownActuator {
        /// The robot's gymnasium id.
        robot: String,
        /// What the user asked for.
        name: String,
        /// The valid names, comma separated.
        valid: String,
    },
    /// A fault specification that does not parse.
    #[error(
        "invalid fault '{spec}': expected sensor:COMPONENT or actuator:ACTUATOR, optionally with a mode \
         (sensor :occluded, :stuck, :noisy=SIGMA, :bias=B; actuator :blocked, :weak=K, :stuck, :locked, :limp; 0 <= SIGMA <= 100 and \
         -100 <= B <= 100 in units of the feature's nominal spread, 0 <= K <= 1), and optionally @STEP, the step of \
         the episode it starts at (default 0: from the first step)"
    )]
    BadFaultSpec {
        /// The text given.
        spec: String,
    },
    /// A fault mode the actuator's kind does not have (a blocked position servo).
    #[error("invalid fault '{spec}': {actuator} is a {kind}: {why} (docs/faults.md, \"Actuator kinds\")")]
    FaultModeRefused {
        /// The text given.
        spec: String,
        /// The actuator.
        actuator: String,
        /// Its kind's name.
        kind: &'static str,
        /// Why the mode does not apply.
        why: &'static str,
    },
    /// A `--shift` spec that does not parse or is out of range (`crate::shift`).
    #[error("bad shift {spec:?}: {why} (docs/faults.md, \"Domain shift\")")]
    BadShiftSpec {
        /// The text given.
        spec: String,
        /// What is wrong.
        why: String,
    },
    /// The repo-local set-up (venv, MuJoCo link directory, assets) is missing or broken.
    #[error("gnrel set-up is missing or broken: {what}. Run `scripts/setup.sh` to fix it")]
    Setup {
        /// What was found missing.
        what: String,
    },
    /// A noisy or biased sensor fault without the features' nominal spread it is measured in.
    #[error(
        "the fault {fault} is in units of each observation feature's nominal spread: it needs one finite, \
         non-negative spread per feature (given: {given} values for {features} features)"
    )]
    MissingSpread {
        /// The fault as written.
        fault: String,
        /// Observation features of the robot.
        features: usize,
        /// Spreads given.
        given: usize,
    },
    /// The no_std runtime refused to act or explain (e.g. a non-finite observation, or a
    /// network whose weights overflow on the robot's observations).
    #[error("the runtime refused to act: {}{}", .0, overflow_hint(.0))]
    Runtime(gnrel_runtime::RunError),
    /// MuJoCo refused the model file; `message` is MuJoCo's own error text.
    #[error("MuJoCo could not load {path}: {message}")]
    ModelLoad {
        /// The MJCF file.
        path: PathBuf,
        /// MuJoCo's error text.
        message: String,
    },
    /// The compiled model has a feature the graph builder does not support.
    #[error("unsupported model structure: {0}")]
    UnsupportedModel(String),
    /// An action of the wrong length, or with a non-finite element.
    #[error("invalid action: {0}")]
    BadAction(String),
    /// A state (qpos/qvel) of the wrong length.
    #[error("invalid state: {0}")]
    BadState(String),
    /// MuJoCo flagged the simulation as unstable (its `mjWARN_BADQACC` warning) and reset it.
    #[error(
        "simulation diverged at step {step} (t = {time:.4} s): MuJoCo reported {warning} and reset \
         the state; the episode is invalid"
    )]
    Diverged {
        /// Environment step at which it happened.
        step: usize,
        /// Simulation time.
        time: f64,
        /// Which MuJoCo warning fired.
        warning: &'static str,
    },
}

impl Error {
    /// True for errors in what the user gave (a name, a fault, a model file, an action or
    /// state, a blob whose weights overflow on the robot's observations: exit status 2); false
    /// for failures while running (a broken set-up, a diverged simulation: exit status 1).
    pub fn is_bad_input(&self) -> bool {
        match self {
            // A blob whose network overflows on the robot's own observations is bad input.
            Error::Runtime(e) => runtime_overflow(e),
            Error::Setup { .. } | Error::Diverged { .. } => false,
            _ => true,
        }
    }
}

/// True when the runtime's network overflowed on a finite observation: with observations from
/// the simulated robot, the blob's weights are at fault.
fn runtime_overflow(e: &gnrel_runtime::RunError) -> bool {
    matches!(e, gnrel_runtime::RunError::Obs(gnrel_runtime::ObsError::Overflow))
}

fn overflow_hint(e: &gnrel_runtime::RunError) -> &'static str {
    if runtime_overflow(e) {
        " — the policy's weights cannot drive this robot (a finite observation of it overflows the network)"
    } else {
        ""
    }
}

impl From<gnrel_runtime::RunError> for Error {
    fn from(e: gnrel_runtime::RunError) -> Self {
        Error::Runtime(e)
    }
}

impl From<std::convert::Infallible> for Error {
    fn from(e: std::convert::Infallible) -> Self {
        match e {}
    }
}

/// `key: ` before a robot file's refusal, or nothing when it is about the file as a whole (`-`).
fn at_key(key: &str) -> String {
    if key == "-" { String::new() } else { format!("{key}: ") }
}
