//! The built-in scenarios: the paper's experiments of Table III, embedded in the binary from
//! the TOML files in `sim/scenarios/` (which double as examples of the format).

use crate::scenario::{Scenario, ScenarioError};

/// Name and TOML text of every built-in scenario, in the paper's order.
pub const BUILTIN: &[(&str, &str)] = &[
    ("rope-pull-1", include_str!("../scenarios/rope-pull-1.toml")),
    ("rope-pull-2", include_str!("../scenarios/rope-pull-2.toml")),
    ("rope-pull-3", include_str!("../scenarios/rope-pull-3.toml")),
    ("rope-pull-4", include_str!("../scenarios/rope-pull-4.toml")),
    ("rope-pull-5", include_str!("../scenarios/rope-pull-5.toml")),
    (
        "push-and-slide",
        include_str!("../scenarios/push-and-slide.toml"),
    ),
    (
        "tof-servoing",
        include_str!("../scenarios/tof-servoing.toml"),
    ),
    ("contact-ndt", include_str!("../scenarios/contact-ndt.toml")),
    (
        "force-eval-1",
        include_str!("../scenarios/force-eval-1.toml"),
    ),
    (
        "force-eval-2",
        include_str!("../scenarios/force-eval-2.toml"),
    ),
];

/// The built-in scenario of a name.
///
/// # Errors
/// [`ScenarioError::Invalid`] for an unknown name (the message lists the known ones), or a
/// parse error of the embedded file (a bug, caught by the tests).
pub fn builtin(name: &str) -> Result<Scenario, ScenarioError> {
    let (_, text) =
        BUILTIN
            .iter()
            .find(|(n, _)| *n == name)
            .ok_or_else(|| ScenarioError::Invalid {
                name: name.into(),
                field: "scenario".into(),
                message: format!(
                    "no built-in scenario of that name; known: {}",
                    BUILTIN
                        .iter()
                        .map(|(n, _)| *n)
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            })?;
    Scenario::from_toml_str(text, &format!("built-in {name}"))
}

/// Cross-scenario checks of `omav run all`: the paper's comparisons between experiments.
/// Each is `(description, left scenario, left metric, right scenario, right metric)`, holding
/// when left > right.
pub const COMPARISONS: &[(&str, &str, &str, &str, &str)] = &[
    (
        "rope pull 2 (m* 0.1) moves more than rope pull 1 (m* 0.25) under a smaller force",
        "rope-pull-2",
        "max_position_deviation_m",
        "rope-pull-1",
        "max_position_deviation_m",
    ),
    (
        "rope pull 1 (m* 0.25) is compliant: it moves more than rope pull 3 (m* 5) under 2.5 times less force",
        "rope-pull-1",
        "max_position_deviation_m",
        "rope-pull-3",
        "max_position_deviation_m",
    ),
    (
        "rope pull 4 (I_zz* 0.25) yields in yaw more than rope pull 5 (I_zz* 5) under the same torque",
        "rope-pull-4",
        "max_yaw_deviation_rad",
        "rope-pull-5",
        "max_yaw_deviation_rad",
    ),
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_builtin_parses() {
        for (name, _) in BUILTIN {
            let s = builtin(name).unwrap();
            assert_eq!(&s.name, name);
        }
        assert!(
            builtin("nope")
                .unwrap_err()
                .to_string()
                .contains("rope-pull-1")
        );
    }
}

#[cfg(test)]
mod surface_task_tests {
    use super::*;

    #[test]
    fn surface_task_fields_are_validated_by_name() {
        let (_, text) = BUILTIN.iter().find(|(n, _)| *n == "tof-servoing").unwrap();
        let slow = text.replace("max_speed_m_s = 0.3", "max_speed_m_s = 0.1");
        let e = Scenario::from_toml_str(&slow, "t.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("task.max_speed_m_s"), "{e}");
        let bad_goal = text.replace(
            "approach_tool_goal_m = [0.5472, 0.0, 3.5031]",
            "approach_tool_goal_m = [0.5472, 0.0, nan]",
        );
        let e = Scenario::from_toml_str(&bad_goal, "t.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("task.approach_tool_goal_m"), "{e}");
        let typo = text.replace("approach_keep_attitude", "approach_keep_atitude");
        let e = Scenario::from_toml_str(&typo, "t.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("approach_keep_atitude"), "{e}");
    }
}
