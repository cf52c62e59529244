//! act + relevance + severity allocate nothing: a counting global allocator around them.
mod common;
use common::{blob, leak, random_net, random_obs};
use gnrel_runtime::{Accumulator, Aggregation, Fault, Policy, Relevance, RelevanceWorkspace, Rule, Workspace};
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;
static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

// SAFETY: forwards to the system allocator unchanged; only counts calls.
#[allow(unsafe_code)]
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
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
    let before = ALLOCATIONS.load(Ordering::SeqCst);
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
    let after = ALLOCATIONS.load(Ordering::SeqCst);
    assert!(levels > 0);
    assert_eq!(after - before, 0, "parse, act, relevance and severity allocated {} times", after - before);
}
