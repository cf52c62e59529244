//! The check on the host (x86-64): the text the firmware must print, bit for bit.
//! With `--act-only`: the act-only check of the Cortex-M0+ build (`ACT_ONLY`).
use gnrel_firmware_check::{
    ACT_ONLY, ANTS, ARMS, AntWork, ArmWork, CASES, Case, CheckError, GO1S, Go1Work, NoMeter, PANDAS, PandaWork, ShippedWork, act_only,
    run_all,
};
use gnrel_runtime::Workspace;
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
    // Each robot's policies on that robot's workspace (boxed: the host's main stack is small).
    let checked = run_all(&CASES, &mut Box::new(ShippedWork::new()), &mut out, &mut NoMeter)
        .and_then(|()| run_all(&ARMS, &mut Box::new(ArmWork::new()), &mut out, &mut NoMeter))
        .and_then(|()| run_all(&ANTS, &mut Box::new(AntWork::new()), &mut out, &mut NoMeter))
        .and_then(|()| run_all(&GO1S, &mut Box::new(Go1Work::new()), &mut out, &mut NoMeter))
        .and_then(|()| run_all(&PANDAS, &mut Box::new(PandaWork::new()), &mut out, &mut NoMeter));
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
