//! Peak heap memory of a whole estimate of a 10 min recording at 100 Hz with the default
//! settings (`pem`, exact sensitivities, Cramér-Rao bounds and the achievable σ of every sample):
//! the bar of issue #4 is 200 MB. Counted by a global allocator, so the figure is exact and
//! repeatable (the process's resident size adds the binary and the allocator's slack).

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use telemark_estimator::estimate::{self, HillGeometry, Phases, Recording, Settings};
use telemark_estimator::sim::{self, JumpConfig, Side};
use telemark_models::SkiEuler;

/// The system allocator, counting the bytes in use and their high-water mark.
struct Counting;

static IN_USE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

fn grow(bytes: usize) {
    let now = IN_USE.fetch_add(bytes, Ordering::Relaxed) + bytes;
    PEAK.fetch_max(now, Ordering::Relaxed);
}

// SAFETY: every call is forwarded to `System` unchanged; only counters are updated.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let p = unsafe { System.alloc(layout) };
        if !p.is_null() {
            grow(layout.size());
        }
        p
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) };
        IN_USE.fetch_sub(layout.size(), Ordering::Relaxed);
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let p = unsafe { System.realloc(ptr, layout, new_size) };
        if !p.is_null() {
            IN_USE.fetch_sub(layout.size(), Ordering::Relaxed);
            grow(new_size);
        }
        p
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

#[test]
#[cfg_attr(debug_assertions, ignore = "heavy: run with --release")]
fn a_ten_minute_estimate_peaks_below_200_mb() {
    let mut config = JumpConfig::paper_like(Side::Left, 3);
    config.timeline.ground_static = 565.0;
    let jump = sim::simulate(&config).expect("valid simulation");
    let recording = Recording::from_simulated(&jump);
    let phases = Phases::from_simulated(&jump);
    let hill = HillGeometry::from(&config.hill);
    let constants = estimate::simulated_constants(&jump);
    let minutes = jump.time.last().unwrap() / 60.0;
    // The recording as a user's program would hold it; the simulator's truth is freed.
    drop(jump);
    let before = IN_USE.load(Ordering::Relaxed);
    PEAK.store(before, Ordering::Relaxed);
    let r = estimate::estimate(
        &SkiEuler,
        &recording,
        &phases,
        &hill,
        &constants,
        &Settings::default(),
    )
    .expect("estimate runs");
    assert!(r.converged);
    let peak = PEAK.load(Ordering::Relaxed);
    let mb = |b: usize| b as f64 / 1e6;
    println!(
        "{minutes:.1} min, {} samples: recording {:.1} MB, peak heap during the estimate {:.1} MB",
        recording.len(),
        mb(before),
        mb(peak)
    );
    assert!(minutes >= 10.0, "{minutes} min");
    assert!(peak < 200_000_000, "peak heap {:.1} MB", mb(peak));
}
