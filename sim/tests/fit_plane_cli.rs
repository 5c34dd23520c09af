//! The `omav fit-plane` contract (DESIGN.md): JSON with `valid`, `contact_point_m`, `normal`,
//! `distance_m`, `points_used`, `rms_residual_m` in the file's frame, the normal back toward
//! the sensor; `"valid": false` with a `"reason"` and exit 0 for a readable but unusable
//! cloud; non-zero exit and a message on stderr for an unreadable file.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use omav_perception::{PcdEncoding, PlyEncoding, PointCloud, write_pcd, write_ply};

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("omav-fit-plane-cli-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn omav(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_omav"))
        .args(args)
        .output()
        .unwrap()
}

fn json(out: &Output) -> serde_json::Value {
    assert!(
        out.status.success(),
        "stderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

/// A grid on the plane z = 0.6 + tan(tilt) x, with every 30th point a flying pixel if asked.
fn plane(tilt_deg: f64, flying: bool) -> Vec<[f64; 3]> {
    let t = tilt_deg.to_radians().tan();
    let mut pts = Vec::new();
    for i in -40..=40 {
        for j in -40..=40 {
            let (x, y) = (i as f64 * 0.0015, j as f64 * 0.0015);
            pts.push([x, y, 0.6 + t * x]);
        }
    }
    if flying {
        for (k, p) in pts.iter_mut().enumerate().filter(|(k, _)| k % 30 == 0) {
            p[2] = 0.2 + 0.0011 * k as f64;
        }
    }
    pts
}

fn write(path: &Path, pts: Vec<[f64; 3]>, pcd: Option<PcdEncoding>, ply: Option<PlyEncoding>) {
    let c = PointCloud::unorganized(pts);
    let mut f = std::fs::File::create(path).unwrap();
    if let Some(e) = pcd {
        write_pcd(&c, e, &mut f).unwrap();
    }
    if let Some(e) = ply {
        write_ply(&c, e, &mut f).unwrap();
    }
}

fn vec3(v: &serde_json::Value) -> [f64; 3] {
    let a = v.as_array().unwrap();
    assert_eq!(a.len(), 3);
    [
        a[0].as_f64().unwrap(),
        a[1].as_f64().unwrap(),
        a[2].as_f64().unwrap(),
    ]
}

#[test]
fn fits_a_tilted_plane_from_pcd_and_ply() {
    let dir = temp_dir("ok");
    let truth = {
        let a = 20f64.to_radians();
        [a.sin(), 0.0, -a.cos()]
    };
    let files = [
        ("a.pcd", Some(PcdEncoding::Ascii), None),
        ("b.pcd", Some(PcdEncoding::BinaryCompressed), None),
        ("c.ply", None, Some(PlyEncoding::BinaryBigEndian)),
        ("d.ply", None, Some(PlyEncoding::Ascii)),
    ];
    for (name, pcd, ply) in files {
        let path = dir.join(name);
        write(&path, plane(20.0, false), pcd, ply);
        let v = json(&omav(&["fit-plane", path.to_str().unwrap()]));
        assert_eq!(v["valid"], true, "{v}");
        let n = vec3(&v["normal"]);
        let dot: f64 = n.iter().zip(truth).map(|(a, b)| a * b).sum();
        assert!(dot > (1e-6f64).cos(), "{name}: {v}");
        let c = vec3(&v["contact_point_m"]);
        assert!(c[0].abs() < 1e-3 && (c[2] - 0.6).abs() < 1e-3, "{v}");
        assert!((v["distance_m"].as_f64().unwrap() - c[2]).abs() < 1e-12);
        assert!(v["points_used"].as_u64().unwrap() > 1000);
        assert!(v["rms_residual_m"].as_f64().unwrap() < 1e-6);
    }
    // Axis options, negative numbers included: an axis from (0.1, 0, 0) tilted back to the
    // grid centre, radius 1 cm.
    let path = dir.join("a.pcd");
    let v = json(&omav(&[
        "fit-plane",
        path.to_str().unwrap(),
        "--radius",
        "0.01",
        "--axis-origin",
        "0.1,0,0",
        "--axis-direction",
        "-0.1,0,0.6",
    ]));
    assert_eq!(v["valid"], true, "{v}");
    let n = vec3(&v["normal"]);
    assert!(n[0] * -0.1 + n[2] * 0.6 <= 0.0);
    assert!(v["points_used"].as_u64().unwrap() < 200);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn robust_flag_survives_flying_pixels() {
    let dir = temp_dir("robust");
    let path = dir.join("flying.pcd");
    write(&path, plane(10.0, true), Some(PcdEncoding::Binary), None);
    let truth = [10f64.to_radians().sin(), 0.0, -10f64.to_radians().cos()];
    let err = |v: &serde_json::Value| {
        let n = vec3(&v["normal"]);
        n.iter()
            .zip(truth)
            .map(|(a, b)| a * b)
            .sum::<f64>()
            .clamp(-1.0, 1.0)
            .acos()
            .to_degrees()
    };
    let plain = json(&omav(&["fit-plane", path.to_str().unwrap()]));
    let robust = json(&omav(&["fit-plane", path.to_str().unwrap(), "--robust"]));
    assert!(err(&plain) > 10.0, "{plain}");
    assert!(err(&robust) < 1.0, "{robust}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn unusable_clouds_exit_zero_with_a_reason() {
    let dir = temp_dir("invalid");
    let cases = [
        ("nan.pcd", vec![[f64::NAN; 3]; 50], "too_few_points"),
        (
            "two.ply",
            vec![[0.0, 0.0, 1.0], [0.01, 0.0, 1.0]],
            "too_few_points",
        ),
        (
            "line.pcd",
            (0..40)
                .map(|i| [0.001 * i as f64 - 0.02, 0.0, 1.0])
                .collect(),
            "collinear",
        ),
    ];
    for (name, pts, code) in cases {
        let path = dir.join(name);
        if name.ends_with(".ply") {
            write(&path, pts, None, Some(PlyEncoding::BinaryLittleEndian));
        } else {
            write(&path, pts, Some(PcdEncoding::Ascii), None);
        }
        let v = json(&omav(&["fit-plane", path.to_str().unwrap()]));
        assert_eq!(v["valid"], false, "{v}");
        assert_eq!(v["reason_code"], code, "{v}");
        assert!(!v["reason"].as_str().unwrap().is_empty());
        assert!(v.get("normal").is_none());
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn unreadable_files_and_bad_arguments_fail_with_a_message() {
    let dir = temp_dir("bad");
    let garbage = dir.join("garbage.pcd");
    std::fs::write(&garbage, b"\x00\x01 not a cloud").unwrap();
    let lying = dir.join("lying.pcd");
    std::fs::write(&lying, "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 100\nHEIGHT 1\nPOINTS 100\nDATA binary\n\0\0\0\0").unwrap();
    let missing = dir.join("missing.ply");
    for (path, needle) in [
        (&garbage, "not a PCD or PLY"),
        (&lying, "truncated"),
        (&missing, "cannot read"),
    ] {
        let out = omav(&["fit-plane", path.to_str().unwrap()]);
        assert!(!out.status.success());
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(needle), "{err}");
        assert!(out.stdout.is_empty());
    }
    let ok = dir.join("ok.pcd");
    write(&ok, plane(0.0, false), Some(PcdEncoding::Binary), None);
    // Each refusal names what is wrong (a negative radius reaches the check, not the parser).
    for (args, needle) in [
        (["--axis-direction", "0,0,0"], "direction is zero"),
        (["--radius", "-1"], "radius_m = -1"),
        (["--axis-origin", "1,2"], "--axis-origin"),
    ] {
        let mut a = vec!["fit-plane", ok.to_str().unwrap()];
        a.extend(args);
        let out = omav(&a);
        assert!(!out.status.success(), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(needle), "{args:?}: {err}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
