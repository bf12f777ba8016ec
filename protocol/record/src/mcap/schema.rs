//! The recordings' schemas: for each topic, its schema name and its JSON Schema (the
//! `jsonschema` encoding), Foxglove's well-known ones under their names.

use super::{
    COMMAND, CONTACT, EVENTS, JOINT_STATES, ROBOT_DESCRIPTION, TELEMETRY, TF, TF_STATIC, TIMING,
    TIP_ACTUAL, TIP_DESIRED, TIP_TWIST, TRACKING,
};
use crate::Columns;

const TIME: &str = r#"{"type":"object","properties":{"sec":{"type":"integer","minimum":0},"nsec":{"type":"integer","minimum":0,"maximum":999999999}},"required":["sec","nsec"]}"#;

fn vector3() -> String {
    r#"{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"}},"required":["x","y","z"]}"#.into()
}

fn quaternion() -> String {
    r#"{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"},"w":{"type":"number"}},"required":["x","y","z","w"]}"#.into()
}

fn numbers() -> &'static str {
    r#"{"type":"array","items":{"type":["number","null"]}}"#
}

/// The topics, their schema names and JSON schemas, in channel order.
pub(super) fn schemas(columns: Columns) -> Vec<(&'static str, &'static str, String)> {
    let (v3, q) = (vector3(), quaternion());
    let stats = r#"{"type":"object","properties":{"count":{"type":"integer"},"p50_ns":{"type":"integer"},"p99_ns":{"type":"integer"},"p999_ns":{"type":"integer"},"max_ns":{"type":"integer"}},"required":["count","p50_ns","p99_ns","p999_ns","max_ns"]}"#;
    let pose = format!(
        r#"{{"type":"object","properties":{{"position":{v3},"orientation":{q}}},"required":["position","orientation"]}}"#
    );
    let twist = format!(
        r#"{{"type":"object","properties":{{"angular":{v3},"linear":{v3}}},"required":["angular","linear"]}}"#
    );
    let n = numbers();
    let mut all = vec![
        (
            JOINT_STATES,
            "sensor_msgs/msg/JointState",
            format!(
                r#"{{"type":"object","properties":{{"header":{{"type":"object","properties":{{"stamp":{TIME},"frame_id":{{"type":"string"}}}},"required":["stamp","frame_id"]}},"name":{{"type":"array","items":{{"type":"string"}}}},"position":{n},"velocity":{n},"effort":{n}}},"required":["header","name","position","velocity","effort"]}}"#
            ),
        ),
        (
            COMMAND,
            "rac.TorqueCommand",
            format!(
                r#"{{"type":"object","properties":{{"timestamp":{TIME},"t":{{"type":"number"}},"state_sequence":{{"type":"integer","minimum":0}},"tau":{n},"saturated":{{"type":"integer","minimum":0}},"saturated_joints":{{"type":"array","items":{{"type":"string"}}}}}},"required":["timestamp","t","state_sequence","tau","saturated","saturated_joints"]}}"#
            ),
        ),
        (
            CONTACT,
            "rac.Contact",
            format!(
                r#"{{"type":"object","properties":{{"timestamp":{TIME},"contact":{{"type":"boolean"}},"force_n":{{"type":"number","minimum":0}}}},"required":["timestamp","contact","force_n"]}}"#
            ),
        ),
    ];
    if columns == Columns::Joints {
        // A plant's recording: its events too (contact beginning and ending).
        all.push(events());
        return all;
    }
    all.extend([
        (TF, "foxglove.FrameTransforms", frame_transforms(&v3, &q)),
        (TIP_DESIRED, "foxglove.PoseInFrame", pose_in_frame(&pose)),
        (TIP_ACTUAL, "foxglove.PoseInFrame", pose_in_frame(&pose)),
        (
            TIP_TWIST,
            "rac.TipTwist",
            format!(
                r#"{{"type":"object","properties":{{"timestamp":{TIME},"frame_id":{{"type":"string"}},"desired":{twist},"actual":{twist}}},"required":["timestamp","frame_id","desired","actual"]}}"#
            ),
        ),
        (
            TRACKING,
            "rac.TrackingError",
            format!(
                r#"{{"type":"object","properties":{{"timestamp":{TIME},"position":{v3},"orientation":{v3},"angular_velocity":{v3},"linear_velocity":{v3},"position_norm":{{"type":"number"}},"orientation_angle":{{"type":"number"}}}},"required":["timestamp","position","orientation","angular_velocity","linear_velocity","position_norm","orientation_angle"]}}"#
            ),
        ),
        (
            TIMING,
            "rac.TickTiming",
            format!(
                r#"{{"type":"object","properties":{{"timestamp":{TIME},"wake_lateness_ns":{{"type":"integer"}},"compute_ns":{{"type":"integer"}},"state_age_ns":{{"type":"integer"}},"state_to_torque_ns":{{"type":"integer"}}}},"required":["timestamp","wake_lateness_ns","compute_ns","state_age_ns","state_to_torque_ns"]}}"#
            ),
        ),
        events(),
        (
            TELEMETRY,
            "rac.Telemetry",
            format!(
                r#"{{"type":"object","properties":{{"timestamp":{TIME},"sequence":{{"type":"integer"}},"ticks":{{"type":"integer"}},"overruns":{{"type":"integer"}},"late_states":{{"type":"integer"}},"reused_states":{{"type":"integer"}},"skipped_states":{{"type":"integer"}},"host_stalls":{{"type":"integer"}},"fault_count":{{"type":"integer"}},"fault_code":{{"type":"integer"}},"position_error_m":{{"type":["number","null"]}},"orientation_error_rad":{{"type":["number","null"]}},"contact_ticks":{{"type":"integer","minimum":0}},"contact_force_n":{{"type":["number","null"]}},"max_contact_force_n":{{"type":["number","null"]}},"wake_lateness":{stats},"compute_time":{stats},"state_age":{stats},"state_to_torque":{stats}}},"required":["timestamp","sequence","ticks","overruns","fault_count","contact_ticks","contact_force_n","max_contact_force_n","wake_lateness","compute_time","state_age","state_to_torque"]}}"#
            ),
        ),
        (
            ROBOT_DESCRIPTION,
            "std_msgs/msg/String",
            r#"{"type":"object","properties":{"data":{"type":"string"}},"required":["data"]}"#.into(),
        ),
        (TF_STATIC, "foxglove.FrameTransforms", frame_transforms(&v3, &q)),
    ]);
    all.extend(crate::goals::schemas());
    all
}

/// [`EVENTS`]: a controller's and a plant's.
fn events() -> (&'static str, &'static str, String) {
    (
        EVENTS,
        "foxglove.Log",
        format!(
            r#"{{"type":"object","properties":{{"timestamp":{TIME},"level":{{"type":"integer","enum":[0,1,2,3,4,5]}},"message":{{"type":"string"}},"name":{{"type":"string"}},"file":{{"type":"string"}},"line":{{"type":"integer","minimum":0}}}},"required":["timestamp","level","message","name","file","line"]}}"#
        ),
    )
}

fn frame_transforms(v3: &str, q: &str) -> String {
    format!(
        r#"{{"type":"object","properties":{{"transforms":{{"type":"array","items":{{"type":"object","properties":{{"timestamp":{TIME},"parent_frame_id":{{"type":"string"}},"child_frame_id":{{"type":"string"}},"translation":{v3},"rotation":{q}}},"required":["timestamp","parent_frame_id","child_frame_id","translation","rotation"]}}}}}},"required":["transforms"]}}"#
    )
}

fn pose_in_frame(pose: &str) -> String {
    format!(
        r#"{{"type":"object","properties":{{"timestamp":{TIME},"frame_id":{{"type":"string"}},"pose":{pose}}},"required":["timestamp","frame_id","pose"]}}"#
    )
}
