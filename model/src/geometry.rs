//! Pure functions of the vehicle geometry: the effectiveness matrix of the lateral/vertical
//! split, the forward model from actuator commands to body wrench, and the tool and camera
//! frames.
//!
//! # The lateral/vertical split
//! Group `i` at position `p_i`, with thrust axis at zero tilt `z_i` and tilt axis `e_i`, thrusts
//! `f_i` (N) along `d_i(a_i) = cos(a_i) z_i + sin(a_i) l_i`, `l_i = e_i x z_i`. Writing
//! `x_i = f_i [sin a_i, cos a_i] = [lateral, vertical]`, the group's force is
//! `x_i,lat l_i + x_i,vert z_i`, linear in `x_i`, and so is its torque
//! `p_i x F_i + kappa_i F_i` (`kappa_i` is the net drag torque per newton of a group whose
//! rotors spin at one speed, [`crate::Arm::drag_ratio_m`]). Stacking
//! `x = [x_0,lat, x_0,vert, x_1,lat, ...]`:
//!
//! ```text
//! w = [force; torque] = A x,   A[:, 2i]   = [l_i; p_i x l_i + kappa_i l_i]
//!                              A[:, 2i+1] = [z_i; p_i x z_i + kappa_i z_i]
//! ```
//!
//! `A` does not depend on the tilt angles: they are read back as `a_i = atan2(lat, vert)`.

use crate::math::{cos, sin};
use crate::{ModelError, Vehicle, Wrench};
use alloc::format;
use nalgebra::{Dyn, Matrix3, OMatrix, U6, Vector3, Vector6};

/// The `6 x 2n` effectiveness matrix with dynamic column count.
pub type Effectiveness = OMatrix<f64, U6, Dyn>;

impl Vehicle {
    /// The two columns of `A` for group `i`: `(lateral, vertical)`.
    ///
    /// # Errors
    /// [`ModelError::LengthMismatch`] when `i` is not a group index.
    pub fn effectiveness_columns(
        &self,
        i: usize,
    ) -> Result<(Vector6<f64>, Vector6<f64>), ModelError> {
        let arm = self.arms.get(i).ok_or_else(|| ModelError::LengthMismatch {
            field: format!("group index {i}"),
            expected: self.arms.len(),
            got: i + 1,
        })?;
        let p = arm.position();
        let kappa = arm.drag_ratio_m();
        let col = |u: Vector3<f64>| {
            let t = p.cross(&u) + u * kappa;
            Vector6::new(u.x, u.y, u.z, t.x, t.y, t.z)
        };
        Ok((col(arm.lateral_axis()), col(arm.vertical_axis())))
    }

    /// The effectiveness matrix `A` (`6 x 2n`, columns `[lat_0, vert_0, lat_1, ...]`).
    #[must_use]
    pub fn effectiveness_matrix(&self) -> Effectiveness {
        let n = self.arms.len();
        let mut a = Effectiveness::zeros(2 * n);
        for i in 0..n {
            // Index is in range by construction.
            if let Ok((lat, vert)) = self.effectiveness_columns(i) {
                a.set_column(2 * i, &lat);
                a.set_column(2 * i + 1, &vert);
            }
        }
        a
    }

    /// Wrench (body frame, N and N m) produced by rotor speeds (rad/s, arm by arm, rotor by
    /// rotor) and group tilt angles (rad): each rotor thrusts `k w^2 d_i(a_i)` and applies the
    /// drag torque `s c w^2 d_i(a_i)`, summed with the moments `p_i x F` about the body origin.
    ///
    /// # Errors
    /// [`ModelError::LengthMismatch`] for slices of the wrong length,
    /// [`ModelError::NonFinite`] for a non-finite entry.
    pub fn body_wrench(
        &self,
        rotor_speeds_rad_s: &[f64],
        tilt_angles_rad: &[f64],
    ) -> Result<Wrench, ModelError> {
        if rotor_speeds_rad_s.len() != self.rotor_count() {
            return Err(ModelError::LengthMismatch {
                field: "rotor_speeds_rad_s".into(),
                expected: self.rotor_count(),
                got: rotor_speeds_rad_s.len(),
            });
        }
        if tilt_angles_rad.len() != self.group_count() {
            return Err(ModelError::LengthMismatch {
                field: "tilt_angles_rad".into(),
                expected: self.group_count(),
                got: tilt_angles_rad.len(),
            });
        }
        if !rotor_speeds_rad_s.iter().all(|x| x.is_finite()) {
            return Err(ModelError::NonFinite {
                field: "rotor_speeds_rad_s".into(),
            });
        }
        if !tilt_angles_rad.iter().all(|x| x.is_finite()) {
            return Err(ModelError::NonFinite {
                field: "tilt_angles_rad".into(),
            });
        }
        let mut force = Vector3::zeros();
        let mut torque = Vector3::zeros();
        let mut k = 0;
        for (arm, &a) in self.arms.iter().zip(tilt_angles_rad) {
            let d = arm.thrust_axis(a);
            let p = arm.position();
            for r in &arm.rotors {
                let w2 = rotor_speeds_rad_s[k] * rotor_speeds_rad_s[k];
                let f = d * (r.thrust_coefficient * w2);
                force += f;
                torque += p.cross(&f) + d * (r.drag_sign * r.drag_coefficient * w2);
                k += 1;
            }
        }
        Ok(Wrench { force, torque })
    }

    /// The allocation variable `x` (lateral, vertical per group) of group thrusts `f_i` (N) and
    /// tilts `a_i` (rad): `x_i = f_i [sin a_i, cos a_i]`. Writes `2n` values into `x`.
    ///
    /// # Errors
    /// [`ModelError::LengthMismatch`] for slices of the wrong length.
    pub fn split_from_thrust_tilt(
        &self,
        thrusts_n: &[f64],
        tilts_rad: &[f64],
        x: &mut [f64],
    ) -> Result<(), ModelError> {
        let n = self.group_count();
        for (name, len, expected) in [
            ("thrusts_n", thrusts_n.len(), n),
            ("tilts_rad", tilts_rad.len(), n),
            ("x", x.len(), 2 * n),
        ] {
            if len != expected {
                return Err(ModelError::LengthMismatch {
                    field: name.into(),
                    expected,
                    got: len,
                });
            }
        }
        for i in 0..n {
            x[2 * i] = thrusts_n[i] * sin(tilts_rad[i]);
            x[2 * i + 1] = thrusts_n[i] * cos(tilts_rad[i]);
        }
        Ok(())
    }

    /// Unit tool axis `z_t = [sin(phi_t), 0, -cos(phi_t)]` in the body frame.
    #[must_use]
    pub fn tool_axis_body(&self) -> Vector3<f64> {
        let phi = self.tool.phi_t_rad;
        Vector3::new(sin(phi), 0.0, -cos(phi))
    }

    /// Rotation `R_bt` of the tool frame in the body frame (columns `x_t, y_t, z_t`), with
    /// `y_t = y_b` and `x_t = y_t x z_t`.
    #[must_use]
    pub fn tool_rotation_body(&self) -> Matrix3<f64> {
        let z = self.tool_axis_body();
        let y = Vector3::y();
        let x = y.cross(&z);
        Matrix3::from_columns(&[x, y, z])
    }

    /// Tool tip (origin of the tool frame) in the body frame, m.
    #[must_use]
    pub fn tool_tip_body_m(&self) -> Vector3<f64> {
        self.tool_axis_body() * self.tool.length_m
    }

    /// Rotation `R_bc` of the camera frame in the body frame.
    #[must_use]
    pub fn camera_rotation_body(&self) -> Matrix3<f64> {
        let q = self.camera.orientation_in_tool_xyzw;
        let quat =
            crate::so3::quat_from_xyzw(q).unwrap_or_else(|_| nalgebra::UnitQuaternion::identity());
        self.tool_rotation_body() * crate::so3::quat_to_matrix(&quat)
    }

    /// Origin of the camera frame in the body frame, m.
    #[must_use]
    pub fn camera_position_body_m(&self) -> Vector3<f64> {
        self.tool_tip_body_m()
            + self.tool_rotation_body() * Vector3::from(self.camera.position_in_tool_m)
    }

    /// Thrust share needed to hover level: `m g / sum(f_max)` (0 to 1 for a vehicle that can
    /// hover with all groups vertical).
    #[must_use]
    pub fn hover_thrust_share(&self) -> f64 {
        self.weight_n() / self.total_thrust_max_n()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The classic hexarotor mixer of a "+x between two arms" hexarotor (arms at
    /// 30 + 60 i deg, radius r): per rotor, thrust 1, roll moment `r sin psi`,
    /// pitch moment `-r cos psi`, no yaw from thrust with counter-rotating pairs.
    #[test]
    fn zero_tilt_matches_classic_hexarotor_mixer() {
        let v = Vehicle::bodie2019();
        let a = v.effectiveness_matrix();
        assert_eq!(a.ncols(), 12);
        for i in 0..6 {
            let psi = (30.0 + 60.0 * i as f64).to_radians();
            let vert = a.column(2 * i + 1);
            let expected = [
                0.0,
                0.0,
                1.0,
                0.3 * psi.sin(),
                -0.3 * psi.cos(),
                0.0, // no yaw from thrust
            ];
            for k in 0..6 {
                assert!(
                    (vert[k] - expected[k]).abs() < 1e-12,
                    "group {i} row {k}: {} vs {}",
                    vert[k],
                    expected[k]
                );
            }
        }
        // Total thrust of a uniform hover: sum of vertical columns = [0,0,6,0,0,0].
        let mut x = [0.0; 12];
        for i in 0..6 {
            x[2 * i + 1] = 1.0;
        }
        let w = &a * nalgebra::DVector::from_row_slice(&x);
        assert!(
            (w - nalgebra::DVector::from_row_slice(&[0.0, 0.0, 6.0, 0.0, 0.0, 0.0])).norm() < 1e-12
        );
    }

    #[test]
    fn lateral_columns_are_tangential_and_make_yaw() {
        let v = Vehicle::bodie2019();
        for i in 0..6 {
            let (lat, _) = v.effectiveness_columns(i).unwrap();
            let arm = &v.arms[i];
            // Lateral force is perpendicular to the arm and horizontal.
            let f = Vector3::new(lat[0], lat[1], lat[2]);
            assert!(f.dot(&arm.position()).abs() < 1e-12);
            assert!(f.z.abs() < 1e-12);
            // It makes a yaw moment of magnitude r (0.3 m per newton).
            assert!((lat[5].abs() - 0.3).abs() < 1e-12);
        }
    }

    proptest! {
        #[test]
        fn forward_model_equals_a_x(
            speeds in proptest::collection::vec(100.0..1000.0f64, 6),
            tilts in proptest::collection::vec(-3.1..3.1f64, 6),
        ) {
            let v = Vehicle::bodie2019();
            // Both rotors of a group at the group's speed, as the allocator commands.
            let rotor_speeds: Vec<f64> = speeds.iter().flat_map(|&s| [s, s]).collect();
            let w = v.body_wrench(&rotor_speeds, &tilts).unwrap();
            let thrusts: Vec<f64> = speeds.iter().map(|s| 2.0 * 1.0e-5 * s * s).collect();
            let mut x = vec![0.0; 12];
            v.split_from_thrust_tilt(&thrusts, &tilts, &mut x).unwrap();
            let ax = v.effectiveness_matrix() * nalgebra::DVector::from_vec(x);
            let diff = (w.to_vector() - ax).norm();
            prop_assert!(diff < 1e-10 * (1.0 + w.to_vector().norm()), "diff {diff}");
        }

        #[test]
        fn forward_model_equals_a_x_with_net_drag(
            speeds in proptest::collection::vec(100.0..1000.0f64, 6),
            tilts in proptest::collection::vec(-3.1..3.1f64, 6),
        ) {
            // A classic hexarotor: one rotor per arm, alternating spin, so drag makes yaw.
            let mut v = Vehicle::bodie2019();
            for (i, arm) in v.arms.iter_mut().enumerate() {
                arm.rotors.truncate(1);
                arm.rotors[0].drag_sign = if i % 2 == 0 { 1.0 } else { -1.0 };
            }
            let w = v.body_wrench(&speeds, &tilts).unwrap();
            let thrusts: Vec<f64> = speeds.iter().map(|s| 1.0e-5 * s * s).collect();
            let mut x = vec![0.0; 12];
            v.split_from_thrust_tilt(&thrusts, &tilts, &mut x).unwrap();
            let ax = v.effectiveness_matrix() * nalgebra::DVector::from_vec(x);
            prop_assert!((w.to_vector() - ax).norm() < 1e-10 * (1.0 + w.to_vector().norm()));
        }
    }

    #[test]
    fn forward_model_rejects_bad_input() {
        let v = Vehicle::bodie2019();
        assert!(matches!(
            v.body_wrench(&[0.0; 11], &[0.0; 6]),
            Err(ModelError::LengthMismatch { .. })
        ));
        let mut s = [500.0; 12];
        s[3] = f64::NAN;
        assert!(matches!(
            v.body_wrench(&s, &[0.0; 6]),
            Err(ModelError::NonFinite { .. })
        ));
    }

    #[test]
    fn tool_frame_is_right_handed_and_declined() {
        let mut v = Vehicle::bodie2019();
        for phi_deg in [30.0_f64, 90.0] {
            v.tool.phi_t_rad = phi_deg.to_radians();
            let r = v.tool_rotation_body();
            assert!((r.determinant() - 1.0).abs() < 1e-12);
            assert!((r.transpose() * r - Matrix3::identity()).norm() < 1e-12);
            let z = r.column(2);
            // Declined by phi_t from -z_b.
            let angle = (-z[2]).acos().to_degrees();
            assert!((angle - phi_deg).abs() < 1e-9);
            assert!(z[1].abs() < 1e-15);
        }
        // phi_t = 90 deg: the tool points along +x_b.
        v.tool.phi_t_rad = core::f64::consts::FRAC_PI_2;
        assert!((v.tool_axis_body() - Vector3::x()).norm() < 1e-12);
        assert!((v.tool_tip_body_m() - Vector3::new(0.6, 0.0, 0.0)).norm() < 1e-12);
    }
}
