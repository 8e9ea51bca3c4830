//! One-change ablations of hybrid-fixed's disturbance rejection on the study's EuRoC part
//! (the five sequences x 3 seeds, each with its calm twin): median DRR and RMSE of the shipped
//! configuration and of each change alone (benchmarks/RESULTS.md, issue 18).
//!
//! `cargo run --release -p quadgain-env --example drr_ablation`
use std::sync::Arc;

use quadgain_control::flight::{ControllerKind, FlightConfig};
use quadgain_control::regulator::ZeroRegulator;
use quadgain_control::config_for;
use quadgain_env::eval::{calm_twin, fly};
use quadgain_sim::Scenario;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let kind = ControllerKind::HybridFixed;
    let base = config_for(kind);
    let variants: Vec<(&str, FlightConfig)> = vec![
        ("as shipped", base.clone()),
        ("hover-thrust estimate off", FlightConfig { hover_thrust: quadgain_control::hover::HoverThrustConfig { enabled: false, ..base.hover_thrust }, ..base.clone() }),
        ("roll/pitch Kff 0.9, unfiltered", {
            let mut c = base.clone();
            c.pid.kff[0] = 0.9;
            c.pid.kff[1] = 0.9;
            c
        }),
        ("yaw feedforward unfiltered", {
            let mut c = base.clone();
            c.pid.feedforward_tau[2] = 0.0;
            c
        }),
        ("issue 13's uncertified gains and MPC weights", {
            let mut c = base.clone();
            // tuned/gains.json before the certificate (hybrid-fixed): roll/pitch 343 / 468 / 18.9
            c.pid.base.kp = [343.365_142_560_896_97, 343.365_142_560_896_97, 50.0, 20.385_205_968_424_003];
            c.pid.base.ki = [467.732_501_798_327_06, 467.732_501_798_327_06, 50.0, 15.156_858_534_731_406];
            c.pid.base.kd = [18.854_827_437_990_508, 18.854_827_437_990_508, 11.0, 11.216_797_976_022_807];
            c.mpc.q_pos_xy = 14.110_678_381_452_711;
            c.mpc.q_pos_z = 34.515_748_803_343_1;
            c.mpc.q_vel_xy = 0.548_648_424_476_283_6;
            c.mpc.q_vel_z = 1.097_296_848_952_567_2;
            c
        }),
        ("those gains, only the PID", {
            let mut c = base.clone();
            c.pid.base.kp = [343.365_142_560_896_97, 343.365_142_560_896_97, 50.0, 20.385_205_968_424_003];
            c.pid.base.ki = [467.732_501_798_327_06, 467.732_501_798_327_06, 50.0, 15.156_858_534_731_406];
            c.pid.base.kd = [18.854_827_437_990_508, 18.854_827_437_990_508, 11.0, 11.216_797_976_022_807];
            c
        }),
        ("those MPC weights, only", {
            let mut c = base.clone();
            c.mpc.q_pos_xy = 14.110_678_381_452_711;
            c.mpc.q_pos_z = 34.515_748_803_343_1;
            c.mpc.q_vel_xy = 0.548_648_424_476_283_6;
            c.mpc.q_vel_z = 1.097_296_848_952_567_2;
            c
        }),
    ];
    println!("| variant | median DRR | median RMSE [m] |\n|---|---|---|");
    for (name, mut config) in variants {
        // a variant the certificate would refuse is flown as given (this is a measurement)
        config.certificate.parameter_range = 0.0;
        config.certificate.phase_margin_deg = 0.0;
        config.certificate.gain_margin_db = 0.0;
        let (mut drr, mut rmse) = (Vec::new(), Vec::new());
        for sc_name in ["MH_01_easy", "V1_01_easy", "V1_02_medium", "V2_02_medium", "V2_03_difficult"] {
            let sc = Scenario::builtin(sc_name)?;
            let path = Arc::new(sc.path.build(&sc.path_options)?);
            for i in 0..3 {
                let seed = sc.seed + i;
                let (flight, log) = fly(&sc, Arc::clone(&path), kind, &config, seed, &mut ZeroRegulator)?;
                let (_, calm) = fly(&calm_twin(&sc), Arc::clone(&path), kind, &config, seed, &mut ZeroRegulator)?;
                let m = flight.metrics(&log, Some(&calm))?;
                drr.extend(m.drr);
                rmse.push(m.position_rmse_m);
            }
        }
        println!("| {name} | {:.3} | {:.4} |", median(drr), median(rmse));
    }
    Ok(())
}
