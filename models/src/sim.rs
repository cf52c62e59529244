//! Loading compiled MuJoCo models, and MuJoCo's log output.
//!
//! MJCF files are read from the gymnasium package installed by `scripts/setup.sh`
//! (`.mujoco/assets`, a link into the venv), never from copies in this repository. The
//! directory is `$GNREL_ASSETS_DIR` at run time if set, else the one baked in at build time.
//!
//! MuJoCo messages go through [`install_log_handler`]: warnings and errors are written to
//! stderr, prefixed `MuJoCo warning:` / `MuJoCo error:`. mujoco-rs ends the process after an
//! error message (MuJoCo cannot continue after one), so the text is printed before that
//! happens and the user always sees what was wrong. Errors returned by MuJoCo (for example a
//! malformed MJCF file) come back as [`Error::ModelLoad`] with MuJoCo's own text instead.
use crate::error::Error;
use crate::robot::Robot;
use mujoco_rs::prelude::*;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, Once};

/// An assets directory: `$VAR` at run time if set, else `baked` (the value at build time);
/// it must hold `probe`.
fn asset_dir(var: &str, baked: Option<&str>, probe: &str, package: &str) -> Result<PathBuf, Error> {
    let dir = std::env::var_os(var)
        .map(PathBuf::from)
        .or_else(|| baked.map(PathBuf::from))
        .ok_or_else(|| Error::Setup { what: format!("{var} is not set") })?;
    if dir.join(probe).is_file() {
        Ok(dir)
    } else {
        Err(Error::Setup { what: format!("{package}'s MJCF assets are not at {}", dir.display()) })
    }
}

/// Directory holding gymnasium's MJCF assets.
pub fn assets_dir() -> Result<PathBuf, Error> {
    asset_dir("GNREL_ASSETS_DIR", option_env!("GNREL_ASSETS_DIR"), "half_cheetah.xml", "gymnasium")
}

/// Directory holding gymnasium-robotics' MJCF assets (the Fetch arm): `$GNREL_ROBOTICS_ASSETS_DIR`
/// at run time if set, else the one baked in at build time (`.mujoco/robotics-assets`, a link
/// into the venv's `gymnasium_robotics/envs/assets`).
pub fn robotics_assets_dir() -> Result<PathBuf, Error> {
    asset_dir("GNREL_ROBOTICS_ASSETS_DIR", option_env!("GNREL_ROBOTICS_ASSETS_DIR"), "fetch/reach.xml", "gymnasium-robotics")
}

/// Directory holding MuJoCo Menagerie's robots, one directory each (`unitree_go1/`,
/// `franka_emika_panda/`, `unitree_h1/`, …): `$GNREL_MENAGERIE_DIR` at run time if set, else the
/// one baked in at build time (`.mujoco/menagerie`, which `scripts/setup.sh` fills with links
/// into the pinned asset wheels).
pub fn menagerie_dir() -> Result<PathBuf, Error> {
    asset_dir("GNREL_MENAGERIE_DIR", option_env!("GNREL_MENAGERIE_DIR"), "unitree_go1/go1.xml", "MuJoCo Menagerie")
}

/// Path of a robot's MJCF file.
pub fn model_path(robot: &Robot) -> Result<PathBuf, Error> {
    mjcf_path(&robot.spec().mjcf)
}

/// Path of an MJCF file: inside an installed package's assets, or on disk.
pub fn mjcf_path(mjcf: &crate::robot::Mjcf) -> Result<PathBuf, Error> {
    use crate::robot::{Assets, Mjcf};
    match mjcf {
        Mjcf::Package { assets: Assets::Gymnasium, file } => Ok(assets_dir()?.join(file)),
        Mjcf::Package { assets: Assets::Robotics, file } => Ok(robotics_assets_dir()?.join(file)),
        Mjcf::Package { assets: Assets::Menagerie, file } => Ok(menagerie_dir()?.join(file)),
        Mjcf::Path(path) => Ok(path.clone()),
    }
}

/// The largest MJCF file read (64 MiB: gymnasium's largest is a few hundred kB; meshes are
/// separate files).
pub const MAX_MJCF_BYTES: u64 = 64 << 20;

/// Loads and compiles an MJCF file (a regular file of at most [`MAX_MJCF_BYTES`]); MuJoCo's
/// error text is returned on failure.
pub fn load_xml(path: &Path) -> Result<Arc<MjModel>, Error> {
    load_xml_owned(path).map(Arc::new)
}

/// [`load_xml`], the model owned (for environments that set it up before sharing it).
pub fn load_xml_owned(path: &Path) -> Result<MjModel, Error> {
    install_log_handler();
    let refuse = |message: String| Err(Error::ModelLoad { path: path.to_owned(), message });
    match std::fs::metadata(path) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return refuse("no such file".into()),
        Err(e) => return refuse(e.to_string()),
        Ok(m) if m.is_dir() => return refuse("a directory, not an MJCF file".into()),
        Ok(m) if !m.is_file() => return refuse("not a regular file (a FIFO or device is not read)".into()),
        Ok(m) if m.len() > MAX_MJCF_BYTES => {
            return refuse(format!("{} bytes, more than the {MAX_MJCF_BYTES} an MJCF file may have", m.len()));
        }
        Ok(_) => {}
    }
    // MJCF is XML in UTF-8; names that are not would stop mujoco-rs (it unwraps them as UTF-8).
    let text = match std::fs::read(path).map(String::from_utf8) {
        Ok(Ok(text)) => text,
        Ok(Err(_)) => return refuse("not UTF-8 text (an MJCF file is XML in UTF-8)".into()),
        Err(e) => return refuse(e.to_string()),
    };
    check_model_files(path, &text)?;
    // MuJoCo's XML parser and compiler are not meant to run on two threads at once (a sweep
    // loads one model per fault batch, on every core): one load at a time.
    static LOAD: Mutex<()> = Mutex::new(());
    let _one = LOAD.lock().unwrap_or_else(|e| e.into_inner());
    let model = MjModel::from_xml(path).map_err(|e| Error::ModelLoad {
        path: path.to_owned(),
        message: match e {
            MjModelError::LoadFailed(text) => text,
            other => other.to_string(),
        },
    })?;
    check_physics(&model).map_or(Ok(model), refuse)
}

/// The largest timestep a model may have (s): a second per physics step simulates nothing a
/// policy could control.
pub const MAX_TIMESTEP: f64 = 1.0;

/// What in a compiled model's physics no simulation can run on, named (`None`: nothing): a
/// timestep that is not in (0, [`MAX_TIMESTEP`]] s, a body's mass or inertia that is negative or
/// not finite, an actuator's gear, gain or bias parameter or force range that is not finite
/// (MuJoCo compiles them; a NaN runs until the first step diverges).
pub fn check_physics(model: &MjModel) -> Option<String> {
    let dt = model.opt().timestep;
    if !(dt.is_finite() && dt > 0.0 && dt <= MAX_TIMESTEP) {
        return Some(format!("the timestep is {dt:e} s: a timestep is finite, > 0 and at most {MAX_TIMESTEP} s"));
    }
    let bad = |x: &f64| !x.is_finite();
    for (b, (m, i)) in model.body_mass().iter().zip(model.body_inertia()).enumerate() {
        if bad(m) || *m < 0.0 || i.iter().any(|x| bad(x) || *x < 0.0) {
            return Some(format!("body {b} has mass {m:e} and inertia {i:?}: each is finite and ≥ 0"));
        }
    }
    let parameters = [
        ("gear", model.actuator_gear().iter().map(|v| v.as_slice()).collect::<Vec<_>>()),
        ("gain parameter", model.actuator_gainprm().iter().map(|v| v.as_slice()).collect()),
        ("bias parameter", model.actuator_biasprm().iter().map(|v| v.as_slice()).collect()),
    ];
    for (what, values) in parameters {
        if let Some(u) = values.iter().position(|v| v.iter().any(bad)) {
            return Some(format!("actuator {u} has a {what} that is not finite ({:?})", values[u]));
        }
    }
    let forces = model.actuator_forcerange();
    if let Some(u) = (0..forces.len()).find(|&u| model.actuator_forcelimited()[u] && forces[u].iter().any(|x| x.is_nan())) {
        return Some(format!("actuator {u} has the force range {:?}: a limited force range is a number", forces[u]));
    }
    None
}

/// SHA-256 of a compiled model's physical content: its sizes, options (timestep, gravity,
/// integrator, solver), bodies (tree, poses, masses, inertias), joints and their degrees of
/// freedom (axes, ranges, stiffness, damping, armature, friction loss), geoms (shapes, sizes,
/// poses, friction, contact parameters) and the meshes they use, tendons, equality
/// constraints, actuators (transmission, gear, gain, bias, dynamics, ranges) and keyframes —
/// not names, colours or cameras. Each array is hashed under its name and length, its values as
/// little-endian bytes; equal for one MJCF compiled twice, different for an edited mass, gear or
/// mesh. A blob records it as the model its policy was trained on.
pub fn physics_sha256(model: &MjModel) -> [u8; 32] {
    use sha2::{Digest, Sha256};
    let mut h = Sha256::new();
    let mut put = |name: &str, bytes: &mut dyn Iterator<Item = [u8; 8]>| {
        h.update(name.as_bytes());
        let mut n = 0u64;
        for b in bytes {
            h.update(b);
            n += 1;
        }
        h.update(n.to_le_bytes());
    };
    let f = |v: &[f64]| v.iter().map(|x| x.to_le_bytes()).collect::<Vec<_>>().into_iter();
    let i = |v: &mut dyn Iterator<Item = i64>| v.map(i64::to_le_bytes).collect::<Vec<_>>().into_iter();
    let wide = |v: &[i32]| v.iter().map(|&x| i64::from(x)).collect::<Vec<_>>();
    let m = model.ffi();
    let sizes = [m.nq, m.nv, m.nu, m.na, m.nbody, m.njnt, m.ngeom, m.nmesh, m.ntendon, m.neq, m.nkey, m.nmeshvert, m.nmeshface];
    put("sizes", &mut i(&mut sizes.iter().copied()));
    let o = model.opt();
    let options = [o.timestep, o.impratio, o.tolerance, o.density, o.viscosity, o.o_margin];
    put("opt", &mut f(&options).chain(f(&o.gravity)).chain(f(&o.wind)).chain(f(&o.magnetic)));
    let modes = [
        o.integrator as i64,
        o.cone as i64,
        o.jacobian as i64,
        o.solver as i64,
        i64::from(o.iterations),
        i64::from(o.disableflags),
        i64::from(o.enableflags),
    ];
    put("opt modes", &mut i(&mut modes.into_iter()));
    put("body_parentid", &mut i(&mut wide(model.body_parentid()).into_iter()));
    for (name, v) in [
        ("body_pos", model.body_pos().as_flattened()),
        ("body_quat", model.body_quat().as_flattened()),
        ("body_ipos", model.body_ipos().as_flattened()),
        ("body_iquat", model.body_iquat().as_flattened()),
        ("body_mass", model.body_mass()),
        ("body_inertia", model.body_inertia().as_flattened()),
        ("body_gravcomp", model.body_gravcomp()),
        ("jnt_pos", model.jnt_pos().as_flattened()),
        ("jnt_axis", model.jnt_axis().as_flattened()),
        ("jnt_stiffness", model.jnt_stiffness()),
        ("jnt_range", model.jnt_range().as_flattened()),
        ("jnt_margin", model.jnt_margin()),
        ("jnt_solref", model.jnt_solref().as_flattened()),
        ("jnt_solimp", model.jnt_solimp().as_flattened()),
        ("dof_damping", model.dof_damping()),
        ("dof_armature", model.dof_armature()),
        ("dof_frictionloss", model.dof_frictionloss()),
        ("geom_size", model.geom_size().as_flattened()),
        ("geom_pos", model.geom_pos().as_flattened()),
        ("geom_quat", model.geom_quat().as_flattened()),
        ("geom_friction", model.geom_friction().as_flattened()),
        ("geom_solref", model.geom_solref().as_flattened()),
        ("geom_solimp", model.geom_solimp().as_flattened()),
        ("geom_solmix", model.geom_solmix()),
        ("geom_margin", model.geom_margin()),
        ("geom_gap", model.geom_gap()),
        ("tendon_range", model.tendon_range().as_flattened()),
        ("tendon_stiffness", model.tendon_stiffness()),
        ("tendon_damping", model.tendon_damping()),
        ("tendon_lengthspring", model.tendon_lengthspring().as_flattened()),
        ("eq_data", model.eq_data().as_flattened()),
        ("eq_solref", model.eq_solref().as_flattened()),
        ("actuator_gear", model.actuator_gear().as_flattened()),
        ("actuator_gainprm", model.actuator_gainprm().as_flattened()),
        ("actuator_biasprm", model.actuator_biasprm().as_flattened()),
        ("actuator_dynprm", model.actuator_dynprm().as_flattened()),
        ("actuator_ctrlrange", model.actuator_ctrlrange().as_flattened()),
        ("actuator_forcerange", model.actuator_forcerange().as_flattened()),
        ("key_qpos", model.key_qpos()),
        ("key_qvel", model.key_qvel()),
        ("key_ctrl", model.key_ctrl()),
    ] {
        put(name, &mut f(v));
    }
    let ints: [(&str, Vec<i64>); 16] = [
        ("jnt_type", model.jnt_type().iter().map(|&t| t as i64).collect()),
        ("jnt_bodyid", wide(model.jnt_bodyid())),
        ("jnt_limited", model.jnt_limited().iter().map(|&x| i64::from(x)).collect()),
        ("geom_type", model.geom_type().iter().map(|&t| t as i64).collect()),
        ("geom_bodyid", wide(model.geom_bodyid())),
        ("geom_dataid", wide(model.geom_dataid())),
        ("geom_contype", wide(model.geom_contype())),
        ("geom_conaffinity", wide(model.geom_conaffinity())),
        ("geom_condim", wide(model.geom_condim())),
        ("geom_priority", wide(model.geom_priority())),
        ("mesh_face", wide(model.mesh_face().as_flattened())),
        ("eq_type", model.eq_type().iter().map(|&t| t as i64).collect()),
        (
            "actuator_types",
            model
                .actuator_trntype()
                .iter()
                .zip(model.actuator_dyntype())
                .zip(model.actuator_gaintype())
                .zip(model.actuator_biastype())
                .flat_map(|(((a, b), c), d)| [*a as i64, *b as i64, *c as i64, *d as i64])
                .collect(),
        ),
        ("actuator_trnid", wide(model.actuator_trnid().as_flattened())),
        (
            "actuator_limited",
            model
                .actuator_ctrllimited()
                .iter()
                .zip(model.actuator_forcelimited())
                .flat_map(|(a, b)| [i64::from(*a), i64::from(*b)])
                .collect(),
        ),
        ("tendon_limited", model.tendon_limited().iter().map(|&x| i64::from(x)).collect()),
    ];
    for (name, v) in ints {
        put(name, &mut i(&mut v.into_iter()));
    }
    put("mesh_vert", &mut model.mesh_vert().as_flattened().iter().map(|x| f64::from(*x).to_le_bytes()).collect::<Vec<_>>().into_iter());
    h.finalize().into()
}

/// Loads a robot's model from the installed gymnasium assets.
pub fn load_robot(robot: &Robot) -> Result<Arc<MjModel>, Error> {
    load_xml(&model_path(robot)?)
}

static HOOK: Once = Once::new();

/// Routes MuJoCo's warnings and errors to stderr (idempotent; called by every loader).
pub fn install_log_handler() {
    HOOK.call_once(|| {
        // SAFETY: `Once` runs this before any model of this process exists, so no other
        // thread uses MuJoCo yet; the handler is thread-safe (it only writes to stderr).
        unsafe { set_log_handler(print_message) }
    });
}

/// Warning texts already printed: a warning that every model load repeats (gymnasium's
/// assets use a deprecated compiler attribute) is printed once per process.
static SEEN: Mutex<BTreeSet<String>> = Mutex::new(BTreeSet::new());

fn print_message(message: &MjLogMessage) {
    let level = match message.level() {
        MjtLogLevel::mjLOG_DEBUG | MjtLogLevel::mjLOG_INFO => return,
        MjtLogLevel::mjLOG_WARNING => "warning",
        MjtLogLevel::mjLOG_ERROR => "error",
    };
    if level == "warning"
        && let Ok(mut seen) = SEEN.lock()
        && !seen.insert(message.subject().to_owned())
    {
        return;
    }
    let body = message.body().map(|b| format!("\n{b}")).unwrap_or_default();
    eprintln!("MuJoCo {level}: {}{body}", message.subject());
    if level == "error" {
        eprintln!("gnrel: MuJoCo cannot continue after this error; exiting with status 1");
    }
}

/// `mj_resetData`, then the given state (and time), then `mj_forward`; the lengths are
/// checked against the model.
pub(crate) fn set_state(data: &mut MjData<Arc<MjModel>>, qpos: &[f64], qvel: &[f64], time: Option<f64>) -> Result<(), Error> {
    let (nq, nv) = (data.qpos().len(), data.qvel().len());
    if qpos.len() != nq || qvel.len() != nv {
        return Err(Error::BadState(format!("expected qpos of {nq} and qvel of {nv} values, got {} and {}", qpos.len(), qvel.len())));
    }
    data.reset();
    if let Some(t) = time {
        data.set_time(t);
    }
    data.qpos_mut().copy_from_slice(qpos);
    data.qvel_mut().copy_from_slice(qvel);
    data.forward();
    Ok(())
}

/// The largest file an MJCF file makes MuJoCo read (an included MJCF file, a mesh, a texture,
/// a height field or a skin): 64 MiB (Menagerie's largest mesh is a few MB).
pub const MAX_ASSET_BYTES: u64 = 64 << 20;
/// The deepest chain of `<include>`s followed.
pub const MAX_INCLUDE_DEPTH: usize = 16;
/// The most files one model reads (includes and assets together).
pub const MAX_MODEL_FILES: usize = 4096;

/// Every file MuJoCo would read through the MJCF file at `path` (of text `text`) — its `<include>`s, followed
/// recursively, and the files of its meshes, textures, height fields and skins — checked to be a
/// regular file of at most [`MAX_ASSET_BYTES`] (an included MJCF file also UTF-8) before MuJoCo
/// opens any: a FIFO would hang the load, a device or a huge file would be read whole. A
/// missing file is left to MuJoCo, whose error names it.
pub fn check_model_files(path: &Path, text: &str) -> Result<(), Error> {
    let dir = path.parent().unwrap_or(Path::new("")).to_owned();
    let mut dirs = AssetDirs { mesh: dir.clone(), texture: dir.clone(), main: dir };
    check_mjcf(path, text, &mut dirs, 0, &mut 0)
}

/// Where relative asset paths resolve: the main file's directory, with `<compiler>`'s
/// `assetdir`, `meshdir` and `texturedir` (MuJoCo resolves those and `<include>`s against the
/// main file's directory, whichever file they stand in).
struct AssetDirs {
    main: PathBuf,
    mesh: PathBuf,
    texture: PathBuf,
}

fn check_mjcf(path: &Path, text: &str, dirs: &mut AssetDirs, depth: usize, seen: &mut usize) -> Result<(), Error> {
    let refuse = |message: String| Error::ModelLoad { path: path.to_owned(), message };
    let doc = roxmltree::Document::parse(text).map_err(|e| refuse(format!("not well-formed XML: {e}")))?;
    for node in doc.descendants().filter(roxmltree::Node::is_element) {
        let name = node.tag_name().name();
        if name == "compiler" {
            if let Some(d) = node.attribute("assetdir") {
                (dirs.mesh, dirs.texture) = (dirs.main.join(d), dirs.main.join(d));
            }
            if let Some(d) = node.attribute("meshdir") {
                dirs.mesh = dirs.main.join(d);
            }
            if let Some(d) = node.attribute("texturedir") {
                dirs.texture = dirs.main.join(d);
            }
            continue;
        }
        let base = match name {
            "include" => dirs.main.clone(),
            "mesh" | "hfield" | "skin" => dirs.mesh.clone(),
            "texture" => dirs.texture.clone(),
            _ => continue,
        };
        let files = ["file", "fileright", "fileleft", "fileup", "filedown", "filefront", "fileback"];
        for file in files.iter().filter_map(|a| node.attribute(*a)).filter(|f| !f.is_empty()) {
            let target = base.join(file);
            *seen += 1;
            if *seen > MAX_MODEL_FILES {
                return Err(refuse(format!("it makes MuJoCo read more than {MAX_MODEL_FILES} files")));
            }
            let what = if name == "include" { "included file" } else { name };
            let m = match std::fs::metadata(&target) {
                Err(_) => continue,
                Ok(m) => m,
            };
            let shown = target.display();
            if !m.is_file() {
                return Err(refuse(format!("its {what} {shown} is not a regular file (a FIFO or device is not read)")));
            }
            if m.len() > MAX_ASSET_BYTES {
                return Err(refuse(format!("its {what} {shown} has {} bytes, more than the {MAX_ASSET_BYTES} gnrel reads", m.len())));
            }
            if name == "include" {
                if depth + 1 >= MAX_INCLUDE_DEPTH {
                    return Err(refuse(format!("<include>s nested deeper than {MAX_INCLUDE_DEPTH} ({shown})")));
                }
                let bytes = std::fs::read(&target).map_err(|e| refuse(format!("its included file {shown}: {e}")))?;
                let inner = String::from_utf8(bytes).map_err(|_| refuse(format!("its included file {shown} is not UTF-8 text")))?;
                check_mjcf(&target, &inner, dirs, depth + 1, seen)?;
            }
        }
    }
    Ok(())
}
