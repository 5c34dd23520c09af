//! Vehicle configuration: the embedded paper vehicle, TOML round trips, and every kind of bad
//! configuration rejected with an error that names the field.

use omav_model::{BODIE2019_TOML, ModelError, Vehicle};

fn close(a: &Vehicle, b: &Vehicle) -> bool {
    // Compare the numeric content through the TOML form, with a tolerance for the decimal
    // literals of the shipped file (cos 30 deg written to 16 digits).
    let ta: toml::Value = toml::from_str(&a.to_toml_string().unwrap()).unwrap();
    let tb: toml::Value = toml::from_str(&b.to_toml_string().unwrap()).unwrap();
    values_close(&ta, &tb)
}

fn values_close(a: &toml::Value, b: &toml::Value) -> bool {
    use toml::Value as V;
    match (a, b) {
        (V::Float(x), V::Float(y)) => (x - y).abs() <= 1e-12 * (1.0 + x.abs()),
        (V::Array(x), V::Array(y)) => {
            x.len() == y.len() && x.iter().zip(y).all(|(p, q)| values_close(p, q))
        }
        (V::Table(x), V::Table(y)) => {
            x.len() == y.len()
                && x.iter()
                    .all(|(k, v)| y.get(k).is_some_and(|w| values_close(v, w)))
        }
        _ => a == b,
    }
}

#[test]
fn shipped_file_is_the_default_vehicle() {
    let parsed = Vehicle::from_toml_str(BODIE2019_TOML).unwrap();
    assert!(close(&parsed, &Vehicle::bodie2019()));
    assert_eq!(Vehicle::default(), Vehicle::bodie2019());
}

#[test]
fn toml_round_trip_is_exact() {
    let v = Vehicle::bodie2019();
    let text = v.to_toml_string().unwrap();
    assert_eq!(Vehicle::from_toml_str(&text).unwrap(), v);
}

#[test]
fn partial_file_overrides_only_what_it_names() {
    let v =
        Vehicle::from_toml_str("mass_kg = 5.2\n[tool]\nphi_t_rad = 0.5235987755982988\n").unwrap();
    assert_eq!(v.mass_kg, 5.2);
    assert!((v.tool.phi_t_rad.to_degrees() - 30.0).abs() < 1e-12);
    assert_eq!(v.tool.length_m, Vehicle::bodie2019().tool.length_m);
    assert_eq!(v.arms, Vehicle::bodie2019().arms);
}

#[test]
fn hover_is_reachable_within_limits() {
    let v = Vehicle::bodie2019();
    // Level hover: every group vertical with an equal share of the weight.
    let share = v.weight_n() / v.group_count() as f64;
    let mut speeds = Vec::new();
    for arm in &v.arms {
        assert!(
            share <= arm.thrust_max_n(),
            "share {share} N over the limit"
        );
        assert!(share >= arm.thrust_min_n());
        let w = arm.speed_for_thrust(share);
        for r in &arm.rotors {
            assert!(w >= r.speed_min_rad_s && w <= r.speed_max_rad_s);
            speeds.push(w);
        }
    }
    let wrench = v.body_wrench(&speeds, &[0.0; 6]).unwrap();
    assert!((wrench.force.z - v.weight_n()).abs() < 1e-9);
    assert!(wrench.force.xy().norm() < 1e-12);
    assert!(wrench.torque.norm() < 1e-12);
}

/// Parses `text` appended to the default file with `edit` applied, expecting an error that
/// mentions `needle`.
fn rejects(edit: impl Fn(&mut Vehicle), needle: &str) {
    let mut v = Vehicle::bodie2019();
    edit(&mut v);
    let err = v.validate().expect_err("must be rejected");
    let msg = err.to_string();
    assert!(msg.contains(needle), "message {msg:?} must name {needle:?}");
    // The same error through the TOML path.
    let text = v.to_toml_string().unwrap();
    let err2 = Vehicle::from_toml_str(&text).expect_err("must be rejected from TOML");
    assert_eq!(err2.to_string(), msg);
}

#[test]
fn unknown_key_is_named() {
    let err = Vehicle::from_toml_str("mass_kgg = 3.0\n").unwrap_err();
    assert!(matches!(err, ModelError::Parse { .. }));
    assert!(err.to_string().contains("mass_kgg"), "{err}");
    let err = Vehicle::from_toml_str(
        "[[arms]]\nposition_m = [0.3, 0.0, 0.0]\ntilt_axis = [1.0, 0.0, 0.0]\ntilt_rate = 3.0\n",
    )
    .unwrap_err();
    assert!(err.to_string().contains("tilt_rate"), "{err}");
}

#[test]
fn missing_required_arm_field_is_named() {
    let err = Vehicle::from_toml_str("[[arms]]\nposition_m = [0.3, 0.0, 0.0]\n").unwrap_err();
    assert!(err.to_string().contains("tilt_axis"), "{err}");
}

#[test]
fn wrong_type_is_an_error() {
    let err = Vehicle::from_toml_str("mass_kg = \"heavy\"\n").unwrap_err();
    assert!(err.to_string().contains("mass_kg"), "{err}");
}

#[test]
fn bad_values_are_named() {
    rejects(|v| v.mass_kg = -1.0, "mass_kg");
    rejects(|v| v.mass_kg = 0.0, "mass_kg");
    rejects(|v| v.gravity_m_s2 = 0.0, "gravity_m_s2");
    rejects(|v| v.control_rate_hz = -5.0, "control_rate_hz");
    rejects(|v| v.inertia_kg_m2[2][2] = -0.1, "inertia_kg_m2");
    rejects(|v| v.inertia_kg_m2[0][1] = 0.05, "symmetric");
    rejects(|v| v.inertia_kg_m2[2][2] = 0.5, "triangle inequality");
    rejects(|v| v.arms.clear(), "arms");
    rejects(
        |v| v.arms[2].tilt_axis = [0.0, 0.0, 0.0],
        "arms[2].tilt_axis",
    );
    rejects(
        |v| v.arms[1].tilt_axis = [2.0, 0.0, 0.0],
        "arms[1].tilt_axis",
    );
    rejects(
        |v| v.arms[3].thrust_axis_at_zero_tilt = [0.0, 0.6, 0.8],
        "arms[3].thrust_axis_at_zero_tilt",
    );
    rejects(|v| v.arms[0].tilt_axis = [0.0, 0.0, 1.0], "perpendicular");
    rejects(
        |v| {
            v.arms[4].tilt_min_rad = 1.0;
            v.arms[4].tilt_max_rad = 0.5;
        },
        "arms[4].tilt_min_rad",
    );
    rejects(
        |v| v.arms[0].tilt_rate_max_rad_s = 0.0,
        "arms[0].tilt_rate_max_rad_s",
    );
    rejects(|v| v.arms[5].rotors.clear(), "arms[5].rotors");
    rejects(
        |v| {
            v.arms[1].rotors[1].speed_min_rad_s = 1200.0;
        },
        "arms[1].rotors[1].speed_min_rad_s",
    );
    rejects(
        |v| v.arms[0].rotors[0].thrust_coefficient = 0.0,
        "arms[0].rotors[0].thrust_coefficient",
    );
    rejects(
        |v| v.arms[0].rotors[1].drag_sign = 0.5,
        "arms[0].rotors[1].drag_sign",
    );
    rejects(|v| v.tool.phi_t_rad = 4.0, "tool.phi_t_rad");
    rejects(|v| v.tool.length_m = 0.0, "tool.length_m");
    rejects(
        |v| v.camera.orientation_in_tool_xyzw = [0.0, 0.0, 0.0, 2.0],
        "camera.orientation_in_tool_xyzw",
    );
    rejects(
        |v| v.camera.fov_horizontal_rad = 4.0,
        "camera.fov_horizontal_rad",
    );
    // A resolution past what a frame's rays can hold in memory (it panicked the simulated
    // camera with a capacity overflow).
    rejects(
        |v| {
            v.camera.width_px = 4_000_000_000;
            v.camera.height_px = 4_000_000_000;
        },
        "camera.width_px * camera.height_px",
    );
    rejects(
        |v| {
            v.camera.width_px = 4096;
            v.camera.height_px = 1025;
        },
        "camera.width_px * camera.height_px",
    );
    rejects(
        |v| v.allocation.wrench_weights[4] = 0.0,
        "allocation.wrench_weights[4]",
    );
    rejects(
        |v| v.allocation.regularization = -1.0,
        "allocation.regularization",
    );
}

#[test]
fn non_finite_values_are_named() {
    // TOML can spell nan and inf: they must not slip through.
    let err = Vehicle::from_toml_str("mass_kg = nan\n").unwrap_err();
    assert!(matches!(err, ModelError::NonFinite { ref field } if field == "mass_kg"));
    let err = Vehicle::from_toml_str("[tool]\nlength_m = inf\n").unwrap_err();
    assert!(err.to_string().contains("tool.length_m"));
}
