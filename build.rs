//! Shared build script of every package whose binaries link MuJoCo.
//!
//! mujoco-rs links `libmujoco.so` from `MUJOCO_DYNAMIC_LINK_DIR` but sets no rpath, so a
//! binary would need `LD_LIBRARY_PATH` at run time. This script adds that directory (made
//! absolute by `.cargo/config.toml`) as the rpath of this package's binaries, tests and
//! benches, and stops the build with the fixing command when set-up has not run.
use std::path::Path;

fn main() {
    println!("cargo::rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    let Some(dir) = std::env::var_os("MUJOCO_DYNAMIC_LINK_DIR") else {
        panic!(
            "MUJOCO_DYNAMIC_LINK_DIR is not set: build from the repository (its .cargo/config.toml \
             sets it) after running scripts/setup.sh"
        );
    };
    let dir = Path::new(&dir);
    let lib = dir.join("libmujoco.so");
    println!("cargo::rerun-if-changed={}", lib.display());
    if !lib.exists() {
        panic!(
            "MuJoCo is not set up ({} is missing). Run `scripts/setup.sh` (or either README \
             command, which runs it) to install the pinned mujoco==3.17.0 wheel and link it.",
            lib.display()
        );
    }
    println!("cargo::rustc-link-arg=-Wl,-rpath,{}", dir.display());
}
