//! With the `serde` feature, the settings load from text with defaults for missing keys and
//! misspelt keys rejected (`cargo test -p omav-perception --features serde`).
#![cfg(feature = "serde")]

use omav_perception::{FilterConfig, Method, PinholeIntrinsics, PlaneFitConfig};

#[test]
fn settings_take_defaults_and_reject_unknown_keys() {
    let c: PlaneFitConfig = serde_json::from_str(
        r#"{"radius_m": 0.03, "method": "robust", "robust": {"trim_sigmas": 2.5}}"#,
    )
    .unwrap();
    assert_eq!(c.radius_m, 0.03);
    assert_eq!(c.method, Method::Robust);
    assert_eq!(c.robust.trim_sigmas, 2.5);
    assert_eq!(c.min_points, PlaneFitConfig::default().min_points);
    assert!(serde_json::from_str::<PlaneFitConfig>(r#"{"radius": 0.03}"#).is_err());
    let f: FilterConfig = serde_json::from_str("{}").unwrap();
    assert_eq!(f, FilterConfig::default());
    let k: PinholeIntrinsics = serde_json::from_str(r#"{"width_px": 320}"#).unwrap();
    assert_eq!(k.width_px, 320);
    assert!(serde_json::from_str::<PinholeIntrinsics>(r#"{"fx": 1}"#).is_err());
}
