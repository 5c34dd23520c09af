//! The `omav alloc` and `omav bench` contracts of DESIGN.md: JSON lines in and out, a bad line
//! answered by `{"error": ...}` in its place while the rest go on, and the bench report's
//! fields.

use std::io::Write;
use std::process::{Command, Stdio};

fn omav(args: &[&str], stdin: &str) -> (String, bool) {
    omav_bytes(args, stdin.as_bytes())
}

fn omav_bytes(args: &[&str], stdin: &[u8]) -> (String, bool) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_omav"))
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("omav runs");
    child
        .stdin
        .take()
        .expect("stdin")
        .write_all(stdin)
        .expect("write stdin");
    let out = child.wait_with_output().expect("omav ends");
    (
        String::from_utf8(out.stdout).expect("utf8"),
        out.status.success(),
    )
}

/// Each line of `omav alloc`'s output, parsed (each must be JSON).
fn answers(out: &str) -> Vec<serde_json::Value> {
    out.lines()
        .map(|l| serde_json::from_str(l).expect("each answer is JSON"))
        .collect()
}

#[test]
fn alloc_refuses_a_bad_dt_naming_it() {
    for dt in ["-1", "-0.004", "nan", "inf"] {
        let out = Command::new(env!("CARGO_BIN_EXE_omav"))
            .args(["alloc", "--dt", dt])
            .stdin(Stdio::null())
            .output()
            .expect("omav runs");
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "--dt {dt}: {err}");
        assert!(
            err.contains("--dt must be a finite number of seconds >= 0"),
            "--dt {dt}: {err}"
        );
        assert!(out.stdout.is_empty(), "--dt {dt}");
    }
}

#[test]
fn alloc_answers_every_line_in_order() {
    let input = concat!(
        "{\"force\":[0,0,46.5975],\"torque\":[0,0,0]}\n",
        "not json\n",
        "{\"force\":[1,2],\"torque\":[0,0,0]}\n",
        "{\"force\":[3,0,46.6],\"torque\":[0,0.2,0]}\n",
        "{\"force\":[0,0,500],\"torque\":[0,0,0]}\n",
    );
    for strategy in ["pinv", "clarabel", "realtime"] {
        let (out, ok) = omav(&["alloc", "--strategy", strategy], input);
        assert!(ok, "{strategy}");
        let lines = answers(&out);
        assert_eq!(lines.len(), 5, "{strategy}: {out}");
        assert!(lines[1]["error"].is_string());
        assert!(lines[2]["error"].is_string());
        for i in [0, 3, 4] {
            let l = &lines[i];
            assert_eq!(l["rotor_speeds_rad_s"].as_array().unwrap().len(), 12);
            assert_eq!(l["tilt_angles_rad"].as_array().unwrap().len(), 6);
            assert_eq!(l["achieved_force"].as_array().unwrap().len(), 3);
            assert_eq!(l["achieved_torque"].as_array().unwrap().len(), 3);
            assert!(l["saturated"].is_boolean());
        }
        let fz = lines[0]["achieved_force"][2].as_f64().unwrap();
        assert!((fz - 46.5975).abs() < 1e-3, "{strategy}: hover fz {fz}");
        assert_eq!(lines[0]["saturated"], false);
        // 500 N up is beyond 120 N of thrust.
        assert_eq!(lines[4]["saturated"], true);
    }
}

/// A line that is not UTF-8 is a bad line like the others (it once ended the run, the lines
/// after it unanswered); blank lines get no answer; errors name the input line.
#[test]
fn alloc_answers_a_line_that_is_not_utf8_and_goes_on() {
    let hover = b"{\"force\":[0,0,46.6],\"torque\":[0,0,0]}\n";
    let mut input = Vec::new();
    input.extend_from_slice(hover);
    input.extend_from_slice(b"{\"force\":[0,0,\xff\xfe],\"torque\":[0,0,0]}\n");
    input.extend_from_slice(b"\n  \n");
    input.extend_from_slice(b"{\"force\":[1,2],\"torque\":[0,0,0]}\r\n");
    input.extend_from_slice(hover);
    let (out, ok) = omav_bytes(&["alloc", "--dt", "0"], &input);
    assert!(ok, "{out}");
    let lines = answers(&out);
    assert_eq!(lines.len(), 4, "{out}");
    assert_eq!(lines[1]["error"], "input line 2: not valid UTF-8", "{out}");
    let short = lines[2]["error"].as_str().expect("an error");
    assert!(
        short.starts_with("input line 5, column 14: bad wrench line: invalid length 2"),
        "{short}"
    );
    for i in [0, 3] {
        let fz = lines[i]["achieved_force"][2].as_f64().expect("an answer");
        assert!((fz - 46.6).abs() < 1e-3, "line {i}: {fz}");
    }
}

#[test]
fn alloc_rate_limit_follows_dt() {
    let input = "{\"force\":[20,0,46.6],\"torque\":[0,0,0]}\n".repeat(3);
    let tilts = |dt: &str| -> Vec<Vec<f64>> {
        let (out, ok) = omav(&["alloc", "--dt", dt], &input);
        assert!(ok);
        answers(&out)
            .iter()
            .map(|v| {
                v["tilt_angles_rad"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|x| x.as_f64().unwrap())
                    .collect()
            })
            .collect()
    };
    // Default dt is the control period (4 ms): at most 5 rad/s * 4 ms = 0.02 rad per line.
    let limited = tilts("0.004");
    for (k, line) in limited.iter().enumerate() {
        for a in line {
            assert!(a.abs() <= 0.02 * (k + 1) as f64 + 1e-9, "line {k}: {a}");
        }
    }
    let free = tilts("0");
    assert!(free[0].iter().any(|a| a.abs() > 0.1));
}

#[test]
fn alloc_rejects_unknown_strategy() {
    let (_, ok) = omav(&["alloc", "--strategy", "simplex"], "");
    assert!(!ok);
}

/// `--work-budget` sets `realtime`'s budget for the run, which the timed calls, the report
/// and its bound use (0 keeps the allocator's own).
#[test]
fn bench_takes_a_work_budget() {
    let bench = |budget: &str| {
        let (out, ok) = omav(
            &[
                "bench",
                "--json",
                "--solves",
                "300",
                "--reference-solves",
                "30",
                "--gap-samples",
                "10",
                "--work-budget",
                budget,
            ],
            "",
        );
        assert!(ok, "{out}");
        let v: serde_json::Value = serde_json::from_str(out.trim()).expect("JSON");
        let rows = v["strategies"].as_array().expect("strategies").clone();
        rows.into_iter().find(|r| r["name"] == "realtime").unwrap()
    };
    let rt = bench("1500");
    assert_eq!(rt["work_budget"].as_u64(), Some(1500), "{rt}");
    let bound = rt["budget_bound_us"].as_f64().expect("budget_bound_us");
    assert!(bound > 0.0 && bound.is_finite(), "{rt}");
    assert_eq!(bench("0")["work_budget"].as_u64(), Some(720));
    // The budget reaches the allocator the run times, not only the report: one unit affords
    // no step, so every call of the saturated sequence that needs one is stopped.
    let starved = bench("1");
    let capped = starved["budget_capped_calls"]
        .as_u64()
        .expect("budget_capped_calls");
    assert!(capped > 0, "{starved}");
    assert_eq!(rt["budget_capped_calls"].as_u64(), Some(0), "{rt}");
    let (_, ok) = omav(&["bench", "--work-budget", "many"], "");
    assert!(!ok);
}

#[test]
fn bench_json_has_the_contract_fields() {
    let (out, ok) = omav(
        &[
            "bench",
            "--json",
            "--solves",
            "600",
            "--reference-solves",
            "60",
            "--gap-samples",
            "20",
        ],
        "",
    );
    assert!(ok, "{out}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).expect("JSON");
    let rows = v["strategies"].as_array().expect("strategies");
    let names: Vec<&str> = rows.iter().map(|r| r["name"].as_str().unwrap()).collect();
    for n in ["pinv", "clarabel", "realtime"] {
        assert!(names.contains(&n), "{names:?}");
    }
    for r in rows {
        for f in [
            "p50_us",
            "p99_us",
            "p999_us",
            "max_us",
            "mean_iterations",
            "max_iterations",
            "active_share",
            "p50_active_us",
            "p99_active_us",
            "worst_objective_gap",
            "max_constraint_violation_n",
            "worst_case_us",
            "worst_case_iterations",
        ] {
            assert!(r[f].is_number(), "{}: {f} missing in {r}", r["name"]);
        }
        let worst = r["worst_case_us"].as_f64().unwrap();
        assert!(worst > 0.0 && worst.is_finite(), "{r}");
        assert!(r["max_constraint_violation_n"].as_f64().unwrap() <= 1e-6);
    }
    let rt = rows.iter().find(|r| r["name"] == "realtime").unwrap();
    assert!(rt["worst_objective_gap"].as_f64().unwrap() <= 1e-6);
    // The clock's own share of a timed call: an empty section, below the cheapest strategy's
    // median (whose every call holds one).
    let clock = v["clock_pair_p50_us"].as_f64().expect("clock_pair_p50_us");
    let pinv_p50 = rows.iter().find(|r| r["name"] == "pinv").unwrap()["p50_us"]
        .as_f64()
        .unwrap();
    assert!(
        clock >= 0.0 && clock <= pinv_p50,
        "clock {clock} us, pinv {pinv_p50} us"
    );
    // The ratio to clarabel on active calls, from the two rows of this run.
    let clarabel = rows.iter().find(|r| r["name"] == "clarabel").unwrap();
    assert_eq!(clarabel["clarabel_ratio_p50_active"].as_f64(), Some(1.0));
    let ratio = rt["clarabel_ratio_p50_active"].as_f64().expect("ratio");
    let expected =
        clarabel["p50_active_us"].as_f64().unwrap() / rt["p50_active_us"].as_f64().unwrap();
    assert!((ratio - expected).abs() <= 1e-12 * expected, "{rt}");
    // The bound on one call: the smaller of the caps' and the work budget's, from each phase's
    // measured cost.
    let num = |f: &str| rt[f].as_f64().unwrap_or_else(|| panic!("{f} in {rt}"));
    let (bound, caps, budget) = (
        num("worst_case_bound_us"),
        num("caps_bound_us"),
        num("budget_bound_us"),
    );
    assert!(
        bound > 0.0 && bound.is_finite() && bound == caps.min(budget),
        "{rt}"
    );
    assert_eq!(rt["work_budget"].as_u64(), Some(720), "{rt}");
    // The budget's measured margin: the hardest call's units (the sequences have active
    // calls, which use some) and the calls the budget stopped.
    let most = rt["max_work_used"].as_u64().expect("max_work_used");
    assert!(most > 0, "{rt}");
    assert!(rt["budget_capped_calls"].is_u64(), "{rt}");
    let pinv = rows.iter().find(|r| r["name"] == "pinv").unwrap();
    assert!(pinv["max_work_used"].is_null(), "{pinv}");
    let phases = rt["phases"].as_array().expect("phases");
    let names: Vec<&str> = phases.iter().map(|p| p["name"].as_str().unwrap()).collect();
    assert_eq!(
        names,
        [
            "start",
            "wrench_dual",
            "primal",
            "dual_active_set",
            "interior_point"
        ]
    );
    for p in phases {
        for f in [
            "cap",
            "weight",
            "runs",
            "us_per_run",
            "us_per_step",
            "mean_steps",
        ] {
            assert!(p[f].as_f64().is_some_and(|x| x >= 0.0), "{f} in {p}");
        }
    }
    let pinv = rows.iter().find(|r| r["name"] == "pinv").unwrap();
    assert!(pinv["worst_case_bound_us"].is_null(), "{pinv}");
}
