//! `rac-mujoco-plant render` (feature `render`): pictures of a recorded run, from MuJoCo's
//! offscreen renderer. The scenario's robot (its primitive collision shapes: the project
//! ships no meshes) and the scene's boxes are drawn at the joint positions of the record's
//! rows nearest the chosen times, one PNG per time, `<out>/frame_<t>s.png`.
//!
//! The record is any `record` recording of the scenario's chain, MCAP or CSV
//! (`rac-controller --record` or `rac-plant`/`rac-mujoco-plant --record`). On Linux MuJoCo renders through
//! EGL; without a GPU Mesa's software device (llvmpipe) works headless.

use crate::process::{Loaded, MujocoError, load};
use crate::robot::body_pose;
use clap::Args;
use mujoco_rs::prelude::*;
use mujoco_rs::renderer::MjRenderer;
use record::{Row, read};
use scenario::check::Origin;
use std::path::PathBuf;

/// `rac-mujoco-plant render`'s flags.
#[derive(Args, Debug, Clone)]
pub struct RenderArgs {
    /// Scenario file (TOML): the robot and `[mujoco]`'s scene.
    #[arg(long)]
    pub scenario: PathBuf,
    /// The recording (`.mcap`, else CSV) of a run of that scenario.
    #[arg(long)]
    pub from: PathBuf,
    /// Times to draw [s], comma-separated (each the nearest row's).
    #[arg(long, value_delimiter = ',', default_value = "0")]
    pub at: Vec<f64>,
    /// Directory of the pictures (created if missing).
    #[arg(long, default_value = "out/render")]
    pub out: PathBuf,
    /// Camera azimuth [deg] about the world's vertical.
    #[arg(long, default_value_t = 150.0)]
    pub azimuth: f64,
    /// Camera elevation [deg].
    #[arg(long, default_value_t = -25.0)]
    pub elevation: f64,
}

/// Width and height of the pictures [px] (MuJoCo's default offscreen buffer).
pub const SIZE: (u32, u32) = (640, 480);

/// Draws the frames; returns the files written.
///
/// # Errors
/// [`MujocoError`]: a bad flag, scenario or record, or the renderer failed.
pub fn render(args: &RenderArgs) -> Result<Vec<PathBuf>, MujocoError> {
    let loaded = load(&args.scenario)?;
    let (header, rows) = read(&args.from)?;
    let names = &loaded.scenario.chain.joint_names;
    if &header.joints != names {
        return Err(Origin::flag("--from")
            .invalid(format!(
                "{}: expected a record of joints {}, got {}",
                args.from.display(),
                names.join(", "),
                header.joints.join(", ")
            ))
            .into());
    }
    let frames = args
        .at
        .iter()
        .map(|&t| nearest(&rows, t).ok_or_else(|| span_error(args, &rows, t)))
        .collect::<Result<Vec<_>, _>>()?;
    std::fs::create_dir_all(&args.out).map_err(|e| MujocoError::Render {
        what: format!("{}", args.out.display()),
        message: e.to_string(),
    })?;
    draw(&loaded, args, &frames)
}

fn span_error(args: &RenderArgs, rows: &[Row], t: f64) -> MujocoError {
    let (first, last) = (
        rows.first().map_or(0.0, |r| r.t),
        rows.last().map_or(0.0, |r| r.t),
    );
    Origin::flag("--at")
        .invalid(format!(
            "{t} s is outside the record {} ([{first}, {last}] s)",
            args.from.display()
        ))
        .into()
}

/// The row nearest `t`, if `t` is within the record's span (half a row's spacing).
fn nearest(rows: &[Row], t: f64) -> Option<&Row> {
    let (first, last) = (rows.first()?, rows.last()?);
    let slack = if rows.len() > 1 {
        0.5 * (last.t - first.t) / (rows.len() - 1) as f64
    } else {
        0.0
    };
    if !(t >= first.t - slack && t <= last.t + slack) {
        return None;
    }
    rows.iter()
        .min_by(|a, b| (a.t - t).abs().total_cmp(&(b.t - t).abs()))
}

fn renderer_error(e: impl std::fmt::Debug) -> MujocoError {
    MujocoError::Render {
        what: "MuJoCo's offscreen renderer".into(),
        message: format!("{e:?}"),
    }
}

fn draw(loaded: &Loaded, args: &RenderArgs, frames: &[&Row]) -> Result<Vec<PathBuf>, MujocoError> {
    let robot = &loaded.robot;
    let mut model = robot.model.clone();
    // No lights in a URDF: a brighter headlight instead.
    let light = &mut model.vis_mut().headlight;
    light.ambient = [0.35; 3];
    light.diffuse = [0.8; 3];
    let model = &model;
    let mut data = MjData::new(model);
    let mut renderer = MjRenderer::builder()
        .width(SIZE.0)
        .height(SIZE.1)
        .rgb(true)
        .build(model)
        .map_err(renderer_error)?
        .with_png_compression(png::Compression::Balanced);
    data.forward();
    let (base, tip) = (
        body_pose(&data, robot.base_body).translation.vector,
        body_pose(&data, robot.tip_body).translation.vector,
    );
    let mut camera = MjvCamera::new_free(model);
    let centre = 0.5 * (base + tip);
    camera.lookat = [centre.x, centre.y, centre.z];
    camera.distance = 1.8 * (tip - base).norm().max(0.2);
    camera.azimuth = args.azimuth;
    camera.elevation = args.elevation;
    renderer.set_camera(camera);
    let mut written = Vec::new();
    for row in frames {
        for (i, j) in robot.joints.iter().enumerate() {
            data.qpos_mut()[j.qpos] = row.q[i];
        }
        data.forward();
        renderer.sync_data(&mut data).map_err(renderer_error)?;
        renderer.render().map_err(renderer_error)?;
        let file = args.out.join(format!("frame_{:.3}s.png", row.t));
        renderer.save_rgb(&file).map_err(renderer_error)?;
        written.push(file);
    }
    Ok(written)
}
