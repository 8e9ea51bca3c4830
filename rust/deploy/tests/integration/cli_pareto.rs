//! `quadgain tune`'s objective and Pareto sweep from the command line: `--effort-weight` is part
//! of the budget a gains file records (a partial tune with another weight is refused), and
//! `--pareto` writes the sweep file that `training/figures.py` draws.

use crate::common::{run_in, stderr, temp};

#[test]
fn the_effort_weight_is_recorded_and_another_one_is_refused() {
    let dir = temp("pareto-weight");
    let tune = |controllers: &str, w: &str| {
        run_in(&dir, &["tune", "--controllers", controllers, "--iterations", "1", "--population", "2", "--elite", "1", "--effort-weight", w, "--out", "gains.json"])
    };
    let o = tune("cascade-pid", "0.02");
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let g: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("gains.json")).unwrap()).unwrap();
    assert_eq!(g["report"]["objective"]["effort_weight"], 0.02);
    assert_eq!(g["report"]["budget"]["effort_weight"], 0.02);
    assert!(g["command"].as_str().unwrap().contains("--effort-weight 0.02"), "{}", g["command"]);
    assert_eq!(g["report"]["objective"]["tuning_set"]["seeds"], serde_json::json!([700_001, 700_002]));
    let terms = &g["report"]["controllers"]["cascade-pid"]["best_terms"];
    assert_eq!(terms["flights"], 12, "{terms}");
    // the same file, another objective: refused, untouched
    let text = std::fs::read_to_string(dir.join("gains.json")).unwrap();
    let o = tune("mpc-pid", "0.01");
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("same budget"), "{}", stderr(&o));
    assert_eq!(std::fs::read_to_string(dir.join("gains.json")).unwrap(), text);
    assert_ne!(run_in(&dir, &["tune", "--effort-weight", "-1", "--out", "x.json"]).status.code(), Some(0));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_tiny_sweep_writes_the_schema_figures_reads() {
    let dir = temp("pareto-sweep");
    let o = run_in(
        &dir,
        &["tune", "--controllers", "hybrid", "--iterations", "1", "--population", "2", "--elite", "1", "--pareto", "p.json", "--effort-weights", "0,0.05"],
    );
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let p: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("p.json")).unwrap()).unwrap();
    assert_eq!(p["schema"], 1);
    assert_eq!(p["effort_weights"], serde_json::json!([0.0, 0.05]));
    let front = &p["fronts"][0];
    assert_eq!(front["controller"], "hybrid");
    assert_eq!(front["gains_of"], "hybrid-fixed", "hybrid flies hybrid-fixed's gains");
    assert_eq!(front["regulator"], "shipped", "as the study flies it");
    for (i, w) in [0.0, 0.05].iter().enumerate() {
        let pt = &front["points"][i];
        assert_eq!(pt["effort_weight"], *w);
        assert_eq!(pt["evaluation"]["flights"], 15, "the study's nominal EuRoC flights: 5 x 3");
        assert!(pt["evaluation"]["rmse_m_median"].as_f64().unwrap() > 0.0);
        assert!(pt["evaluation"]["chattering_median"].as_f64().unwrap() > 0.0);
        assert_eq!(pt["tuning"]["flights"], 12);
    }
    assert!(p["rule"]["description"].as_str().unwrap().contains("knee"));
    // --effort-weights needs --pareto, and must increase
    assert_eq!(run_in(&dir, &["tune", "--effort-weights", "0,1"]).status.code(), Some(2));
    let o = run_in(&dir, &["tune", "--pareto", "q.json", "--effort-weights", "0.1,0.1", "--iterations", "1", "--population", "2", "--elite", "1"]);
    assert_ne!(o.status.code(), Some(0));
    assert!(stderr(&o).contains("strictly increasing"), "{}", stderr(&o));
    assert!(!dir.join("q.json").exists());
    let _ = std::fs::remove_dir_all(&dir);
}
