//! The check on the host (x86-64): the text the firmware must print, bit for bit.
//! With `--act-only`: the act-only check of the Cortex-M0+ build (`ACT_ONLY`).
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
    // on the fastest build of the float passes this CPU has: the text must not depend on it.
    let kernels = Kernels::detect();
    let (mut shipped, mut arm, mut ant, mut go1, mut panda) = (
        Box::new(ShippedWork::new()),
        Box::new(ArmWork::new()),
        Box::new(AntWork::new()),
        Box::new(Go1Work::new()),
        Box::new(PandaWork::new()),
    );
    (shipped.kernels, arm.kernels, ant.kernels, go1.kernels, panda.kernels) = (kernels, kernels, kernels, kernels, kernels);
    let checked = run_all(&CASES, &mut shipped, &mut out, &mut NoMeter)
        .and_then(|()| run_all(&ARMS, &mut arm, &mut out, &mut NoMeter))
        .and_then(|()| run_all(&ANTS, &mut ant, &mut out, &mut NoMeter))
        .and_then(|()| run_all(&GO1S, &mut go1, &mut out, &mut NoMeter))
        .and_then(|()| run_all(&PANDAS, &mut panda, &mut out, &mut NoMeter));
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
