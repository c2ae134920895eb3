//! The force evaluation allocates nothing once its topology is flattened
//! (issue 13): a counting global allocator counts the heap allocations made
//! on this thread during repeated evaluations of a generated aggregate.
//! Serial path (the default, `--threads 1`); the parallel path collects one
//! small vector of chunk jobs per pass for rayon.

use spheroid::energy::{EnergyParams, Mechanics};
use spheroid::integrate::Explicit;
use spheroid::mesh::Vec3;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

struct Counting;

thread_local! {
    static COUNTING: Cell<bool> = const { Cell::new(false) };
    static COUNT: Cell<usize> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if COUNTING.with(Cell::get) {
            COUNT.with(|c| c.set(c.get() + 1));
        }
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if COUNTING.with(Cell::get) {
            COUNT.with(|c| c.set(c.get() + 1));
        }
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static ALLOC: Counting = Counting;

/// Allocations made on this thread by `f`.
fn allocations(f: impl FnOnce()) -> usize {
    COUNT.with(|c| c.set(0));
    COUNTING.with(|c| c.set(true));
    f();
    COUNTING.with(|c| c.set(false));
    COUNT.with(Cell::get)
}

#[test]
fn forces_and_explicit_steps_allocate_nothing_after_the_first() {
    let mesh = spheroid::init::generate(300, 3).unwrap();
    let mut t = spheroid::biology::new_tissue(mesh, 1.0, 2);
    let p = EnergyParams::default();
    let mut mech = Mechanics::new();
    let mut forces = vec![Vec3::zeros(); t.mesh.vertex_capacity()];
    mech.prepare(&t, &p);
    mech.forces(&t, &p, &mut forces);
    // The counter counts: a first evaluation (which sizes its buffers) does allocate.
    let mut fresh = Mechanics::new();
    assert!(
        allocations(|| {
            fresh.prepare(&t, &p);
            fresh.forces(&t, &p, &mut forces);
        }) > 0
    );
    let n = allocations(|| {
        for _ in 0..20 {
            mech.prepare(&t, &p);
            mech.forces(&t, &p, &mut forces);
            mech.energy(&t, &p);
        }
    });
    assert_eq!(n, 0, "allocations in 20 force evaluations");
    // Explicit Euler steps: prepare (nothing to do while the topology
    // stands), forces, the move.
    let mut stepper = Explicit::new();
    stepper.step(&mut t, &mut mech, &p, 1e-4).unwrap();
    let n = allocations(|| {
        for _ in 0..20 {
            stepper.step(&mut t, &mut mech, &p, 1e-4).unwrap();
        }
    });
    assert_eq!(n, 0, "allocations in 20 explicit steps");
}
