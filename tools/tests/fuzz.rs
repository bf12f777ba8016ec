//! Fuzzing the scenario loader (every section, as all processes read it), the states
//! JSON of `rac model`, and the recordings as `rac report --from` and `rac replay` read
//! them: mutated files never panic or hang, a scenario every section accepts runs
//! in-process without a non-finite torque, a recording read allocates a bound set by its
//! size and its rows are finite (`test_support::fuzz`; corpus in `tools/fuzz/`, seeds also
//! the shipped scenarios and recordings the real binaries make).
#![allow(
    clippy::unwrap_used,
    reason = "test code: an unwrap is its assertion (clippy.toml's allow-unwrap-in-tests covers #[test] functions, not their helpers)"
)]

use scenario::Scenario;
use std::path::{Path, PathBuf};
use std::time::Duration;
use test_support::alloc::peak;
use test_support::{Proc, bin, fuzz, prefix, repo, scratch};
use tools::closed_loop::{run, summarize};
use tools::cmd::model::{evaluate, parse_states};
use tools::cmd::report::{read_recording, recorded_limits};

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

#[global_allocator]
static GLOBAL: test_support::alloc::Peak = test_support::alloc::Peak;

/// Small recordings of the Panda scenario by the real binaries, lockstep: the
/// controller's (every topic, the URDF and scenario attached) and the plant's.
fn recorded_seeds() -> Vec<Vec<u8>> {
    let test = "fuzz_recording_seeds";
    let (p, dir) = (prefix(test), scratch(test));
    let scenario = repo("configs/scenarios/panda.toml");
    let scenario = scenario.to_str().unwrap();
    let (ctl, plant) = (dir.join("controller.mcap"), dir.join("plant.mcap"));
    let duration = "0.04";
    let mut pl = Proc::start(
        &bin("rac-plant"),
        &[
            "--scenario",
            scenario,
            "--prefix",
            &p,
            "--lockstep",
            "--duration",
            duration,
        ]
        .into_iter()
        .chain(["--record", plant.to_str().unwrap()])
        .collect::<Vec<_>>(),
        &dir,
        &[],
    );
    let mut c = Proc::start(
        &bin("rac-controller"),
        &[
            "--scenario",
            scenario,
            "--prefix",
            &p,
            "--timing",
            "lockstep",
            "--duration",
            duration,
        ]
        .into_iter()
        .chain(["--record", ctl.to_str().unwrap()])
        .collect::<Vec<_>>(),
        &dir,
        &[],
    );
    assert!(c.wait(Duration::from_secs(60)).success(), "{}", c.log());
    assert!(pl.wait(Duration::from_secs(30)).success(), "{}", pl.log());
    let seeds = vec![std::fs::read(&ctl).unwrap(), std::fs::read(&plant).unwrap()];
    let _ = std::fs::remove_dir_all(&dir);
    seeds
}

/// `bytes` with every CRC recomputed where its structure still frames them (each chunk's,
/// the data section's, the summary's), so that a mutation inside a message gets past the
/// CRCs to the checks of what the message holds. Nothing is trusted: a record that does
/// not fit ends the walk.
fn resealed(bytes: &[u8]) -> Vec<u8> {
    let mut b = bytes.to_vec();
    let mut at = 8;
    let mut summary = None;
    while let Some(head) = b.get(at..at + 9) {
        let op = head[0];
        let len = u64::from_le_bytes([
            head[1], head[2], head[3], head[4], head[5], head[6], head[7], head[8],
        ]);
        let Some(end) = usize::try_from(len)
            .ok()
            .and_then(|l| (at + 9).checked_add(l))
            .filter(|&e| e <= b.len())
        else {
            break;
        };
        let body = at + 9;
        match op {
            0x06 if body + 32 <= end => {
                let compression =
                    u32::from_le_bytes(b[body + 28..body + 32].try_into().unwrap()) as usize;
                let records = (body + 40).checked_add(compression).filter(|&r| r <= end);
                if let Some(records) = records {
                    let crc = crc32fast::hash(&b[records..end]);
                    b[body + 24..body + 28].copy_from_slice(&crc.to_le_bytes());
                }
            }
            0x0f if body + 4 <= end => {
                let crc = crc32fast::hash(&b[..at]);
                b[body..body + 4].copy_from_slice(&crc.to_le_bytes());
                summary = Some(end);
            }
            0x02 if body + 20 <= end => {
                if let Some(start) = summary.filter(|&s| s <= body + 16) {
                    let crc = crc32fast::hash(&b[start..body + 16]);
                    b[body + 16..body + 20].copy_from_slice(&crc.to_le_bytes());
                }
            }
            _ => {}
        }
        at = end;
    }
    b
}

/// What `rac report --from` and `rac replay` (`--allow-truncated`) do with a recording
/// up to their output, on `file`: whether it was read. Its rows are finite (the writers
/// record finite values only), and a file read whole reads the same up to a damage.
fn both_verbs(file: &Path, scenario: &Path) -> bool {
    let Ok((header, rows, truncated)) = read_recording(file, true) else {
        assert!(record::read(file).is_err());
        return false;
    };
    if truncated.is_none() {
        let (h, whole) = record::read(file).expect("read to its end without a damage");
        assert_eq!((&h, &whole), (&header, &rows));
    }
    let n = header.joints.len();
    for (k, r) in rows.iter().enumerate() {
        let values = [r.t]
            .iter()
            .chain(&r.desired)
            .chain(&r.actual)
            .chain(&r.pose_error)
            .chain(&r.velocity_error)
            .chain(&r.desired_twist)
            .chain(&r.actual_twist)
            .chain(&r.q[..n])
            .chain(&r.qd[..n])
            .chain(&r.tau[..n])
            .all(|v| v.is_finite());
        assert!(values, "row {k} has a non-finite value: {r:?}");
    }
    if let Ok(limits) = recorded_limits(file, &header) {
        let end = rows.last().map_or(0.0, |r| r.t);
        let s = summarize(&rows, n, limits.as_deref(), (0.0, end));
        assert_eq!(
            s.ticks,
            rows.len() as u64,
            "every row read is a tick summarized"
        );
    }
    let _ = tools::replay::replay(file, Some(scenario), true);
    true
}

/// Both verbs on mutated recordings, each input as it is and resealed (its CRCs made
/// good again): never a panic or a hang; never more allocated at once than a small
/// multiple of the file's size (a stated length is never allocated: the reader bounds
/// it by what remains); every row read finite.
#[test]
fn recordings_survive_mutation_in_report_and_replay() {
    let seeds = recorded_seeds();
    let scenario = repo("configs/scenarios/panda.toml");
    let dir = scratch("fuzz_recordings");
    let file: PathBuf = dir.join("input.mcap");
    let report = fuzz::run(
        "recordings",
        &repo("tools/fuzz/recordings"),
        &seeds,
        |bytes| {
            let mut accepted = false;
            for input in [bytes.to_vec(), resealed(bytes)] {
                std::fs::write(&file, &input).unwrap();
                let (read, most) = peak(|| both_verbs(&file, &scenario));
                accepted |= read;
                let bound = 16 * input.len() + (16 << 20);
                assert!(
                    most <= bound,
                    "{most} bytes allocated at once for a file of {} bytes",
                    input.len()
                );
            }
            accepted
        },
    );
    let _ = std::fs::remove_dir_all(&dir);
    assert!(
        report.accepted > 0,
        "some mutated recordings still read: {report:?}"
    );
}
