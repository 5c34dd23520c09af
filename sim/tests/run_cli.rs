//! The `omav run` / `omav list` contract: exit status 0 when every assertion holds, 1 when one
//! fails, 2 on a usage or config error; `metrics.json` carries the keys DESIGN.md and the
//! experiments issue fix; logs and plots are written.

use std::path::PathBuf;
use std::process::Command;

fn omav() -> Command {
    Command::new(env!("CARGO_BIN_EXE_omav"))
}

fn temp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("omav-run-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Writes `text` as `dir/name`, runs it, expects the config-error exit (2) and returns stderr.
fn refused(dir: &std::path::Path, name: &str, text: &str) -> String {
    let file = dir.join(name);
    std::fs::write(&file, text).unwrap();
    let out = omav().args(["run"]).arg(&file).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(2), "{name}: {err}");
    err
}

#[test]
fn list_names_the_paper_experiments() {
    let out = omav().arg("list").output().unwrap();
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    for name in [
        "rope-pull-1",
        "rope-pull-5",
        "push-and-slide",
        "contact-ndt",
        "force-eval-1",
        "force-eval-2",
    ] {
        assert!(text.contains(name), "{name} missing from:\n{text}");
    }
}

#[test]
fn run_writes_metrics_logs_and_plots() {
    let dir = temp("rope");
    let out = omav()
        .args(["run", "rope-pull-5", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("metrics.json")).unwrap()).unwrap();
    for key in [
        "max_group_thrust_n",
        "thrust_limit_n",
        "max_tilt_rate_rad_s",
        "tilt_rate_limit_rad_s",
        "max_contact_force_n",
        "max_position_deviation_m",
        "max_yaw_deviation_rad",
        "peak_pull_force_n",
        "peak_pull_torque_nm",
    ] {
        assert!(m[key].is_number(), "{key}: {}", m[key]);
    }
    assert_eq!(m["scenario"], "rope-pull-5");
    assert_eq!(m["passed"], true);
    assert_eq!(m["non_finite"], false);
    for a in m["assertions"].as_array().unwrap() {
        for k in ["name", "value", "limit", "passed"] {
            assert!(!a[k].is_null(), "assertion field {k}");
        }
    }
    let csv = std::fs::read_to_string(dir.join("log.csv")).unwrap();
    assert!(csv.starts_with("time_s,"));
    assert!(csv.lines().count() > 1000);
    for f in ["log.mcap", "pose.png", "wrench.png", "contact.png"] {
        assert!(std::fs::metadata(dir.join(f)).unwrap().len() > 1000, "{f}");
    }
}

#[test]
fn failing_assertion_exits_1_and_bad_file_exits_2() {
    let dir = temp("user");
    let file = dir.join("tight.toml");
    std::fs::write(
        &file,
        "name = \"tight\"\nduration_s = 6.0\n[controller]\npreset = \"contact-ndt\"\n\
         [[surfaces]]\nshape = { kind = \"wall\", point_m = [1.0, 0.0, 0.0], normal = [-1.0, 0.0, 0.0] }\n\
         [task]\nkind = \"waypoints\"\nframe = \"tool\"\n\
         points = [{ time_s = 4.0, position_m = [1.1, 0.0, 1.0] }]\n\
         [[assertions]]\nmetric = \"max_contact_force_n\"\nmax = 0.5\n",
    )
    .unwrap();
    let out = omav()
        .args(["run"])
        .arg(&file)
        .arg("--out")
        .arg(dir.join("out"))
        .output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let m: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.join("out").join("metrics.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(m["passed"], false);

    let err = refused(
        &dir,
        "bad.toml",
        "name = \"bad\"\nduration_s = 1.0\nstrat = \"x\"\n[task]\nkind = \"hold\"\n",
    );
    assert!(err.contains("strat"), "the error must name the key: {err}");

    // A bad vehicle override: named once (the scenario's error carries the model's as its
    // cause too, and the report printed it twice).
    let err = refused(
        &dir,
        "bad_vehicle.toml",
        "name = \"bad\"\nduration_s = 1.0\n[vehicle]\nmass_kg = -2.0\n[task]\nkind = \"hold\"\n",
    );
    assert_eq!(
        err.matches("mass_kg: must be > 0, got -2").count(),
        1,
        "{err}"
    );

    let out = omav().args(["run", "no-such-scenario"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn shipped_examples_pass() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../examples");
    let mut n = 0;
    for entry in std::fs::read_dir(&root).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            let out = omav()
                .arg("run")
                .arg(&path)
                .arg("--out")
                .arg(temp(&format!("ex{n}")))
                .output()
                .unwrap();
            assert_eq!(
                out.status.code(),
                Some(0),
                "{}: {}",
                path.display(),
                String::from_utf8_lossy(&out.stdout)
            );
            n += 1;
        }
    }
    assert!(n >= 2, "examples/ must hold at least two scenario files");
}
