//! The check on the host (x86-64): the text the firmware must print, bit for bit.
//! With `--act-only`: the act-only check of the Cortex-M0+ build (`ACT_ONLY`); with
//! `--kernels portable|avx2`: on that build of the float passes (default: the CPU's fastest).
use gnrel_firmware_check::{
    ACT_ONLY, ANTS, ARMS, AntWork, ArmWork, CASES, Case, CheckError, GO1S, Go1Work, NoMeter, PANDAS, PandaWork, ShippedWork, act_only,
    run_all,
};
use gnrel_runtime::{Kernels, Workspace};
use std::process::ExitCode;

fn main() -> ExitCode {
    let mut out = String::new();
    if std::env::args().nth(1).as_deref() == Some("--act-only") {
        let mut ws = Box::new(Workspace::<8, 7, 32, 6, 6>::new());
        for case in &ACT_ONLY {
            if let Err(e) = act_only(case, &mut ws, &mut out, &mut NoMeter) {
                return failed(case, &e);
            }
        }
        print!("{out}");
        return ExitCode::SUCCESS;
    }
    // Each robot's policies on that robot's workspace (boxed: the host's main stack is small),
    // on the fastest build of the float passes this CPU has unless `--kernels` names one: the
    // text must not depend on it (`tests/kernels.rs`).
    let kernels = match std::env::args().skip_while(|a| a != "--kernels").nth(1).as_deref() {
        None => Kernels::detect(),
        Some("portable") => Kernels::Portable,
        Some("avx2") => Kernels::Avx2,
        Some(other) => {
            eprintln!("host: --kernels {other}: portable or avx2");
            return ExitCode::from(2);
        }
    };
    let checked = run_all(&CASES, &mut Box::new(ShippedWork::with_kernels(kernels)), &mut out, &mut NoMeter)
        .and_then(|()| run_all(&ARMS, &mut Box::new(ArmWork::with_kernels(kernels)), &mut out, &mut NoMeter))
        .and_then(|()| run_all(&ANTS, &mut Box::new(AntWork::with_kernels(kernels)), &mut out, &mut NoMeter))
        .and_then(|()| run_all(&GO1S, &mut Box::new(Go1Work::with_kernels(kernels)), &mut out, &mut NoMeter))
        .and_then(|()| run_all(&PANDAS, &mut Box::new(PandaWork::with_kernels(kernels)), &mut out, &mut NoMeter));
    if let Err((case, e)) = checked {
        return failed(case, &e);
    }
    print!("{out}");
    ExitCode::SUCCESS
}

fn failed(case: &Case, e: &CheckError) -> ExitCode {
    eprintln!("{}: {e:?}", case.name);
    ExitCode::FAILURE
}
