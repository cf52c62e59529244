//! The check on the host (x86-64): the text the firmware must print, bit for bit.
use gnrel_firmware_check::{CASES, NoMeter, Work, run};

fn main() -> std::process::ExitCode {
    let mut out = String::new();
    let mut work = Box::new(Work::new());
    for case in &CASES {
        if let Err(e) = run(case, &mut work, &mut out, &mut NoMeter) {
            eprintln!("{}: {e:?}", case.name);
            return std::process::ExitCode::FAILURE;
        }
    }
    print!("{out}");
    std::process::ExitCode::SUCCESS
}
