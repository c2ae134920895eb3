//! The force evaluation allocates nothing once its topology is flattened:
//! a counting global allocator counts the heap allocations made
//! during repeated evaluations of a generated aggregate, on the calling
//! thread (the serial path, `--threads 1`) and on every thread of a rayon
//! pool (the parallel path). The pool's own allocations when it starts its
//! threads, and a thread's first use of rayon's and crossbeam's per-thread
//! state, fall into a warm-up evaluation that is not counted; after it,
//! rayon's `join` (which the parallel iterators use) allocates nothing.

use spheroid::energy::{EnergyParams, Mechanics};
use spheroid::integrate::Explicit;
use spheroid::mesh::Vec3;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

struct Counting;

thread_local! {
    static COUNTING: Cell<bool> = const { Cell::new(false) };
    static COUNT: Cell<usize> = const { Cell::new(0) };
    /// A thread of the test's rayon pool.
    static IN_POOL: Cell<bool> = const { Cell::new(false) };
}

/// Counting on the pool's threads (the parallel test alone uses the pool).
static POOL_COUNTING: AtomicBool = AtomicBool::new(false);
static POOL_COUNT: AtomicUsize = AtomicUsize::new(0);

fn count() {
    if COUNTING.with(Cell::get) {
        COUNT.with(|c| c.set(c.get() + 1));
    }
    if IN_POOL.with(Cell::get) && POOL_COUNTING.load(Ordering::SeqCst) {
        POOL_COUNT.fetch_add(1, Ordering::SeqCst);
    }
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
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

/// Allocations made on the pool's threads by `f` (run on the pool).
fn pool_allocations(pool: &rayon::ThreadPool, f: impl FnOnce() + Send) -> usize {
    pool.install(|| {
        POOL_COUNT.store(0, Ordering::SeqCst);
        POOL_COUNTING.store(true, Ordering::SeqCst);
        f();
        POOL_COUNTING.store(false, Ordering::SeqCst);
        POOL_COUNT.load(Ordering::SeqCst)
    })
}

#[test]
fn parallel_forces_allocate_nothing_after_the_first() {
    // Enough faces for the parallel passes (4096).
    let mesh = spheroid::init::generate(1000, 6).unwrap();
    let t = spheroid::biology::new_tissue(mesh, 1.0, 2);
    assert!(t.mesh.n_faces() >= 4096, "{} faces", t.mesh.n_faces());
    let p = EnergyParams::default();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .start_handler(|_| IN_POOL.with(|c| c.set(true)))
        .build()
        .unwrap();
    let mut mech = Mechanics::new();
    mech.parallel = true;
    let mut forces = vec![Vec3::zeros(); t.mesh.vertex_capacity()];
    // The counter counts on the pool: a first evaluation allocates.
    let first = pool_allocations(&pool, || {
        mech.prepare(&t, &p);
        mech.forces(&t, &p, &mut forces);
    });
    assert!(first > 0);
    // Warm-up: every pool thread has run rayon jobs.
    for _ in 0..5 {
        pool.install(|| mech.forces(&t, &p, &mut forces));
    }
    let serial = {
        let mut m = Mechanics::new();
        m.prepare(&t, &p);
        let mut f = forces.clone();
        let e = m.forces(&t, &p, &mut f);
        (e, f)
    };
    let mut last = None;
    let n = pool_allocations(&pool, || {
        for _ in 0..20 {
            mech.prepare(&t, &p);
            last = Some(mech.forces(&t, &p, &mut forces));
            mech.energy(&t, &p);
        }
    });
    assert_eq!(
        n, 0,
        "allocations on the pool in 20 parallel force evaluations"
    );
    // It was the parallel path, with the serial path's bits.
    assert_eq!(last, Some(serial.0));
    assert!(forces == serial.1);
}
