//! Times one RK4 plant step, one World step with the `V2_03_difficult` disturbances, and one
//! simulated second; prints one JSON object (median ns / us over repeated batches).
//!
//! `cargo run --release -p quadgain-sim --example plant_bench -- [--batches N]`

use std::hint::black_box;
use std::time::Instant;

use quadgain_sim::nalgebra::{Vector3, Vector4};
use quadgain_sim::{Plant, PlantConfig, QuadParams, Scenario, State, World};

fn median(mut x: Vec<f64>) -> f64 {
    x.sort_by(f64::total_cmp);
    x[x.len() / 2]
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let batches = args
        .iter()
        .position(|a| a == "--batches")
        .and_then(|i| args.get(i + 1))
        .and_then(|s| s.parse::<usize>().ok())
        .unwrap_or(31);
    let steps = 10_000;
    let params = QuadParams::default();
    let h = params.hover_rotor_speed();
    let cmd = Vector4::new(h + 5.0, h - 5.0, h + 3.0, h - 3.0);

    let Ok(mut plant) = Plant::new(params, PlantConfig::default()) else { return };
    let wind = Vector3::new(1.0, -0.5, 0.2);
    let torque = Vector3::new(0.001, 0.0, -0.001);
    let mut plant_ns = Vec::new();
    for _ in 0..batches {
        plant.set_state(State::hover(Vector3::new(0.0, 0.0, 1.0), 0.0, &params));
        let t0 = Instant::now();
        for _ in 0..steps {
            plant.step(black_box(&cmd), black_box(&wind), black_box(&torque));
        }
        plant_ns.push(t0.elapsed().as_nanos() as f64 / f64::from(steps));
        black_box(plant.state());
    }

    let Ok(scenario) = Scenario::builtin("V2_03_difficult") else { return };
    let Ok(config) = scenario.world_config() else { return };
    let Ok(mut world) = World::new(scenario.params(&params), config, scenario.seed) else { return };
    let start = State::hover(Vector3::new(0.0, 0.0, 1.5), 0.0, &params);
    let mut world_ns = Vec::new();
    for b in 0..batches {
        world.reset(&start, b as u64);
        let t0 = Instant::now();
        for _ in 0..steps {
            world.step(black_box(&cmd));
        }
        world_ns.push(t0.elapsed().as_nanos() as f64 / f64::from(steps));
        black_box(world.true_state());
    }
    let plant_step = median(plant_ns);
    let world_step = median(world_ns);
    let per_second = 1.0 / world.dt();
    println!(
        "{{\"plant_step_ns\": {plant_step:.1}, \"world_step_v2_03_ns\": {world_step:.1}, \
         \"plant_sim_second_us\": {:.1}, \"world_sim_second_v2_03_us\": {:.1}, \"dt_s\": {}, \
         \"steps_per_batch\": {steps}, \"batches\": {batches}}}",
        plant_step * per_second / 1000.0,
        world_step * per_second / 1000.0,
        world.dt()
    );
}
