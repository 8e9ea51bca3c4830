//! The learning env refuses the full-rate baselines (`se3`, `indi`, `l1-se3`): its action (the
//! PID's alpha) would have nothing to adapt.
use quadgain_control::flight::ControllerKind;
use quadgain_env::{EnvConfig, EnvError};

#[test]
fn the_env_refuses_se3_with_a_clear_error() {
    for kind in [ControllerKind::Se3, ControllerKind::Indi, ControllerKind::L1Se3] {
        let config = EnvConfig::from_json(&format!(r#"{{"controller": "{kind}"}}"#)).expect("a known controller name");
        assert_eq!(config.controller, kind);
        let e = config.validate().unwrap_err();
        assert!(matches!(e, EnvError::NotAdaptive(k) if k == kind), "{e}");
        let msg = e.to_string();
        assert!(msg.contains(&format!("`{kind}`")) && msg.contains("action would be ignored"), "{msg}");
    }
}
