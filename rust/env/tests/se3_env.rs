//! The learning env refuses `se3`: its action (the PID's alpha) would have nothing to adapt.
use quadgain_control::flight::ControllerKind;
use quadgain_env::{EnvConfig, EnvError};

#[test]
fn the_env_refuses_se3_with_a_clear_error() {
    let config = EnvConfig::from_json(r#"{"controller": "se3"}"#).expect("se3 is a known controller name");
    assert_eq!(config.controller, ControllerKind::Se3);
    let e = config.validate().unwrap_err();
    assert!(matches!(e, EnvError::NotAdaptive(ControllerKind::Se3)), "{e}");
    let msg = e.to_string();
    assert!(msg.contains("`se3`") && msg.contains("action would be ignored"), "{msg}");
}
