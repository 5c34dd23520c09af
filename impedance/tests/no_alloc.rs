//! The per-tick calls allocate nothing: a counting global allocator sees zero allocations over
//! many estimator and controller steps, including every fallback path (non-finite state,
//! set point, estimate, time step). One test in this binary, so no other test allocates
//! concurrently.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use omav_impedance::{BodyState, ImpedanceConfig, ImpedanceController, Setpoint, WrenchEstimator};
use omav_model::nalgebra::{Matrix3, Vector3};
use omav_model::so3::exp_so3;
use omav_model::{Vehicle, Wrench};

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

// The crate's only `unsafe`, test-only: `GlobalAlloc` is an unsafe trait. The impl forwards
// every call unchanged to `System` and only counts.
#[allow(unsafe_code)]
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn estimator_and_controller_steps_allocate_nothing() {
    let config = ImpedanceConfig::preset("tof-servoing").unwrap();
    let mut vehicle = Vehicle::bodie2019();
    config.apply_tool_angle(&mut vehicle);
    let mut est = WrenchEstimator::from_vehicle(&vehicle, &config.estimator).unwrap();
    let mut ctrl = ImpedanceController::new(&vehicle, &config).unwrap();
    let sp = Setpoint::hold(Vector3::new(0.0, 0.0, 1.0), Matrix3::identity());
    let mut tau_a = ctrl.last_wrench();

    let before = ALLOCATIONS.load(Ordering::SeqCst);
    let mut sum = 0.0;
    for k in 0..2000 {
        let t = f64::from(k) * 0.004;
        let mut s = BodyState::at_rest(
            Vector3::new(0.1 * t.sin(), 0.0, 1.0),
            exp_so3(&Vector3::new(0.1 * t.cos(), 0.05, 0.2 * t.sin())),
        );
        s.velocity_body_m_s = Vector3::new(0.1 * t.cos(), 0.0, 0.0);
        s.angular_velocity_body_rad_s = Vector3::new(0.0, 0.1, 0.2 * t.cos());
        let mut sp_k = sp;
        let mut dt = 0.004;
        let mut est_in = None;
        match k % 100 {
            10 => s.position_m.x = f64::NAN,
            20 => sp_k.position_m.y = f64::INFINITY,
            30 => {
                est_in = Some(Wrench::new(
                    Vector3::new(f64::NAN, 0.0, 0.0),
                    Vector3::zeros(),
                ))
            }
            40 => dt = 0.0,
            50 => est.reset(),
            _ => {}
        }
        let e = est.update(dt, &s.attitude, &s.velocity(), &tau_a);
        let out = ctrl.update(&s, &sp_k, &est_in.unwrap_or(e.wrench));
        tau_a = out.wrench;
        sum += tau_a.force.z;
    }
    let after = ALLOCATIONS.load(Ordering::SeqCst);
    assert!(sum.is_finite());
    assert_eq!(
        after - before,
        0,
        "per-tick calls allocated {} times",
        after - before
    );
}
