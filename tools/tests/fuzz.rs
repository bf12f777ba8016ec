//! Fuzzing the scenario loader (every section, as all processes read it) and the states
//! JSON of `rac model`: mutated files never panic or hang, and a scenario every section
//! accepts runs in-process without a non-finite torque (`test_support::fuzz`; corpus in
//! `tools/fuzz/`, seeds also the shipped scenarios).

use scenario::Scenario;
use std::path::Path;
use test_support::{fuzz, repo};
use tools::closed_loop::run;
use tools::cmd::model::{evaluate, parse_states};

fn seeds(files: &[&str]) -> Vec<Vec<u8>> {
    files
        .iter()
        .map(|f| std::fs::read(repo(f)).unwrap())
        .collect()
}

#[test]
fn the_scenario_loader_survives_mutated_input_and_accepted_scenarios_run() {
    let seeds = seeds(&[
        "configs/scenarios/paper.toml",
        "configs/scenarios/panda.toml",
    ]);
    // Parsed as if it lay beside the shipped scenarios, so that its URDF path resolves.
    let file = repo("configs/scenarios/fuzz.toml");
    fuzz::run("scenario", &repo("tools/fuzz/scenario"), &seeds, |bytes| {
        let text = String::from_utf8_lossy(bytes).into_owned();
        let Ok(mut s) = Scenario::parse(text, &file) else {
            return false;
        };
        // Twenty ticks at most: the point is the set-up and the first steps.
        s.run.duration = Some(20.0 / s.control.rate_hz);
        if let Ok(log) = run(&s) {
            for row in &log.rows {
                assert!(row.tau.iter().all(|t| t.is_finite()), "a non-finite torque");
            }
        }
        true
    });
}

#[test]
fn the_states_file_survives_mutated_input() {
    let seeds = seeds(&["configs/examples/baxter_q0_states.json"]);
    let urdf = repo("configs/robots/baxter/baxter.urdf");
    let chain = model::urdf::ChainDescription::from_file(&urdf, "base", "right_hand").unwrap();
    let file = Path::new("states.json");
    let gravity = nalgebra::Vector3::new(0.0, 0.0, -9.81);
    fuzz::run("states", &repo("tools/fuzz/states"), &seeds, |bytes| {
        let Ok(states) = parse_states(&String::from_utf8_lossy(bytes), file) else {
            return false;
        };
        if let Ok(out) = evaluate(&chain, &states, gravity, file) {
            assert!(out.states.iter().all(|s| s.first_non_finite().is_none()));
            return true;
        }
        false
    });
}
