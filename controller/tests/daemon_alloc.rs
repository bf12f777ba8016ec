//! The daemon's loop allocates nothing of its own: a counting allocator watches the
//! control thread through a lockstep run against the real `rac-plant` (needs the
//! workspace's binaries: `cargo test --workspace`). iceoryx2 0.10 itself allocates one
//! small reference count per sample it sends (`ChunkMutSharedState`, upstream issue
//! eclipse-iceoryx/iceoryx2#101), so the count must equal the samples sent, no more.
//! (Connection set-up allocates too; the daemon does it before the loop, `Ports::connect`.)

use controller::daemon::config::{DaemonArgs, DaemonConfig, Timing};
use controller::daemon::control_loop::{Loop, Stop};
use controller::daemon::ipc::Ports;
use controller::step::Controller;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::time::Duration;

struct Counting;

thread_local! {
    static COUNTING: Cell<bool> = const { Cell::new(false) };
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if COUNTING.with(Cell::get) {
            ALLOCATIONS.with(|a| a.set(a.get() + 1));
        }
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if COUNTING.with(Cell::get) {
            ALLOCATIONS.with(|a| a.set(a.get() + 1));
        }
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn sibling(name: &str) -> PathBuf {
    // target/<profile>/deps/<this test> → target/<profile>/<name>
    let exe = std::env::current_exe().unwrap();
    let path = exe.parent().unwrap().parent().unwrap().join(name);
    assert!(
        path.exists(),
        "{} missing: run `cargo test --workspace`",
        path.display()
    );
    path
}

#[test]
fn the_loop_allocates_only_what_iceoryx2_allocates_per_sample() {
    let scenario = Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/scenarios/paper.toml");
    let prefix = format!("rac/test/daemon_alloc/{}", std::process::id());
    let mut plant = std::process::Command::new(sibling("rac-plant"))
        .args([
            "--scenario",
            scenario.to_str().unwrap(),
            "--prefix",
            &prefix,
            "--lockstep",
            "--duration",
            "5",
        ])
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let args = DaemonArgs {
        scenario: scenario.clone(),
        prefix: Some(prefix.clone()),
        timing: Some(Timing::Lockstep),
        duration: Some(5.0),
        ..DaemonArgs::default()
    };
    let cfg = DaemonConfig::resolve(&args).unwrap();
    let loaded = controller::scenario::Scenario::load(&scenario).unwrap();
    let chain = loaded.chain::<7>().unwrap();
    let controller = Controller::new(chain.clone(), loaded.settings(&chain).unwrap());
    let ports = Ports::open(&prefix).unwrap();
    let description = ports
        .wait_description(Duration::from_secs(10))
        .unwrap()
        .expect("the plant's description");
    // As the daemon does: connect to the plant's ports before the loop starts.
    ports.connect().unwrap();
    let mut control = Loop::new(
        &cfg,
        &ports,
        controller,
        loaded.control_period(),
        description.instance_id,
    );

    COUNTING.with(|c| c.set(true));
    let stop = control.run(cfg.timing, &AtomicBool::new(false));
    COUNTING.with(|c| c.set(false));
    let allocations = ALLOCATIONS.with(Cell::get);
    let _ = plant.wait();

    assert!(matches!(stop, Stop::Duration), "{stop:?}");
    let (ticks, _, faults) = control.counters();
    assert_eq!((ticks, faults), (1001, 0), "5 s of lockstep at 200 Hz");
    assert_eq!(
        allocations,
        control.samples_sent(),
        "allocations in {ticks} ticks beyond one per sample sent (a plant silent for 50 ms \
         makes the loop clean up dead nodes, which allocates: did the machine stall?)"
    );
}
