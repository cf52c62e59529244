//! The act-only check on a Cortex-M0 (`thumbv6m-none-eabi`: no FPU, no DSP, 16 KiB of RAM):
//! `gnrel-firmware-check`'s `ACT_ONLY` cases — HalfCheetah's f32 blob beside its int8 twin, and
//! Walker2d's int8 twin — acting on their recorded observations, printed over semihosting,
//! then the instructions per `act` (QEMU `-icount` makes SysTick count retired instructions)
//! and its stack high-water mark. An f32 blob runs there on soft-float calls; the int8 blob's
//! inner loop is integer multiply-accumulates.
//!
//! Run: `scripts/firmware.sh` (builds it for `thumbv6m-none-eabi`, runs it under
//! `qemu-system-arm -M microbit`, and compares with the host's `--act-only` output).
#![no_std]
#![no_main]

use core::fmt::Write;
use cortex_m_rt::entry;
use gnrel_firmware_check::{ACT_ONLY, Meter, Phase, act_only};
use gnrel_runtime::Workspace;
use panic_halt as _;

/// QEMU's micro:bit runs its SysTick from the 16 MHz system clock, and `-icount shift=0`
/// retires one instruction per nanosecond: 62.5 instructions per tick (counted as 125 per two).
const INSTRUCTIONS_PER_TWO_TICKS: u64 = 125;

/// Bytes below the stack pointer painted before each call (of the 16 KiB).
const PAINT: usize = 2048;
const PATTERN: u32 = 0xA5A5_5A5A;

struct Board {
    started: u32,
    ticks: u64,
    calls: u64,
    stack: usize,
}

fn sp() -> usize {
    cortex_m::register::msp::read() as usize
}

impl Meter for Board {
    fn start(&mut self, _: Phase) {
        let top = sp() - 64;
        for k in 0..PAINT / 4 {
            // Safety: below the live stack, inside RAM, unused until the measured call.
            unsafe { core::ptr::write_volatile((top - 4 * (k + 1)) as *mut u32, PATTERN) };
        }
        self.started = cortex_m::peripheral::SYST::get_current();
    }
    fn stop(&mut self, _: Phase) {
        let now = cortex_m::peripheral::SYST::get_current();
        self.ticks += u64::from(self.started.wrapping_sub(now) & 0x00FF_FFFF);
        self.calls += 1;
        let top = sp() - 64;
        for k in 0..PAINT / 4 {
            // Safety: reads the region `start` painted.
            let v = unsafe { core::ptr::read_volatile((top - 4 * (k + 1)) as *const u32) };
            if v != PATTERN {
                self.stack = self.stack.max(4 * (k + 1));
            }
        }
    }
}

#[entry]
fn main() -> ! {
    gnrel_firmware::exit(report())
}

fn report() -> Result<(), ()> {
    let (syst, mut out) = gnrel_firmware::start().ok_or(())?;
    static mut WS: Workspace<8, 7, 32, 6, 6> = Workspace::new();
    // Safety: `report` runs once, on the only thread; this is the one reference to WS.
    let ws = unsafe { &mut *core::ptr::addr_of_mut!(WS) };
    for case in &ACT_ONLY {
        let mut board = Board { started: 0, ticks: 0, calls: 0, stack: 0 };
        if let Err(e) = act_only(case, ws, &mut out, &mut board) {
            let _ = writeln!(out, "error {}: {e:?}", case.name);
            return Err(());
        }
        let per = board.ticks * INSTRUCTIONS_PER_TWO_TICKS / (2 * board.calls.max(1));
        let _ = writeln!(out, "board {} instructions_per_call act {per} stack_bytes act {}", case.name, board.stack);
    }
    drop(syst);
    Ok(())
}
