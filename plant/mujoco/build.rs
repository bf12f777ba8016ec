//! MuJoCo's library is linked dynamically from `MUJOCO_DYNAMIC_LINK_DIR` (set in
//! `.cargo/config.toml` to `target/ext/mujoco`), and mujoco-rs's build script adds no
//! rpath: without one every binary, test and bench of this package would fail to start
//! (exit 127, `libmujoco.so.3.17.0` not found). A link argument does not propagate from
//! a dependency, so this package adds the rpath to all of its own targets.

fn main() {
    println!("cargo::rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    if std::env::var_os("CARGO_FEATURE_MUJOCO").is_some()
        && let Ok(dir) = std::env::var("MUJOCO_DYNAMIC_LINK_DIR")
    {
        println!("cargo::rustc-link-arg=-Wl,-rpath,{dir}");
    }
}
