//! `step`, `linearize` and `second_order` allocate nothing on the heap.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use nalgebra::{SMatrix, SVector};
use vi_core::{CraneVI, DiscreteSystem, MidpointStageData, PlanarCrane};

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn hot_path_does_not_allocate() {
    let vi = CraneVI::new(PlanarCrane::SEED, 0.1).unwrap();
    let x = SVector::<f64, 8>::from_column_slice(&[0.3, 0.05, 0.1, 0.97, 0.06, 0.02, 0.2, -0.1]);
    let u = SVector::<f64, 2>::new(0.12, 0.96);
    let z = SVector::<f64, 8>::repeat(0.5);
    let mut data = MidpointStageData::default();
    let mut a = SMatrix::<f64, 8, 8>::zeros();
    let mut b = SMatrix::<f64, 8, 2>::zeros();
    let mut fxx = SMatrix::<f64, 8, 8>::zeros();
    let mut fxu = SMatrix::<f64, 8, 2>::zeros();
    let mut fuu = SMatrix::<f64, 2, 2>::zeros();
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    for _ in 0..100 {
        let xn = vi.step(&x, &u, &mut data).unwrap();
        vi.linearize(&x, &u, &data, &mut a, &mut b);
        vi.second_order(&x, &u, &data, &z, &mut fxx, &mut fxu, &mut fuu);
        std::hint::black_box((&xn, &a, &b, &fxx, &fxu, &fuu));
    }
    // Failure paths do not allocate either.
    let far = SVector::<f64, 2>::new(5.0, 1.0);
    assert!(vi.step(&x, &far, &mut data).is_err());
    let after = ALLOCATIONS.load(Ordering::SeqCst);
    assert_eq!(after - before, 0, "heap allocations in the hot path");
}
