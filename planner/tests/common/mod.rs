//! Closed-loop harness: a vehicle that tracks the body set point exactly, whose tool stops on
//! the surface, with exact estimates at 5 Hz and 250 Hz control.
#![allow(dead_code)]

use nalgebra::Vector3;
use omav_model::Vehicle;
use omav_planner::coverage::blocked_state;
use omav_planner::{ExactSurface, Planner, PlannerConfig, PlannerInput, SetPoint, VehicleState};

pub const DT_S: f64 = 0.004;
pub const EVERY: usize = 50;

pub struct Sim {
    pub planner: Planner,
    pub surface: ExactSurface,
    pub state: VehicleState,
    pub k: usize,
    /// Set to false to stop delivering estimates.
    pub perceive: bool,
    pub force_w_n: Vector3<f64>,
    /// Added to the state after tracking (to provoke tracking errors).
    pub state_offset_m: Vector3<f64>,
    /// Estimate noise: standard deviations of the normal's tilt (rad) and of the contact
    /// point along the normal (m); zero for exact estimates.
    pub noise: (f64, f64),
    rng: u64,
}

impl Sim {
    fn gauss(&mut self) -> f64 {
        // xorshift64* and Box-Muller: deterministic, no dependency.
        let mut u = || {
            self.rng ^= self.rng << 13;
            self.rng ^= self.rng >> 7;
            self.rng ^= self.rng << 17;
            ((self.rng >> 11) as f64 + 0.5) / (1u64 << 53) as f64
        };
        let (a, b) = (u(), u());
        (-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos()
    }
}

impl Sim {
    pub fn new(cfg: PlannerConfig, surface: ExactSurface, start: VehicleState) -> Self {
        let planner = Planner::new(cfg, &Vehicle::bodie2019(), &start, 0.0).unwrap();
        Self {
            planner,
            surface,
            state: start,
            k: 0,
            perceive: true,
            force_w_n: Vector3::zeros(),
            state_offset_m: Vector3::zeros(),
            noise: (0.0, 0.0),
            rng: 0x9E37_79B9_7F4A_7C15,
        }
    }

    pub fn time_s(&self) -> f64 {
        self.k as f64 * DT_S
    }

    pub fn step(&mut self) -> SetPoint {
        let mut estimate = if self.perceive && self.k.is_multiple_of(EVERY) {
            self.surface.estimate(self.planner.frames(), &self.state)
        } else {
            None
        };
        if let Some(e) = &mut estimate
            && self.noise != (0.0, 0.0)
        {
            let tilt = Vector3::new(self.gauss(), self.gauss(), 0.0) * self.noise.0;
            let along = self.gauss() * self.noise.1;
            // Tilt about two axes orthogonal to the normal.
            let a = e.normal.cross(&Vector3::x());
            let a = if a.norm() > 0.1 {
                a.normalize()
            } else {
                e.normal.cross(&Vector3::y()).normalize()
            };
            let b = e.normal.cross(&a);
            let rot = omav_model::so3::exp_so3(&(a * tilt.x + b * tilt.y));
            e.contact_point_m += e.normal * along;
            e.normal = (rot * e.normal).normalize();
        }
        let sp = self
            .planner
            .update(&PlannerInput {
                time_s: self.time_s(),
                state: self.state,
                estimate,
                estimate_state: None,
                external_force_w_n: self.force_w_n,
            })
            .unwrap();
        self.state = blocked_state(&sp, &self.surface);
        self.state.position_w_m += self.state_offset_m;
        self.k += 1;
        sp
    }

    /// Steps until `pred` holds (returns that set point) or `max_s` passes (panics).
    pub fn run_until(&mut self, max_s: f64, mut pred: impl FnMut(&SetPoint) -> bool) -> SetPoint {
        let end = self.time_s() + max_s;
        while self.time_s() < end {
            let sp = self.step();
            if pred(&sp) {
                return sp;
            }
        }
        panic!(
            "condition not met within {max_s} s (phase {:?})",
            self.planner.phase()
        );
    }
}

pub fn wall() -> ExactSurface {
    ExactSurface::Plane {
        point_w_m: Vector3::new(1.5, 0.0, 0.0),
        normal_w: -Vector3::x(),
    }
}
