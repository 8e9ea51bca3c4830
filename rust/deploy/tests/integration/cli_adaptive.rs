//! The `quadgain` binary accepts the adaptive-control baselines `indi` and `l1-se3` wherever it
//! takes a controller; `certify` says they have nothing to certify; a partial tune writes their
//! own gain fields and keeps the file's other entries.

use crate::common::{run_in, stderr, temp};

fn ok_json(o: &std::process::Output) -> serde_json::Value {
    assert_eq!(o.status.code(), Some(0), "stderr: {}", stderr(o));
    serde_json::from_slice(&o.stdout).expect("JSON on stdout")
}

#[test]
fn fly_and_compare_accept_both() {
    let dir = std::env::temp_dir();
    for name in ["indi", "l1-se3"] {
        let row = ok_json(&run_in(&dir, &["fly", "--scenario", "hover", "--controller", name, "--duration", "3", "--json"]));
        assert_eq!(row["controller"], name);
        assert_eq!(row["success"], true);
        assert_eq!(row["regulator"], "zero", "{name} adapts no gains");
        assert!(row["mpc_counters"].is_null(), "{name} flies no MPC");
    }
    let rows = ok_json(&run_in(&dir, &["compare", "--scenarios", "hover", "--controllers", "indi,l1-se3,se3", "--seeds", "1", "--json"]));
    let names: Vec<&str> = rows.as_array().unwrap().iter().map(|r| r["controller"].as_str().unwrap()).collect();
    assert_eq!(names, ["indi", "l1-se3", "se3"]);
}

#[test]
fn certify_has_nothing_to_certify_for_them() {
    let o = run_in(&std::env::temp_dir(), &["certify", "--controllers", "indi,l1-se3"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout);
    for name in ["indi", "l1-se3"] {
        assert!(text.contains(&format!("## {name}\n\nno PID (nothing to certify)")), "{text}");
    }
}

#[test]
fn a_partial_tune_writes_their_fields() {
    let dir = temp("adaptive-tune");
    let tune = |controllers: &str| {
        run_in(&dir, &["tune", "--controllers", controllers, "--iterations", "1", "--population", "2", "--elite", "1", "--out", "gains.json"])
    };
    let o = tune("se3");
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let before: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("gains.json")).unwrap()).unwrap();
    let o = tune("indi,l1-se3");
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let after: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("gains.json")).unwrap()).unwrap();
    assert_eq!(after["controllers"]["se3"], before["controllers"]["se3"]);
    let indi = &after["controllers"]["indi"];
    assert!(indi["indi"]["filter_hz"].as_f64().is_some() && indi.get("se3").is_none() && indi.get("pid").is_none(), "{indi}");
    let l1 = &after["controllers"]["l1-se3"];
    assert!(l1["l1"]["cutoff_moment_radps"].as_f64().is_some() && l1["se3"]["kr_rp"].as_f64().is_some(), "{l1}");
    assert!(l1.get("indi").is_none() && l1.get("pid").is_none(), "{l1}");
    let _ = std::fs::remove_dir_all(&dir);
}
