//! act + relevance + severity allocate nothing: a counting global allocator around them.
//!
//! The count is per thread: the test harness's own thread allocates while a test runs
//! (its bookkeeping of running tests, the channel it waits on), and on a loaded machine
//! that lands between the two reads of a process-wide counter. Only the allocations made
//! by the thread that runs the control path are the runtime's.
mod common;
use common::{blob, leak, random_net, random_obs};
use gnrel_runtime::{Accumulator, Aggregation, Fault, Policy, Relevance, RelevanceWorkspace, Rule, Workspace};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

struct Counting;

thread_local! {
    // Const-initialised and without a destructor: reading it never allocates.
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

fn count() {
    // `try_with` fails only while the thread is being torn down; nothing to count then.
    let _ = ALLOCATIONS.try_with(|n| n.set(n.get() + 1));
}

fn allocations() -> usize {
    ALLOCATIONS.with(Cell::get)
}

// SAFETY: forwards to the system allocator unchanged; only counts calls.
#[allow(unsafe_code)]
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

type P = Policy<'static, 9, 8, 16, 5, 4>;

#[test]
fn control_path_does_not_allocate() {
    let net = random_net(3, 8, 5, 2, 16, 4, Aggregation::Max, 0.2);
    let blob = leak(blob(&net));
    let obs: Vec<Vec<f32>> = (0..20).map(|s| random_obs(&net, s)).collect();
    let mut ws = Box::new(Workspace::new());
    let mut rw = Box::new(RelevanceWorkspace::new());
    let mut rel = Box::new(Relevance::new());
    let mut acc = Box::new(Accumulator::new());
    // The counter sees this thread's allocations (else the test below could not fail).
    let probe = allocations();
    drop(std::hint::black_box(vec![0_u8; 8]));
    assert_eq!(allocations() - probe, 1, "the counting allocator missed an allocation");
    let before = allocations();
    let p = P::parse(blob).expect("parse");
    let mut levels = 0;
    for o in &obs {
        p.act(o, &mut ws).expect("act");
        p.relevance(&ws, &mut rw, Rule::Epsilon(1e-6), &mut rel).expect("relevance");
        p.relevance(&ws, &mut rw, Rule::Z_PLUS, &mut rel).expect("relevance");
        acc.add(&rel);
        levels += p.severity(&acc, Fault::Sensor(1)).expect("severity").rank;
        levels += p.severity(&acc, Fault::Actuator(0)).expect("severity").rank;
    }
    let after = allocations();
    assert!(levels > 0);
    assert_eq!(after - before, 0, "parse, act, relevance and severity allocated {} times", after - before);
}
