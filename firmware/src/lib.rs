//! What the firmware's two boards share: SysTick as an instruction counter, semihosting output
//! as a `core::fmt::Write`, and the exit status QEMU returns.
#![no_std]

use cortex_m::peripheral::SYST;
use cortex_m::peripheral::syst::SystClkSource;
use cortex_m_semihosting::{debug, hio};

/// Semihosting stdout as a `core::fmt::Write`.
pub struct Out(pub hio::HostStream);

impl core::fmt::Write for Out {
    fn write_str(&mut self, s: &str) -> core::fmt::Result {
        self.0.write_all(s.as_bytes()).map_err(|_| core::fmt::Error)
    }
}

/// Takes the core's peripherals once and starts SysTick counting down from its full 24 bits at
/// the core clock (under QEMU's `-icount`, a fixed number of retired instructions per tick),
/// and opens semihosting stdout. `None` if either is unavailable.
pub fn start() -> Option<(SYST, Out)> {
    let mut syst = cortex_m::Peripherals::take()?.SYST;
    syst.set_clock_source(SystClkSource::Core);
    syst.set_reload(0x00FF_FFFF);
    syst.clear_current();
    syst.enable_counter();
    Some((syst, Out(hio::hstdout().ok()?)))
}

/// Ends the run with QEMU's exit status: success for `Ok`.
pub fn exit(result: Result<(), ()>) -> ! {
    debug::exit(if result.is_ok() { debug::EXIT_SUCCESS } else { debug::EXIT_FAILURE });
    loop {
        cortex_m::asm::wfi();
    }
}
