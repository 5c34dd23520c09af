//! Table III by name: every row's `phi_t` and multipliers exactly as printed, the frame each
//! row is read in, the lookup error for an unknown name, TOML loading with a preset as base and
//! key-by-key overrides, unknown keys rejected (also in nested tables), and a round trip.

use omav_impedance::{
    GainConfig, ImpedanceConfig, ImpedanceController, ImpedanceError, MultiplierFrame, Preset,
};
use omav_model::Vehicle;

/// Table III, transcribed independently of the crate: name, phi_t (deg), m_x, m_y, m_z,
/// I_xx, I_yy, I_zz.
const TABLE_III: [(&str, f64, [f64; 6]); 10] = [
    ("rope-pull-1", 90.0, [0.25, 0.25, 1.0, 1.0, 1.0, 1.0]),
    ("rope-pull-2", 90.0, [0.1, 0.1, 1.0, 1.0, 1.0, 1.0]),
    ("rope-pull-3", 90.0, [5.0, 5.0, 1.0, 1.0, 1.0, 1.0]),
    ("rope-pull-4", 90.0, [5.0, 5.0, 5.0, 5.0, 5.0, 0.25]),
    ("rope-pull-5", 90.0, [5.0, 5.0, 5.0, 5.0, 5.0, 5.0]),
    ("push-and-slide", 90.0, [5.0, 5.0, 0.25, 5.0, 5.0, 5.0]),
    ("tof-servoing", 30.0, [5.0, 5.0, 0.5, 5.0, 5.0, 5.0]),
    ("contact-ndt", 90.0, [5.0, 5.0, 0.25, 5.0, 5.0, 5.0]),
    ("force-eval-1", 90.0, [5.0, 5.0, 0.25, 5.0, 5.0, 5.0]),
    ("force-eval-2", 90.0, [5.0, 5.0, 2.0, 5.0, 5.0, 5.0]),
];

#[test]
fn presets_match_table_iii() {
    assert_eq!(Preset::ALL.len(), TABLE_III.len());
    for (p, (name, phi, mult)) in Preset::ALL.iter().zip(TABLE_III) {
        assert_eq!(p.name(), name);
        assert_eq!(name.parse::<Preset>().unwrap(), *p);
        let c = ImpedanceConfig::preset(name).unwrap();
        assert!((c.phi_t_rad.to_degrees() - phi).abs() < 1e-12, "{name}");
        assert_eq!(c.mass_multipliers, [mult[0], mult[1], mult[2]], "{name}");
        assert_eq!(c.inertia_multipliers, [mult[3], mult[4], mult[5]], "{name}");
        assert_eq!(c.gains, GainConfig::default(), "{name}: same gains for all");
        assert_eq!(c.estimator.gain_per_s, [1.0; 6], "{name}: unity K_I");
        let frame = if name.starts_with("rope-pull") {
            MultiplierFrame::Body
        } else {
            MultiplierFrame::Tool
        };
        assert_eq!(c.multiplier_frame, frame, "{name}");
        c.validate().unwrap();
        let mut vehicle = Vehicle::bodie2019();
        c.apply_tool_angle(&mut vehicle);
        ImpedanceController::new(&vehicle, &c).unwrap();
    }
    assert_eq!(ImpedanceConfig::default(), Preset::PushAndSlide.config());
}

#[test]
fn unknown_preset_names_itself_and_the_known_ones() {
    let err = ImpedanceConfig::preset("rope-pull-6").unwrap_err();
    assert_eq!(
        err,
        ImpedanceError::UnknownPreset {
            name: "rope-pull-6".into()
        }
    );
    let msg = err.to_string();
    assert!(msg.contains("`rope-pull-6`"), "{msg}");
    for (name, _, _) in TABLE_III {
        assert!(msg.contains(name), "{msg} lacks {name}");
    }
    let toml_err = ImpedanceConfig::from_toml_str("preset = \"Push-And-Slide\"").unwrap_err();
    assert!(toml_err.to_string().contains("Push-And-Slide"));
}

#[test]
fn tof_servoing_is_compliant_along_the_30_degree_tool_axis() {
    let c = ImpedanceConfig::preset("tof-servoing").unwrap();
    let mut vehicle = Vehicle::bodie2019();
    c.apply_tool_angle(&mut vehicle);
    let ctrl = ImpedanceController::new(&vehicle, &c).unwrap();
    let z_t = vehicle.tool_axis_body();
    assert!(
        (z_t - omav_model::nalgebra::Vector3::new(0.5, 0.0, -(3.0f64.sqrt()) / 2.0)).norm() < 1e-12
    );
    let lam = ctrl.multiplier_body().fixed_view::<3, 3>(0, 0).into_owned();
    assert!((lam * z_t - z_t * 0.5).norm() < 1e-12);
    let x_t = vehicle.tool_rotation_body().column(0).into_owned();
    assert!((lam * x_t - x_t * 5.0).norm() < 1e-12);
}

#[test]
fn tool_angle_must_match_the_vehicle() {
    let c = ImpedanceConfig::preset("tof-servoing").unwrap();
    let err = ImpedanceController::new(&Vehicle::bodie2019(), &c).unwrap_err();
    assert!(matches!(err, ImpedanceError::ToolAngleMismatch { .. }));
    assert!(err.to_string().contains("apply_tool_angle"), "{err}");
}

#[test]
fn toml_overrides_a_preset_key_by_key() {
    let text = r#"
        preset = "rope-pull-4"
        inertia_multipliers = [5.0, 5.0, 0.5]
        attitude_error = "vee"
        [gains]
        damping_ratio = [0.8, 0.8, 0.8, 0.9, 0.9, 0.9]
        [estimator]
        gain_per_s = [2.0, 2.0, 2.0, 1.0, 1.0, 1.0]
    "#;
    let c = ImpedanceConfig::from_toml_str(text).unwrap();
    let base = Preset::RopePull4.config();
    assert_eq!(c.inertia_multipliers, [5.0, 5.0, 0.5]);
    assert_eq!(c.mass_multipliers, base.mass_multipliers);
    assert_eq!(c.multiplier_frame, MultiplierFrame::Body);
    assert_eq!(c.attitude_error, omav_impedance::AttitudeErrorKind::Vee);
    assert_eq!(c.gains.damping_ratio, [0.8, 0.8, 0.8, 0.9, 0.9, 0.9]);
    assert_eq!(
        c.gains.natural_frequency_rad_s,
        base.gains.natural_frequency_rad_s
    );
    assert_eq!(c.estimator.gain_per_s[0], 2.0);
    // Raw gains.
    let raw =
        ImpedanceConfig::from_toml_str("[gains]\nstiffness = [40.0, 40.0, 40.0, 3.0, 3.0, 3.0]\n")
            .unwrap();
    assert_eq!(raw.gains.stiffness, Some([40.0, 40.0, 40.0, 3.0, 3.0, 3.0]));
    assert_eq!(raw.gains.damping, None);
    // No preset: the default is the base.
    assert_eq!(
        ImpedanceConfig::from_toml_str("").unwrap(),
        ImpedanceConfig::default()
    );
}

#[test]
fn toml_rejects_unknown_keys_and_bad_values() {
    for (text, needle) in [
        ("mass_multiplier = [1.0, 1.0, 1.0]", "mass_multiplier"),
        (
            "[gains]\nnatural_frequency = [1.0, 1.0, 1.0, 1.0, 1.0, 1.0]",
            "natural_frequency",
        ),
        ("[estimator]\ngain = [1.0, 1.0, 1.0, 1.0, 1.0, 1.0]", "gain"),
        ("multiplier_frame = \"world\"", "world"),
        ("mass_multipliers = [1.0, 0.0, 1.0]", "mass_multipliers[1]"),
        (
            "[gains]\ndamping_ratio = [1.0, 1.0, 1.0, 1.0, -1.0, 1.0]",
            "gains.damping_ratio[4]",
        ),
        ("preset = 3", "preset"),
    ] {
        let err = ImpedanceConfig::from_toml_str(text).unwrap_err();
        assert!(err.to_string().contains(needle), "{text}: {err}");
    }
}

#[test]
fn toml_round_trip() {
    for p in Preset::ALL {
        let mut c = p.config();
        c.gains.damping = Some([10.0, 11.0, 12.0, 1.0, 1.1, 1.2]);
        let text = c.to_toml_string().unwrap();
        assert_eq!(ImpedanceConfig::from_toml_str(&text).unwrap(), c, "{text}");
        // Plain serde (as a scenario file embedding the table would use it).
        let back: ImpedanceConfig = toml::from_str(&text).unwrap();
        assert_eq!(back, c);
    }
}
