//! The URDF loader: what it folds and merges, and the errors it gives for files it
//! must refuse (each names the file and the element at fault).
#![allow(
    clippy::unwrap_used,
    reason = "test code: an unwrap is its assertion (clippy.toml's allow-unwrap-in-tests covers #[test] functions, not their helpers)"
)]

mod common;
use common::repo;
use model::urdf::{ChainDescription, UrdfError};
use std::path::PathBuf;

/// Writes `body` inside `<robot>` to a temporary file and returns its path.
fn urdf(name: &str, body: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("rac-urdf-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(format!("{name}.urdf"));
    std::fs::write(
        &path,
        format!("<?xml version=\"1.0\"?>\n<robot name=\"{name}\">\n{body}\n</robot>\n"),
    )
    .unwrap();
    path
}

const INERTIAL: &str = r#"<inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>"#;

fn link(name: &str) -> String {
    format!(r#"<link name="{name}">{INERTIAL}</link>"#)
}

fn joint(name: &str, kind: &str, parent: &str, child: &str) -> String {
    format!(
        r#"<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>
           <origin xyz="0 0 0.1" rpy="0 0 0"/><axis xyz="0 0 1"/>
           <limit lower="-1" upper="1" effort="10" velocity="1"/></joint>"#
    )
}

/// base → a (revolute) → b (fixed) → c (revolute) → tip (fixed) → finger (revolute, off chain).
fn two_joint_arm() -> String {
    [
        link("base"),
        link("a"),
        link("b"),
        link("c"),
        link("tip"),
        link("finger"),
        joint("j1", "revolute", "base", "a"),
        joint("ab", "fixed", "a", "b"),
        joint("j2", "continuous", "b", "c"),
        joint("ctip", "fixed", "c", "tip"),
        joint("finger_joint", "prismatic", "tip", "finger"),
    ]
    .concat()
}

fn err(path: &std::path::Path, base: &str, tip: &str) -> String {
    let e = ChainDescription::from_file(path, base, tip).expect_err("must be refused");
    let msg = e.to_string();
    assert!(
        msg.contains(&path.display().to_string()),
        "names the file: {msg}"
    );
    msg
}

#[test]
fn fixed_joints_fold_and_attached_bodies_merge() {
    let path = urdf("arm", &two_joint_arm());
    let d = ChainDescription::from_file(&path, "base", "tip").unwrap();
    assert_eq!(d.joint_names, ["j1", "j2"]);
    assert_eq!(d.body_links, [vec!["a", "b"], vec!["c", "finger", "tip"]]);
    assert_eq!(d.bodies[0].mass, 2.0);
    assert_eq!(d.bodies[1].mass, 3.0);
    // j2 sits 0.1 above b, which sits 0.1 above a: the fixed joint is folded in.
    assert!((d.joints[1].origin.translation.vector.z - 0.2).abs() < 1e-15);
    assert!((d.tip_frame.translation.vector.z - 0.1).abs() < 1e-15);
    assert_eq!(
        d.joints[1].limits.upper,
        f64::INFINITY,
        "continuous joints have no position limit"
    );
    // A sub-chain works too, and Chain<N> checks N.
    assert_eq!(
        ChainDescription::from_file(&path, "b", "c")
            .unwrap()
            .joint_names,
        ["j2"]
    );
    assert!(d.chain::<2>().is_ok());
}

#[test]
fn baxter_hand_and_sensors_merge_into_the_last_link() {
    let d = ChainDescription::from_file(
        &repo("configs/robots/baxter/baxter.urdf"),
        "base",
        "right_hand",
    )
    .unwrap();
    let last = d.body_links.last().unwrap();
    for l in [
        "right_wrist",
        "right_hand",
        "right_gripper_base",
        "right_hand_camera",
        "right_hand_accelerometer",
    ] {
        assert!(
            last.iter().any(|x| x == l),
            "{l} merged into the last body: {last:?}"
        );
    }
}

#[test]
fn a_wrong_joint_count_is_refused() {
    let path = urdf("count", &two_joint_arm());
    let d = ChainDescription::from_file(&path, "base", "tip").unwrap();
    let msg = d.chain::<3>().unwrap_err().to_string();
    assert!(msg.contains("has 2 joints (j1, j2), expected 3"), "{msg}");
}

#[test]
fn a_missing_link_is_refused() {
    let path = urdf("missing", &two_joint_arm());
    let msg = err(&path, "base", "hand");
    assert!(
        msg.contains(
            "no link named 'hand' (the chain's tip); its links are a, b, base, c, finger, tip"
        ),
        "{msg}"
    );
    let path = urdf(
        "dangling",
        &[link("base"), joint("j", "revolute", "base", "nowhere")].concat(),
    );
    let msg = err(&path, "base", "base");
    assert!(
        msg.contains("'nowhere'") && msg.contains("joint 'j'"),
        "{msg}"
    );
}

#[test]
fn a_base_that_is_not_an_ancestor_is_refused() {
    let path = urdf("ancestor", &two_joint_arm());
    let msg = err(&path, "tip", "a");
    assert!(
        msg.contains(
            "'tip' is not an ancestor of link 'a'; the links from the root to it are base → a"
        ),
        "{msg}"
    );
    assert!(err(&path, "finger", "c").contains("not an ancestor"));
}

#[test]
fn floating_and_planar_joints_on_the_chain_are_refused() {
    for kind in ["floating", "planar"] {
        let body = [link("base"), link("a"), joint("free", kind, "base", "a")].concat();
        let path = urdf(kind, &body);
        let msg = err(&path, "base", "a");
        assert!(
            msg.contains(&format!("joint 'free' on the chain is '{kind}'")),
            "{msg}"
        );
    }
}

#[test]
fn non_physical_inertias_are_refused() {
    let bad = [
        (
            r#"<mass value="-1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/>"#,
            "mass must be",
        ),
        (
            r#"<mass value="1"/><inertia ixx="-0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/>"#,
            "positive semi-definite",
        ),
        (
            r#"<mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.05"/>"#,
            "triangle inequality",
        ),
    ];
    for (k, (inertial, what)) in bad.iter().enumerate() {
        let body = [
            link("base"),
            format!(r#"<link name="a"><inertial>{inertial}</inertial></link>"#),
            joint("j", "revolute", "base", "a"),
        ]
        .concat();
        let path = urdf(&format!("inertia{k}"), &body);
        let msg = err(&path, "base", "a");
        assert!(
            msg.contains("link 'a' <inertial>") && msg.contains(what),
            "{msg}"
        );
    }
}

#[test]
fn bad_joint_values_are_refused() {
    let body = [
        link("base"),
        link("a"),
        r#"<joint name="j" type="revolute"><parent link="base"/><child link="a"/><axis xyz="0 0 0"/>
           <limit lower="-1" upper="1" effort="10" velocity="1"/></joint>"#
            .to_string(),
    ]
    .concat();
    let msg = err(&urdf("axis", &body), "base", "a");
    assert!(
        msg.contains("joint 'j'") && msg.contains("<axis xyz>"),
        "{msg}"
    );
    let body = [
        link("base"),
        link("a"),
        r#"<joint name="j" type="revolute"><parent link="base"/><child link="a"/><axis xyz="0 0 1"/>
           <limit lower="1" upper="-1" effort="10" velocity="1"/></joint>"#
            .to_string(),
    ]
    .concat();
    assert!(err(&urdf("limits", &body), "base", "a").contains("lower < upper"));
}

#[test]
fn malformed_xml_is_refused() {
    let path = urdf("malformed", "<link name=\"base\"><inertial></link>");
    assert!(matches!(
        ChainDescription::from_file(&path, "base", "base"),
        Err(UrdfError::Parse { .. })
    ));
    err(&path, "base", "base");
    let missing = PathBuf::from("/nonexistent/robot.urdf");
    assert!(err(&missing, "base", "tip").contains("cannot read URDF"));
}

#[test]
fn a_link_with_two_parents_is_refused() {
    let body = [
        link("base"),
        link("a"),
        joint("j1", "revolute", "base", "a"),
        joint("j2", "revolute", "base", "a"),
    ]
    .concat();
    assert!(err(&urdf("tree", &body), "base", "a").contains("child of two joints"));
}

/// A loop of joints away from the root (each link has one parent) and a joint whose parent
/// is its child: refused at once naming a joint on the loop, where the walk from the tip
/// used to run forever (memory growing by about 30 MB/s).
#[test]
fn kinematic_loops_and_self_loops_are_refused() {
    let body = [
        link("base"),
        link("a"),
        link("b"),
        joint("ab", "revolute", "a", "b"),
        joint("ba", "revolute", "b", "a"),
    ]
    .concat();
    let msg = err(&urdf("cycle", &body), "base", "a");
    assert!(msg.contains("kinematic loop"), "{msg}");
    assert!(msg.contains("'ab'") || msg.contains("'ba'"), "{msg}");

    let body = [
        link("base"),
        link("a"),
        joint("j", "revolute", "base", "a"),
        joint("self", "revolute", "a", "a"),
    ]
    .concat();
    // `a` then has two parents (j and self); either refusal names the joint.
    let msg = err(&urdf("self_loop", &body), "base", "a");
    assert!(msg.contains("'self'"), "{msg}");
    let body = [link("base"), joint("self", "revolute", "base", "base")].concat();
    let msg = err(&urdf("self_loop_root", &body), "base", "base");
    assert!(
        msg.contains("joint 'self' closes a kinematic loop"),
        "{msg}"
    );
}

#[test]
fn duplicate_link_and_joint_names_are_refused() {
    let mut body = two_joint_arm();
    body.push_str(r#"<link name="a"><inertial><mass value="99"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>"#);
    let msg = err(&urdf("duplicate_link", &body), "base", "tip");
    assert!(msg.contains("two links are named 'a'"), "{msg}");

    let mut body = two_joint_arm();
    body.push_str(&link("extra"));
    body.push_str(&joint("j1", "revolute", "tip", "extra"));
    let msg = err(&urdf("duplicate_joint", &body), "base", "tip");
    assert!(msg.contains("two joints are named 'j1'"), "{msg}");
}

/// Finite but absurd values are refused naming the element, so that every accepted model
/// has finite kinematics and dynamics.
#[test]
fn magnitudes_beyond_any_arm_are_refused() {
    let arm = two_joint_arm();
    for (name, from, to, expected) in [
        (
            "mass",
            r#"<mass value="1"/>"#,
            r#"<mass value="1e308"/>"#,
            "mass must be in [0, 10000] kg",
        ),
        (
            "inertia",
            r#"ixx="0.01""#,
            r#"ixx="1e300""#,
            "inertia values",
        ),
        (
            "origin",
            r#"xyz="0 0 0.1""#,
            r#"xyz="1e300 0 0.1""#,
            "|x|, |y|, |z| ≤ 100 m",
        ),
        (
            "effort",
            r#"effort="10""#,
            r#"effort="1e300""#,
            "<limit effort> of a revolute joint must be in (0, 1e6] N·m or N, got 1e300",
        ),
        (
            "velocity",
            r#"velocity="1""#,
            r#"velocity="1e308""#,
            "<limit velocity> of a revolute joint must be in (0, 10000] rad/s or m/s, got 1e308",
        ),
        (
            "position",
            r#"lower="-1""#,
            r#"lower="-1e300""#,
            "within ±1000 rad or m, got lower -1e300",
        ),
    ] {
        // In link `a` (the base link's inertia is not used) or the first joint, `j1`.
        let a = link("a");
        let body = if a.contains(from) {
            arm.replacen(&a, &a.replacen(from, to, 1), 1)
        } else {
            arm.replacen(from, to, 1)
        };
        assert_ne!(body, arm, "{name}: the replacement applies");
        let msg = err(&urdf(&format!("huge_{name}"), &body), "base", "tip");
        assert!(msg.contains(expected), "{name}: {msg}");
    }
}

/// Only regular files are read: a FIFO (which would block forever) or a directory is refused.
#[test]
fn a_fifo_or_a_directory_is_refused_without_blocking() {
    let dir = std::env::temp_dir().join(format!("rac-urdf-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let fifo = dir.join("robot.fifo");
    let _ = std::fs::remove_file(&fifo);
    let made = std::process::Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .unwrap();
    assert!(made.success());
    assert!(err(&fifo, "base", "tip").contains("not a regular file"));
    assert!(err(&dir, "base", "tip").contains("not a regular file"));
}

/// Issue 22: values no arm has, each refused naming the joint or link, the value and the
/// accepted range; a continuous joint may still give no `<limit>` at all.
#[test]
fn values_no_arm_has_are_refused() {
    let arm = two_joint_arm();
    // In the first joint, j1 (revolute), unless the case says otherwise.
    for (name, from, to, expected) in [
        (
            "rpy",
            r#"rpy="0 0 0""#,
            r#"rpy="1e300 0 0""#,
            "joint 'j1': <origin rpy> must be finite with each |roll|, |pitch|, |yaw| ≤ 10 rad, got [1e300, 0, 0]",
        ),
        (
            "rpy_edge",
            r#"rpy="0 0 0""#,
            r#"rpy="0 -10.000001 0""#,
            "≤ 10 rad, got [0, -10.000001, 0]",
        ),
        (
            "upper_inf",
            r#"upper="1""#,
            r#"upper="inf""#,
            "joint 'j1': <limit> of a revolute joint needs finite lower and upper within ±1000 rad or m, got lower -1 upper inf (a joint without position limits is type \"continuous\")",
        ),
        (
            "lower_inf",
            r#"lower="-1""#,
            r#"lower="-inf""#,
            "got lower -inf upper 1",
        ),
        (
            "zero_range",
            r#"lower="-1" upper="1""#,
            r#"lower="0.5" upper="0.5""#,
            "joint 'j1': <limit> needs lower < upper, got lower 0.5 upper 0.5 (a joint that cannot move is type \"fixed\")",
        ),
        (
            "effort_zero",
            r#"effort="10""#,
            r#"effort="0""#,
            "joint 'j1': <limit effort> of a revolute joint must be in (0, 1e6] N·m or N, got 0 (the joint could not move",
        ),
        (
            "velocity_zero",
            r#"velocity="1""#,
            r#"velocity="0""#,
            "<limit velocity> of a revolute joint must be in (0, 10000] rad/s or m/s, got 0",
        ),
        (
            "axis_tiny",
            r#"<axis xyz="0 0 1"/>"#,
            r#"<axis xyz="0 0 2e-9"/>"#,
            "joint 'j1': <axis xyz> must be a finite vector of length ≥ 0.001",
        ),
        (
            "inertial_rpy",
            r#"<inertial><mass"#,
            r#"<inertial><origin rpy="0 0 1e300"/><mass"#,
            "link 'a' <inertial>: <origin rpy> must be finite",
        ),
    ] {
        let a = link("a");
        let body = if name == "inertial_rpy" {
            arm.replacen(&a, &a.replacen(from, to, 1), 1)
        } else {
            arm.replacen(from, to, 1)
        };
        assert_ne!(body, arm, "{name}: the replacement applies");
        let msg = err(&urdf(&format!("no_arm_{name}"), &body), "base", "tip");
        assert!(msg.contains(expected), "{name}: {msg}");
    }
    // At the edges: accepted.
    for (name, from, to) in [
        (
            "rpy_at_edge",
            r#"rpy="0 0 0""#,
            r#"rpy="10 -10 6.28318530718""#,
        ),
        (
            "axis_at_edge",
            r#"<axis xyz="0 0 1"/>"#,
            r#"<axis xyz="0 0 0.001"/>"#,
        ),
    ] {
        let body = arm.replacen(from, to, 1);
        assert_ne!(body, arm, "{name}: the replacement applies");
        ChainDescription::from_file(&urdf(name, &body), "base", "tip")
            .unwrap_or_else(|e| panic!("{name}: {e}"));
    }
    // A continuous joint with no <limit> (URDF 1.0 and 1.2): no velocity or effort limit.
    for version in ["", r#" version="1.2""#] {
        let body = [
            link("base"),
            link("a"),
            r#"<joint name="spin" type="continuous"><parent link="base"/><child link="a"/><axis xyz="0 0 1"/></joint>"#.to_string(),
        ]
        .concat();
        let path = urdf(&format!("continuous{}", version.len()), &body);
        let text = std::fs::read_to_string(&path).unwrap().replacen(
            "<robot name",
            &format!("<robot{version} name"),
            1,
        );
        std::fs::write(&path, text).unwrap();
        let d = ChainDescription::from_file(&path, "base", "a").unwrap();
        let l = d.joints[0].limits;
        assert_eq!((l.velocity, l.effort), (0.0, 0.0), "{version}");
    }
    // URDF 1.2 reads a revolute joint's omitted limits as infinite: refused, saying so.
    let body = [
        link("base"),
        link("a"),
        r#"<joint name="j" type="revolute"><parent link="base"/><child link="a"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" velocity="1"/></joint>"#.to_string(),
    ]
    .concat();
    let path = urdf("omitted_effort", &body);
    let text = std::fs::read_to_string(&path).unwrap().replacen(
        "<robot name",
        r#"<robot version="1.2" name"#,
        1,
    );
    std::fs::write(&path, text).unwrap();
    let msg = err(&path, "base", "a");
    assert!(
        msg.contains(
            "must be in (0, 1e6] N·m or N, got inf (URDF 1.2 reads an omitted value as none"
        ),
        "{msg}"
    );
}

/// Issue 22: a chain whose moved links are massless has a singular mass matrix; its
/// dynamics check says which joint and which links (the kinematics alone load).
#[test]
fn a_joint_that_moves_no_mass_is_named() {
    let massless = |name: &str| format!(r#"<link name="{name}"/>"#);
    let body = [
        massless("base"),
        massless("a"),
        massless("b"),
        joint("j1", "revolute", "base", "a"),
        joint("j2", "revolute", "a", "b"),
    ]
    .concat();
    let path = urdf("massless", &body);
    let d = ChainDescription::from_file(&path, "base", "b").expect("kinematics load");
    let msg = d.check_dynamics().unwrap_err().to_string();
    assert!(
        msg.contains("joint 'j2' moves no mass: the links it carries (b) are all massless")
            && msg.contains("mass matrix H is singular"),
        "{msg}"
    );
    // Only the last link massless: its joint moves nothing either.
    let body = [
        link("base"),
        link("a"),
        massless("b"),
        joint("j1", "revolute", "base", "a"),
        joint("j2", "prismatic", "a", "b"),
    ]
    .concat();
    let d = ChainDescription::from_file(&urdf("massless_tip", &body), "base", "b").unwrap();
    assert!(
        d.check_dynamics()
            .unwrap_err()
            .to_string()
            .contains("joint 'j2'")
    );
    // A massless link carried along with a massive one is fine (Panda's link8).
    let body = [
        link("base"),
        massless("a"),
        link("b"),
        joint("j1", "revolute", "base", "a"),
        joint("j2", "revolute", "a", "b"),
    ]
    .concat();
    let d = ChainDescription::from_file(&urdf("massless_middle", &body), "base", "b").unwrap();
    d.check_dynamics().unwrap();
    for (urdf, base, tip) in [
        ("configs/robots/baxter/baxter.urdf", "base", "right_hand"),
        (
            "configs/robots/panda/panda.urdf",
            "panda_link0",
            "panda_link8",
        ),
        ("configs/robots/fr3/fr3.urdf", "base", "link8"),
        ("configs/robots/fr3/fr3_franky_sim.urdf", "base", "link8"),
    ] {
        let d = ChainDescription::from_file(&repo(urdf), base, tip).unwrap();
        d.check_dynamics().unwrap_or_else(|e| panic!("{urdf}: {e}"));
    }
}

/// Issue 23: a missing link in a large URDF lists the nearest names.
#[test]
fn a_missing_link_in_a_large_urdf_lists_the_nearest_names() {
    let msg = ChainDescription::from_file(
        &repo("configs/robots/baxter/baxter.urdf"),
        "base",
        "right_hnd",
    )
    .unwrap_err()
    .to_string();
    assert!(
        msg.contains("no link named 'right_hnd' (the chain's tip); the nearest of its")
            && msg.contains("links are right_hand,"),
        "{msg}"
    );
}
