//! gnrel's runtime on a Cortex-M4F: the check of `gnrel-firmware-check` (the shipped policies
//! over their recorded observations: act, relevance, accumulator, severity), printed over
//! semihosting, followed by what the board measured: instructions per call (QEMU `-icount`
//! makes the SysTick count retired instructions) and the stack high-water mark of each call —
//! act, relevance, accumulate + severity, one fault assessment, and one detector step.
//!
//! Run: `scripts/firmware.sh` (builds for `thumbv7em-none-eabihf`, runs under
//! `qemu-system-arm -M mps2-an386`, compares with the host, checks the instruction counts).
#![no_std]
#![no_main]

use core::fmt::Write;
use cortex_m_rt::entry;
use gnrel_firmware::Out;
use gnrel_firmware_check::{
    ANTS, ARMS, AntWork, ArmWork, CASES, Case, GO1S, Go1Work, Meter, PANDAS, PandaWork, Phase, ShippedWork, Work, run,
};
use panic_halt as _;

/// SysTick ticks per retired instruction under `-icount shift=0` (1 ns per instruction) on the
/// AN386's 25 MHz system clock: one tick per 40 instructions.
const INSTRUCTIONS_PER_TICK: u64 = 40;

/// Counts instructions per phase with SysTick (a 24-bit down counter at the core clock), and
/// the stack each phase used, by painting the stack below the current pointer beforehand.
struct Board {
    started: u32,
    ticks: [u64; 5],
    calls: [u64; 5],
    stack: [usize; 5],
}

/// Bytes below the stack pointer painted before each phase.
const PAINT: usize = 8 * 1024;
const PATTERN: u32 = 0xA5A5_5A5A;

fn index(p: Phase) -> usize {
    match p {
        Phase::Act => 0,
        Phase::Relevance => 1,
        Phase::Severity => 2,
        Phase::Assess => 3,
        Phase::Detect => 4,
    }
}

impl Board {
    fn sp() -> usize {
        cortex_m::register::msp::read() as usize
    }

    /// Paints `PAINT` bytes below the stack pointer (minus a margin for this frame).
    #[inline(never)]
    fn paint() {
        let top = Self::sp() - 64;
        for k in 0..PAINT / 4 {
            // Safety: the region lies below the live stack, inside the 4 MiB RAM, and nothing
            // uses it until the measured call; volatile so the stores are not elided.
            unsafe { core::ptr::write_volatile((top - 4 * (k + 1)) as *mut u32, PATTERN) };
        }
    }

    /// Bytes of the painted region the call overwrote.
    fn high_water() -> usize {
        let top = Self::sp() - 64;
        let mut used = 0;
        for k in 0..PAINT / 4 {
            // Safety: reads the region `paint` wrote; nothing else owns it.
            let v = unsafe { core::ptr::read_volatile((top - 4 * (k + 1)) as *const u32) };
            if v != PATTERN {
                used = 4 * (k + 1);
            }
        }
        used
    }
}

impl Meter for Board {
    fn start(&mut self, phase: Phase) {
        Self::paint();
        self.started = cortex_m::peripheral::SYST::get_current();
        let _ = phase;
    }
    fn stop(&mut self, phase: Phase) {
        let now = cortex_m::peripheral::SYST::get_current();
        let i = index(phase);
        // A down counter: elapsed = start − now, modulo 2^24.
        self.ticks[i] += u64::from(self.started.wrapping_sub(now) & 0x00FF_FFFF);
        self.calls[i] += 1;
        self.stack[i] = self.stack[i].max(Self::high_water());
    }
}

#[entry]
fn main() -> ! {
    gnrel_firmware::exit(report())
}

fn report() -> Result<(), ()> {
    let (syst, mut out) = gnrel_firmware::start().ok_or(())?;
    static mut WORK: ShippedWork = Work::new();
    static mut ARM_WORK: ArmWork = Work::new();
    static mut ANT_WORK: AntWork = Work::new();
    static mut GO1_WORK: Go1Work = Work::new();
    static mut PANDA_WORK: PandaWork = Work::new();
    // Safety: `report` runs once, on the only thread; these are the one references to WORK,
    // ARM_WORK, ANT_WORK, GO1_WORK and PANDA_WORK.
    let (work, arm, ant) =
        unsafe { (&mut *core::ptr::addr_of_mut!(WORK), &mut *core::ptr::addr_of_mut!(ARM_WORK), &mut *core::ptr::addr_of_mut!(ANT_WORK)) };
    let (go1, panda) = unsafe { (&mut *core::ptr::addr_of_mut!(GO1_WORK), &mut *core::ptr::addr_of_mut!(PANDA_WORK)) };
    for case in &CASES {
        measure(case, work, &mut out)?;
    }
    for case in &ARMS {
        measure(case, arm, &mut out)?;
    }
    for case in &ANTS {
        measure(case, ant, &mut out)?;
    }
    for case in &GO1S {
        measure(case, go1, &mut out)?;
    }
    for case in &PANDAS {
        measure(case, panda, &mut out)?;
    }
    // SysTick keeps counting until the end; `syst` owned it all along.
    drop(syst);
    Ok(())
}

/// Runs `case` on `work`, metered, and prints the board's figures after the check's output.
fn measure<const N: usize, const E: usize, const W: usize, const F: usize, const A: usize, const D: usize>(
    case: &Case,
    work: &mut Work<N, E, W, F, A, D>,
    out: &mut Out,
) -> Result<(), ()> {
    let mut board = Board { started: 0, ticks: [0; 5], calls: [0; 5], stack: [0; 5] };
    if let Err(e) = run(case, work, out, &mut board) {
        let _ = writeln!(out, "error {}: {e:?}", case.name);
        return Err(());
    }
    let per = |i: usize| board.ticks[i] * INSTRUCTIONS_PER_TICK / board.calls[i].max(1);
    let _ = writeln!(
        out,
        "board {} instructions_per_call act {} relevance {} accumulate_severity {} assess {} detect {} stack_bytes act {} relevance {} accumulate_severity {} assess {} detect {}",
        case.name,
        per(0),
        per(1),
        per(2),
        per(3),
        per(4),
        board.stack[0],
        board.stack[1],
        board.stack[2],
        board.stack[3],
        board.stack[4]
    );
    Ok(())
}
