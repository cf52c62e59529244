//! Runs the runtime on an embedded blob with no std, no alloc and `panic = "abort"`, and
//! measures the stack high-water mark of `act` and of `relevance` by stack painting: the
//! region below the stack pointer is filled with a pattern, the call runs, and the lowest
//! overwritten byte gives the depth. Exit status 0 when every call succeeded. Output (stdout):
//! one line per configuration, `NAME: act_stack_bytes=N relevance_stack_bytes=M severity_rank=R`.
#![no_std]
#![no_main]
// This binary is a measurement harness, not the runtime: it needs its own entry point, a
// panic handler, raw writes for stack painting and libc calls for output. The runtime crate
// itself has no unsafe code.
#![allow(unsafe_code)]

use core::cell::UnsafeCell;
use gnrel_runtime::{Accumulator, Fault, Policy, Relevance, RelevanceWorkspace, Rule, Workspace};

static TINY: &[u8] = include_bytes!("../../testdata/tiny.gnrl");
static CHEETAH: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/cheetah64.gnrl"));

/// Statics for a single-threaded program.
struct Single<T>(UnsafeCell<T>);
// SAFETY: the program has exactly one thread.
unsafe impl<T> Sync for Single<T> {}

static TINY_WS: Single<Workspace<4, 3, 8, 2, 2>> = Single(UnsafeCell::new(Workspace::new()));
static TINY_RW: Single<RelevanceWorkspace<4, 3, 8, 2, 2>> = Single(UnsafeCell::new(RelevanceWorkspace::new()));
static TINY_REL: Single<Relevance<4, 3, 2, 2>> = Single(UnsafeCell::new(Relevance::new()));
static TINY_ACC: Single<Accumulator<4, 2>> = Single(UnsafeCell::new(Accumulator::new()));
static WS: Single<Workspace<8, 7, 64, 6, 6>> = Single(UnsafeCell::new(Workspace::new()));
static RW: Single<RelevanceWorkspace<8, 7, 64, 6, 6>> = Single(UnsafeCell::new(RelevanceWorkspace::new()));
static REL: Single<Relevance<8, 7, 6, 6>> = Single(UnsafeCell::new(Relevance::new()));
static ACC: Single<Accumulator<8, 6>> = Single(UnsafeCell::new(Accumulator::new()));

unsafe extern "C" {
    fn write(fd: i32, buf: *const u8, count: usize) -> isize;
    fn _exit(code: i32) -> !;
}

const PAINT: usize = 32 * 1024;
const PATTERN: u8 = 0xA5;

/// Fills `PAINT` bytes below the current stack pointer (less a margin for this frame).
#[inline(never)]
fn paint() -> usize {
    let marker = 0u8;
    let sp = &marker as *const u8 as usize;
    let base = sp - 256;
    for i in 0..PAINT {
        // SAFETY: the main thread's stack grows on demand far beyond 32 KiB below the stack
        // pointer (RLIMIT_STACK, 8 MiB by default); nothing live is stored there yet.
        unsafe { core::ptr::write_volatile((base - PAINT + i) as *mut u8, PATTERN) };
    }
    base
}

/// Bytes used below `base` since `paint`.
#[inline(never)]
fn high_water(base: usize) -> usize {
    for i in 0..PAINT {
        // SAFETY: the same painted region.
        let b = unsafe { core::ptr::read_volatile((base - PAINT + i) as *const u8) };
        if b != PATTERN {
            return PAINT - i;
        }
    }
    0
}

fn put(s: &[u8]) {
    // SAFETY: a valid buffer of that length.
    unsafe { write(1, s.as_ptr(), s.len()) };
}

fn put_num(mut v: usize) {
    let mut buf = [0u8; 20];
    let mut i = buf.len();
    loop {
        i -= 1;
        buf[i] = b'0' + (v % 10) as u8;
        v /= 10;
        if v == 0 {
            break;
        }
    }
    put(&buf[i..]);
}

/// Parses `blob`, runs act, relevance and severity, and measures the stack of the first two.
#[inline(never)]
fn run<const N: usize, const E: usize, const W: usize, const F: usize, const A: usize>(
    blob: &'static [u8],
    obs: &[f32],
    ws: &mut Workspace<N, E, W, F, A>,
    rw: &mut RelevanceWorkspace<N, E, W, F, A>,
    rel: &mut Relevance<N, E, F, A>,
    acc: &mut Accumulator<N, A>,
) -> Result<(usize, usize, usize), ()> {
    let policy = Policy::<N, E, W, F, A>::parse(blob).map_err(|_| ())?;

    let base = paint();
    let action = policy.act(core::hint::black_box(obs), ws).map_err(|_| ())?;
    let torque_ok = action.iter().all(|a| a.is_finite());
    let act_stack = high_water(base);

    let base = paint();
    policy.relevance(ws, rw, Rule::BlobEpsilon, rel).map_err(|_| ())?;
    let rel_stack = high_water(base);

    acc.add(rel);
    let s = policy.severity(acc, Fault::Sensor(0)).map_err(|_| ())?;
    if !torque_ok {
        return Err(());
    }
    Ok((act_stack, rel_stack, s.rank))
}

fn report(name: &[u8], r: Result<(usize, usize, usize), ()>) -> i32 {
    match r {
        Ok((a, rel, rank)) => {
            put(name);
            put(b": act_stack_bytes=");
            put_num(a);
            put(b" relevance_stack_bytes=");
            put_num(rel);
            put(b" severity_rank=");
            put_num(rank);
            put(b"\n");
            0
        }
        Err(()) => {
            put(name);
            put(b": gnrel no_std proof: a runtime call failed\n");
            1
        }
    }
}

/// The process entry: the kernel enters with a 16-byte aligned stack and no return address,
/// so align as a call would and enter Rust code through a real `call`.
#[cfg(target_arch = "x86_64")]
#[unsafe(naked)]
#[unsafe(no_mangle)]
pub extern "C" fn _start() -> ! {
    core::arch::naked_asm!("xor ebp, ebp", "and rsp, -16", "call {main}", "ud2", main = sym main_entry)
}

extern "C" fn main_entry() -> ! {
    // SAFETY: single thread, and these are the only references to the statics.
    let code = unsafe {
        report(
            b"tiny",
            run(
                TINY,
                &[0.1, -0.2, 0.3, 0.4, 0.5],
                &mut *TINY_WS.0.get(),
                &mut *TINY_RW.0.get(),
                &mut *TINY_REL.0.get(),
                &mut *TINY_ACC.0.get(),
            ),
        ) | report(
            b"halfcheetah-w64",
            run(
                CHEETAH,
                &[0.05, -0.1, 0.3, -0.2, 0.4, 0.1, -0.3, 0.2, 1.5, -0.4, 0.7, 2.0, -3.0, 1.0, 4.0, -2.5, 0.5],
                &mut *WS.0.get(),
                &mut *RW.0.get(),
                &mut *REL.0.get(),
                &mut *ACC.0.get(),
            ),
        )
    };
    // SAFETY: ends the process.
    unsafe { _exit(code) }
}

#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    put(b"gnrel no_std proof: panic\n");
    // SAFETY: ends the process.
    unsafe { _exit(101) }
}

/// The precompiled libcore is built with unwinding and refers to this symbol; with
/// `panic = "abort"` it is never called.
#[unsafe(no_mangle)]
pub extern "C" fn rust_eh_personality() {}
