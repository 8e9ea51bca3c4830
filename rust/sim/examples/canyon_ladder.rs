//! Writes the urban canyon's calibration ladder (issue 20; docs/MODEL.md, "Urban canyon
//! calibration"): for each rooftop wind `U` given, the built-in `urban_canyon` scenario with its
//! disturbance replaced by the preset's components at that `U`
//! ([`quadgain_sim::wind::urban_canyon_components`]), as `<dir>/urban_canyon_u<U>.json`, named
//! `urban_canyon_u<U>`. Each file is written to a temporary name and renamed.
//!
//! `cargo run --release -p quadgain-sim --example canyon_ladder -- DIR 4 6 8 10 12`
use std::path::PathBuf;

use quadgain_sim::wind::urban_canyon_components;
use quadgain_sim::{DisturbanceSpec, Scenario};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let dir = PathBuf::from(args.next().ok_or("usage: canyon_ladder DIR U [U ...]")?);
    let base = Scenario::builtin("urban_canyon")?;
    for a in args {
        let u: f64 = a.parse().map_err(|e| format!("rooftop wind {a:?}: {e}"))?;
        let mut s = base.clone();
        s.name = format!("urban_canyon_u{a}");
        s.description = format!("The urban canyon's calibration rung at rooftop wind {a} m/s (issue 20).");
        s.disturbance = DisturbanceSpec { preset: None, intensity_scale: 1.0, components: urban_canyon_components(u) };
        s.validate()?;
        let path = dir.join(format!("{}.json", s.name));
        let tmp = dir.join(format!(".{}.json.tmp", s.name));
        std::fs::write(&tmp, serde_json::to_string_pretty(&s)?)?;
        std::fs::rename(&tmp, &path)?;
        println!("{}", path.display());
    }
    Ok(())
}
