//! `rac model` on chains of every supported length (1 to 12 joints, generated here), and
//! its refusal of longer ones.
#![allow(
    clippy::unwrap_used,
    reason = "test code: an unwrap is its assertion (clippy.toml's allow-unwrap-in-tests covers #[test] functions, not their helpers)"
)]

use std::path::PathBuf;
use std::process::Command;
use std::sync::atomic::{AtomicUsize, Ordering};

/// A URDF of `n` revolute joints about alternating axes, each link 0.2 m long, 1 kg,
/// written to a directory of its own (`dir`).
fn chain_urdf(n: usize, dir: &std::path::Path) -> PathBuf {
    let mut body = String::from(
        r#"<link name="l0"><inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>"#,
    );
    for i in 1..=n {
        let axis = ["1 0 0", "0 1 0", "0 0 1"][i % 3];
        body.push_str(&format!(
            r#"<link name="l{i}"><inertial><origin xyz="0 0 0.1"/><mass value="1"/><inertia ixx="0.004" ixy="0" ixz="0" iyy="0.004" iyz="0" izz="0.001"/></inertial></link>
               <joint name="j{i}" type="revolute"><parent link="l{p}"/><child link="l{i}"/><origin xyz="0 0 0.2" rpy="0.1 0 0"/>
               <axis xyz="{axis}"/><limit lower="-3" upper="3" effort="100" velocity="2"/></joint>"#,
            p = i - 1
        ));
    }
    let path = dir.join(format!("chain{n}.urdf"));
    std::fs::write(&path, format!("<robot name=\"chain{n}\">{body}</robot>")).unwrap();
    path
}

/// Runs `rac model` on `chain_urdf(n)` with `states`, both in a directory of this call's
/// own: tests run in parallel, and two of them rewriting one `chain2.json` raced (seen in CI).
fn model(n: usize, states: &str) -> std::process::Output {
    static CALLS: AtomicUsize = AtomicUsize::new(0);
    let call = CALLS.fetch_add(1, Ordering::Relaxed);
    let dir = std::env::temp_dir().join(format!("rac-model-cmd-{}-{call}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let urdf = chain_urdf(n, &dir);
    let file = urdf.with_extension("json");
    std::fs::write(&file, states).unwrap();
    Command::new(env!("CARGO_BIN_EXE_rac"))
        .args(["model", "--urdf"])
        .arg(&urdf)
        .args(["--base", "l0", "--tip", &format!("l{n}"), "--states"])
        .arg(&file)
        .output()
        .unwrap()
}

#[test]
fn every_joint_count_from_1_to_12_works() {
    for n in 1..=12 {
        let v = |x: f64| format!("[{}]", vec![x.to_string(); n].join(","));
        let states = format!(
            r#"{{"states":[{{"q":{},"qd":{},"qdd":{},"tau":{}}}]}}"#,
            v(0.3),
            v(-0.2),
            v(0.5),
            v(1.0)
        );
        let out = model(n, &states);
        assert!(
            out.status.success(),
            "{n} joints: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(json["joints"].as_array().unwrap().len(), n);
        let s = &json["states"][0];
        assert_eq!(s["H"].as_array().unwrap().len(), n);
        assert_eq!(s["J_spatial"].as_array().unwrap().len(), 6);
        assert_eq!(s["J_spatial"][0].as_array().unwrap().len(), n);
        // RNEA and ABA are each other's inverse: ABA(q, q̇, RNEA(q, q̇, q̈)) = q̈ is checked
        // elsewhere; here H·qdd_aba + C q̇ + G must give back the input τ = 1.
        let h: Vec<Vec<f64>> = serde_json::from_value(s["H"].clone()).unwrap();
        let (c, g, a): (Vec<f64>, Vec<f64>, Vec<f64>) = (
            serde_json::from_value(s["C_qd"].clone()).unwrap(),
            serde_json::from_value(s["G"].clone()).unwrap(),
            serde_json::from_value(s["qdd_aba"].clone()).unwrap(),
        );
        for i in 0..n {
            let tau: f64 = (0..n).map(|j| h[i][j] * a[j]).sum::<f64>() + c[i] + g[i];
            assert!((tau - 1.0).abs() < 1e-9, "{n} joints, joint {i}: {tau}");
        }
    }
}

#[test]
fn thirteen_joints_are_refused_clearly() {
    let states = format!(r#"{{"states":[{{"q":[{}]}}]}}"#, vec!["0"; 13].join(","));
    let out = model(13, &states);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("13 joints") && err.contains("1 to 12"),
        "{err}"
    );
}

/// Finite but huge inputs used to print `null`s with exit 0: now every output must be
/// finite, or the command fails naming the state and the quantity (exit 2).
#[test]
fn huge_inputs_are_refused_not_printed_as_null() {
    let out = model(
        2,
        r#"{"states":[{"q":[0.1,0.2]},{"q":[0.1,0.2],"qd":[1e308,0.0]}]}"#,
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("states[1]") && err.contains("is not finite"),
        "{err}"
    );
    assert!(out.stdout.is_empty(), "nothing printed");
}
