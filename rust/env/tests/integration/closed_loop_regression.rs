//! Closed-loop regression: RMSE, max error and success of every controller on two `EuRoC`
//! scenarios and the position step, against committed values, so that no change moves the
//! published figures silently.
//!
//! Regenerate (after a deliberate change, and say so in the commit):
//!
//! ```text
//! QUADGAIN_REGENERATE=1 cargo test -p quadgain-env --test integration closed_loop_regression
//! ```
//!
//! Tolerance: the flights are deterministic, but the expected values are compared across
//! machines (the libm's `sin`/`cos`/`exp` and the solver's summation order may differ in the
//! last bits on other CPUs, and a closed loop carries such differences along), so figures must
//! agree within `REL_TOL` = 1 % relative or `ABS_TOL_M` = 0.5 mm absolute, whichever is larger;
//! success must agree exactly. Real changes of the loop move these figures by far more.
use std::collections::BTreeMap;
use std::sync::Arc;

use quadgain_control::flight::ControllerKind;
use quadgain_control::learned::LearnedRegulator;
use quadgain_control::regulator::{Regulator, ZeroRegulator};
use quadgain_control::ControlError;
use quadgain_env::eval::evaluate;
use quadgain_nn::Transformer;
use quadgain_sim::Scenario;
use serde::{Deserialize, Serialize};

const REL_TOL: f64 = 0.01;
const ABS_TOL_M: f64 = 5e-4;
const SCENARIOS: [&str; 3] = ["V1_02_medium", "V2_03_difficult", "step"];
const FIXTURE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/closed_loop.json");

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Expected {
    rmse_m: f64,
    max_err_m: f64,
    success: bool,
}

fn fixture_net() -> Arc<Transformer> {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../nn/tests/fixtures");
    let w = std::path::Path::new(dir).join("model.safetensors");
    let m = std::path::Path::new(dir).join("model.json");
    Arc::new(Transformer::load(&w, &m).expect("the committed nn fixture loads"))
}

fn measure() -> BTreeMap<String, Expected> {
    let net = fixture_net();
    let mut out = BTreeMap::new();
    for name in SCENARIOS {
        let sc = Scenario::builtin(name).unwrap();
        let path = Arc::new(sc.path.build(&sc.path_options).unwrap());
        for kind in ControllerKind::ALL {
            // `hybrid` flies the committed (untrained) fixture network: a regression of the
            // learned path, not a claim about a trained regulator
            let factory = || -> Result<Box<dyn Regulator>, ControlError> {
                Ok(if kind.adapts_gains() { Box::new(LearnedRegulator::new(Arc::clone(&net))?) } else { Box::new(ZeroRegulator) })
            };
            let (row, _) = evaluate(&sc, Arc::clone(&path), kind, sc.seed, &factory).unwrap();
            out.insert(format!("{name}/{kind}"), Expected { rmse_m: row.rmse_m, max_err_m: row.max_err_m, success: row.success });
        }
    }
    out
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= (REL_TOL * b.abs()).max(ABS_TOL_M)
}

#[test]
fn every_controller_flies_the_committed_figures() {
    let got = measure();
    if std::env::var_os("QUADGAIN_REGENERATE").is_some() {
        std::fs::write(FIXTURE, serde_json::to_string_pretty(&got).unwrap() + "\n").unwrap();
        eprintln!("wrote {FIXTURE}");
        return;
    }
    let text = std::fs::read_to_string(FIXTURE).expect("the committed fixture (regenerate: see the module docs)");
    let expected: BTreeMap<String, Expected> = serde_json::from_str(&text).unwrap();
    assert_eq!(got.keys().collect::<Vec<_>>(), expected.keys().collect::<Vec<_>>(), "the same flights");
    let mut bad = Vec::new();
    for (k, e) in &expected {
        let g = &got[k];
        if g.success != e.success || !close(g.rmse_m, e.rmse_m) || !close(g.max_err_m, e.max_err_m) {
            bad.push(format!("{k}: got {g:?}, committed {e:?}"));
        }
    }
    assert!(bad.is_empty(), "closed-loop figures moved (regenerate deliberately, see the module docs):\n{}", bad.join("\n"));
}
