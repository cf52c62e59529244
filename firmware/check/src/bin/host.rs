//! The check on the host (x86-64): the text the firmware must print, bit for bit.
//! With `--act-only`: the act-only check of the Cortex-M0+ build (`ACT_ONLY`).
use gnrel_firmware_check::{
    ACT_ONLY, ANTS, ARMS, AntWork, ArmWork, CASES, Case, CheckError, GO1S, Go1Work, NoMeter, PANDAS, PandaWork, ShippedWork, act_only, run,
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
    let mut work = Box::new(ShippedWork::new());
    for case in &CASES {
        if let Err(e) = run(case, &mut work, &mut out, &mut NoMeter) {
            return failed(case, &e);
        }
    }
    let mut arm = Box::new(ArmWork::new());
    for case in &ARMS {
        if let Err(e) = run(case, &mut arm, &mut out, &mut NoMeter) {
            return failed(case, &e);
        }
    }
    let mut ant = Box::new(AntWork::new());
    for case in &ANTS {
        if let Err(e) = run(case, &mut ant, &mut out, &mut NoMeter) {
            return failed(case, &e);
        }
    }
    let mut go1 = Box::new(Go1Work::new());
    for case in &GO1S {
        if let Err(e) = run(case, &mut go1, &mut out, &mut NoMeter) {
            return failed(case, &e);
        }
    }
    let mut panda = Box::new(PandaWork::new());
    for case in &PANDAS {
        if let Err(e) = run(case, &mut panda, &mut out, &mut NoMeter) {
            return failed(case, &e);
        }
    }
    print!("{out}");
    ExitCode::SUCCESS
}

fn failed(case: &Case, e: &CheckError) -> ExitCode {
    eprintln!("{}: {e:?}", case.name);
    ExitCode::FAILURE
}
