//! Every build of the float passes prints the same check: the shipped policies, their f16 and
//! int8 twins, every step's action, relevance matrix and absorbed relevance, every fault's
//! severity, assessment and detector status, as f32 bits — on the portable (SSE2) build and,
//! where this CPU has it, the AVX2 one (`gnrel_runtime::cpu`).
use gnrel_firmware_check::{ANTS, ARMS, AntWork, ArmWork, CASES, GO1S, Go1Work, NoMeter, PANDAS, PandaWork, ShippedWork, run_all};
use gnrel_runtime::Kernels;

fn check(kernels: Kernels) -> String {
    let mut out = String::new();
    let (mut shipped, mut arm, mut ant, mut go1, mut panda) = (
        Box::new(ShippedWork::new()),
        Box::new(ArmWork::new()),
        Box::new(AntWork::new()),
        Box::new(Go1Work::new()),
        Box::new(PandaWork::new()),
    );
    (shipped.kernels, arm.kernels, ant.kernels, go1.kernels, panda.kernels) = (kernels, kernels, kernels, kernels, kernels);
    let ran = run_all(&CASES, &mut shipped, &mut out, &mut NoMeter)
        .and_then(|()| run_all(&ARMS, &mut arm, &mut out, &mut NoMeter))
        .and_then(|()| run_all(&ANTS, &mut ant, &mut out, &mut NoMeter))
        .and_then(|()| run_all(&GO1S, &mut go1, &mut out, &mut NoMeter))
        .and_then(|()| run_all(&PANDAS, &mut panda, &mut out, &mut NoMeter));
    if let Err((case, e)) = ran {
        panic!("{}: {e:?}", case.name);
    }
    out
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
