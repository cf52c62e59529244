//! The check on the host (x86-64): the text the firmware must print, bit for bit.
use gnrel_firmware_check::{ANT, ARM, AntWork, ArmWork, CASES, Case, CheckError, NoMeter, ShippedWork, run};
use std::process::ExitCode;

fn main() -> ExitCode {
    let mut out = String::new();
    let mut work = Box::new(ShippedWork::new());
    for case in &CASES {
        if let Err(e) = run(case, &mut work, &mut out, &mut NoMeter) {
            return failed(case, &e);
        }
    }
    let mut arm = Box::new(ArmWork::new());
    if let Err(e) = run(&ARM, &mut arm, &mut out, &mut NoMeter) {
        return failed(&ARM, &e);
    }
    let mut ant = Box::new(AntWork::new());
    if let Err(e) = run(&ANT, &mut ant, &mut out, &mut NoMeter) {
        return failed(&ANT, &e);
    }
    print!("{out}");
    ExitCode::SUCCESS
}

fn failed(case: &Case, e: &CheckError) -> ExitCode {
    eprintln!("{}: {e:?}", case.name);
    ExitCode::FAILURE
}
