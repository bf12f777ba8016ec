//! `rac-mujoco-plant`: the scenario's robot in MuJoCo as a plant process over iceoryx2
//! (the flags of `rac-plant`), and `rac-mujoco-plant check`, MuJoCo against the project's
//! model, and (feature `render`) `rac-mujoco-plant render`, pictures of a recorded run (`mujoco_plant::process` does the work).

use clap::Parser;
use mujoco_plant::process::{self, CheckArgs};
use plant::process::PlantArgs;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "rac-mujoco-plant",
    version,
    allow_negative_numbers = true,
    about = "The scenario's robot in MuJoCo as a plant process (iceoryx2): joint states out, torque commands in. `rac-mujoco-plant check --help`: MuJoCo against the project's model"
)]
struct Serve {
    #[command(flatten)]
    args: PlantArgs,
}

#[derive(Parser)]
#[command(
    name = "rac-mujoco-plant check",
    about = "Compare MuJoCo's mass matrix, bias forces and tip pose with the project's model at random states and print the largest differences"
)]
struct Check {
    #[command(flatten)]
    args: CheckArgs,
}

#[cfg(feature = "render")]
#[derive(Parser)]
#[command(
    name = "rac-mujoco-plant render",
    allow_negative_numbers = true,
    about = "Draw the robot at chosen times of a recorded run with MuJoCo's offscreen renderer (PNG)"
)]
struct Render {
    #[command(flatten)]
    args: mujoco_plant::render::RenderArgs,
}

fn main() -> ExitCode {
    // MuJoCo's warnings go to stderr only, not to a MUJOCO_LOG.TXT in the working directory.
    // SAFETY: no other thread exists yet, and no MuJoCo item is in use.
    unsafe {
        use mujoco_rs::wrappers::mj_logging::{log_config, set_log_config};
        set_log_config(log_config().with_logto_file(false));
    }
    let mut argv: Vec<_> = std::env::args_os().collect();
    match argv.get(1).and_then(|a| a.to_str()) {
        Some("check") => {
            argv.remove(1);
            rt::exit::exit(process::check(&Check::parse_from(argv).args).map(drop))
        }
        #[cfg(feature = "render")]
        Some("render") => {
            argv.remove(1);
            let args = Render::parse_from(argv).args;
            rt::exit::exit(mujoco_plant::render::render(&args).map(|files| {
                for f in files {
                    println!("{}", f.display());
                }
            }))
        }
        _ => rt::exit::exit(process::run(&Serve::parse_from(argv).args)),
    }
}
