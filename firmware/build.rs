//! Puts the target's memory layout where the linker finds it as `memory.x` — `memory-m4.x`
//! (the Cortex-M4F's MPS2 AN386) or, for `thumbv6m-none-eabi`, `memory-m0.x` (the Cortex-M0
//! micro:bit) — and links with cortex-m-rt's `link.x`. (No `memory.x` lies in the crate's
//! directory: the linker, run there, would find it before this one.)
use std::path::PathBuf;

fn main() {
    let out = PathBuf::from(std::env::var("OUT_DIR").expect("OUT_DIR"));
    let target = std::env::var("TARGET").unwrap_or_default();
    let layout = if target.starts_with("thumbv6m") { "memory-m0.x" } else { "memory-m4.x" };
    std::fs::copy(layout, out.join("memory.x")).expect("memory layout");
    println!("cargo:rustc-link-search={}", out.display());
    println!("cargo:rustc-link-arg=-Tlink.x");
    println!("cargo:rerun-if-changed=memory-m4.x");
    println!("cargo:rerun-if-changed=memory-m0.x");
}
