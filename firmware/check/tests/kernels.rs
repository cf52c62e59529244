//! Every build of the float passes prints the same check: the shipped policies, their f16 and
//! int8 twins, every step's action, relevance matrix and absorbed relevance, every fault's
//! severity, assessment and detector status, as f32 bits — the host check (`src/bin/host.rs`)
//! on the portable (SSE2) build and, where this CPU has it, the AVX2 one (`gnrel_runtime::cpu`).
use gnrel_firmware_check::CASES;
use gnrel_runtime::Kernels;
use std::process::Command;

fn check(kernels: Kernels) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_host")).args(["--kernels", kernels.name()]).output().expect("run the host check");
    assert!(out.status.success(), "the host check on {}: {}", kernels.name(), String::from_utf8_lossy(&out.stderr));
    String::from_utf8(out.stdout).expect("text")
}

#[test]
fn every_build_prints_the_same_bits() {
    let portable = check(Kernels::Portable);
    assert!(portable.lines().count() > 500, "the check ran every policy");
    if !Kernels::Avx2.available() {
        eprintln!("this CPU has no AVX2: only the portable build was run");
        return;
    }
    let avx2 = check(Kernels::Avx2);
    for (n, (p, a)) in portable.lines().zip(avx2.lines()).enumerate() {
        assert_eq!(p, a, "line {n} differs between the portable and the AVX2 build");
    }
    assert_eq!(portable, avx2);
}

#[test]
fn a_build_the_cpu_lacks_is_refused() {
    let blob = CASES[0].blob;
    let mut policy = gnrel_firmware_check::ShippedPolicy::parse(blob).expect("shipped blob");
    assert_eq!(policy.kernels(), Kernels::detect(), "a parsed policy runs the fastest build");
    for k in Kernels::ALL {
        let before = policy.kernels();
        match policy.set_kernels(k) {
            Ok(()) => assert!(k.available() && policy.kernels() == k),
            Err(e) => {
                assert!(!k.available());
                assert_eq!(policy.kernels(), before, "a refused build leaves the policy's");
                assert!(e.to_string().contains(k.name()));
            }
        }
    }
    assert!(Kernels::Portable.available());
}
