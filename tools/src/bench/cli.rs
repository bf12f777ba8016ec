//! `rac-bench`'s command line: one subcommand per benchmark, each printing its report (a
//! table, or one JSON object with `--json`).

use super::{self as bench, BenchError, Machine, RtSettings};
use clap::{Args, Parser, Subcommand};
use serde::Serialize;
use std::path::PathBuf;

#[derive(Parser)]
#[command(
    version,
    about = "Benchmarks of rac-controller and rac-plant as processes: IPC round trip, wake-up lateness, state freshness, lockstep throughput; and of the robot model in this process",
    after_help = "Each run uses its own iceoryx2 prefix rac/bench/<pid>/<n>; child logs go to --out. \
Run as root for SCHED_FIFO, mlockall and /dev/cpu_dma_latency (a setting that cannot be \
applied is reported, not fatal)."
)]
/// `rac-bench`'s flags and subcommand.
pub struct BenchCli {
    /// Print one JSON object instead of the tables.
    #[arg(long, global = true)]
    json: bool,
    #[command(subcommand)]
    command: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// State → torque → state round trip: this process plays the plant (lockstep ping-pong)
    /// against the real `rac-controller --timing lockstep`. Same core and cross-core by default.
    Roundtrip(RoundtripArgs),
    /// Wake-up lateness of the daemon (controller-clocked, with `rac-plant`) at 200 Hz and
    /// 1 kHz, each next to a bare absolute-deadline loop with the same settings, measured one
    /// after the other.
    Wakeup(WakeupArgs),
    /// Whether each tick steps on the newest state: late, reused and skipped states and
    /// state → torque latency of `rac-controller` controller-clocked and plant-clocked, with
    /// `rac-plant` in real time.
    Freshness(FreshnessArgs),
    /// Lockstep throughput (simulated s per wall s) of `rac-plant --lockstep` and
    /// `rac-controller --timing lockstep`, same core and cross-core, beside the in-process loop.
    Throughput(ThroughputArgs),
    /// ns per call of the robot model on the scenario's chain: FK, J, J̇·q̇, H, C·q̇ + G, RNEA,
    /// ABA and one tick's model terms, at fixed-seed random states (no child processes).
    /// `tools/reference/pinocchio/run.sh` runs it beside pinocchio's C++.
    Model(ModelArgs),
    /// Streamed setpoints (`rac teleop --circle`, real time, with sender jitter) against an
    /// idle `rac-controller` and `rac-plant`: setpoint → first tick that uses it, and the
    /// reference's and the tip's tracking lag, from the controller's recording.
    Stream(StreamArgs),
    /// Seeded random reachable goals one after the other from an idle hold, with the goal
    /// client: Baxter on `rac-plant`, then the FR3 on franky-sim (if installed): reached or not within 1 mm and
    /// 0.01 rad, the reference's peaks against its limits, the step at a preemption, the
    /// latency from a goal sent to the first tick using it.
    Goals(GoalsArgs),
}

#[derive(Args)]
struct StreamArgs {
    /// Scenario file: one that starts idle and accepts goals.
    #[arg(long, default_value = "configs/scenarios/paper_idle.toml")]
    scenario: PathBuf,
    /// Seconds streamed (the first is not measured).
    #[arg(long, default_value_t = 10.0)]
    seconds: f64,
    /// Setpoint rate [Hz].
    #[arg(long, default_value_t = 200.0, value_parser = bench::parse_rate)]
    rate: f64,
    /// Largest random delay of a send [s].
    #[arg(long, default_value_t = 0.001)]
    jitter: f64,
    /// The circle's radius [m].
    #[arg(long, default_value_t = 0.05)]
    radius: f64,
    /// The circle's period [s].
    #[arg(long, default_value_t = 2.0)]
    period: f64,
    /// The stream's limits, `rac teleop`'s --max-vel, --max-acc and --max-jerk.
    #[arg(long, num_args = 3, value_names = ["VEL", "ACC", "JERK"], default_values = ["0.3", "2", "20"])]
    limits: Vec<String>,
    /// Stall tolerance [ms] (as the other benchmarks').
    #[arg(long, default_value_t = 250.0)]
    stall_tolerance_ms: f64,
    /// Directory for the children's logs and the recording.
    #[arg(long, default_value = "out/bench")]
    out: PathBuf,
}

/// Options every subcommand has.
#[derive(Args, Clone)]
struct Common {
    /// Scenario file.
    #[arg(long, default_value = "configs/scenarios/paper.toml")]
    scenario: PathBuf,
    /// Hold /dev/cpu_dma_latency at 0 during the measurement (system-wide; idle CPUs poll).
    #[arg(long)]
    cpu_latency_zero: bool,
    /// Stall tolerance [ms]: raise the controller's --max-state-age-periods (and the plant's
    /// --command-timeout-periods) to this, so a host stall is measured rather than ending the
    /// run with a fault; 0 keeps their defaults.
    #[arg(long, default_value_t = 250.0)]
    stall_tolerance_ms: f64,
    /// Directory for the children's logs (and scenario copies).
    #[arg(long, default_value = "out/bench")]
    out: PathBuf,
}

#[derive(Args)]
struct RoundtripArgs {
    /// Measured round trips per placement.
    #[arg(long, default_value_t = 20_000)]
    iterations: u64,
    /// Round trips before measuring (not recorded).
    #[arg(long, default_value_t = 1_000)]
    warmup: u64,
    /// Only the same-core placement (both threads on the last CPU).
    #[arg(long, conflicts_with = "cores")]
    same_core: bool,
    /// Pin this process's thread to CPU A and the controller's control thread to CPU B.
    #[arg(long, value_name = "A,B", value_parser = bench::parse_cores)]
    cores: Option<(usize, usize)>,
    /// SCHED_FIFO priority of both threads; 0 = SCHED_OTHER.
    #[arg(long, value_name = "PRIO", default_value_t = 80, value_parser = clap::value_parser!(u8).range(0..=99))]
    fifo: u8,
    /// Do not mlockall.
    #[arg(long)]
    no_lock_memory: bool,
    #[command(flatten)]
    common: Common,
}

#[derive(Args)]
struct WakeupArgs {
    /// Seconds per measurement (four of them with the default rates).
    #[arg(long, default_value_t = 60.0)]
    seconds: f64,
    /// Loop rates [Hz]; a rate other than the scenario's runs a copy of it with that rate.
    #[arg(long, value_name = "HZ,HZ", value_delimiter = ',', default_value = "200,1000", value_parser = bench::parse_rate)]
    rates: Vec<f64>,
    /// CPU of the bare loop and of the controller's control thread (default: the last one).
    #[arg(long)]
    core: Option<usize>,
    /// CPU of the plant's loop (default: --core, as `rac demo` runs them).
    #[arg(long)]
    plant_core: Option<usize>,
    /// SCHED_FIFO priority of the bare loop and the controller (the plant gets 10 less);
    /// 0 = SCHED_OTHER.
    #[arg(long, value_name = "PRIO", default_value_t = 80, value_parser = clap::value_parser!(u8).range(0..=99))]
    fifo: u8,
    /// Do not mlockall.
    #[arg(long)]
    no_lock_memory: bool,
    /// Also measure the bare loop while `rac-plant` runs on --plant-core (no controller):
    /// the floor with the plant's load beside it.
    #[arg(long)]
    bare_beside_plant: bool,
    #[command(flatten)]
    common: Common,
}

#[derive(Args)]
struct FreshnessArgs {
    /// Control ticks per run.
    #[arg(long, default_value_t = 4000)]
    ticks: u64,
    /// Runs per timing mode (alternating; the medians are reported).
    #[arg(long, default_value_t = 3)]
    runs: u32,
    /// CPU of the controller's control thread (default: the last one).
    #[arg(long)]
    core: Option<usize>,
    /// CPU of the plant's loop (default: --core, as `rac demo` runs them).
    #[arg(long)]
    plant_core: Option<usize>,
    /// A third mode: controller-clocked with this `--spin-us`, the plant on another CPU
    /// than the controller; 0: no such run.
    #[arg(long, default_value_t = 200)]
    spin_us: u32,
    /// SCHED_FIFO priority of the controller (the plant gets 10 less); 0 = SCHED_OTHER.
    #[arg(long, value_name = "PRIO", default_value_t = 80, value_parser = clap::value_parser!(u8).range(0..=99))]
    fifo: u8,
    /// Do not mlockall.
    #[arg(long)]
    no_lock_memory: bool,
    #[command(flatten)]
    common: Common,
}

#[derive(Args)]
struct ThroughputArgs {
    /// Simulated seconds of the short runs (the long ones are twice as long); runs of 20 s
    /// last well under a second of wall time and scatter by 2× on a shared host.
    #[arg(long, default_value_t = 100.0)]
    duration: f64,
    /// Runs of each length per placement (the median is reported).
    #[arg(long, default_value_t = 3)]
    runs: u32,
    /// Only the same-core placement.
    #[arg(long, conflicts_with = "cores")]
    same_core: bool,
    /// Pin the plant to CPU A and the controller's control thread to CPU B.
    #[arg(long, value_name = "A,B", value_parser = bench::parse_cores)]
    cores: Option<(usize, usize)>,
    /// Also run each cross-core placement with both sides spinning this long [µs] for the
    /// other's answer before blocking (`--spin-us` of both binaries); 0: no such run.
    #[arg(long, default_value_t = 200)]
    spin_us: u32,
    /// SCHED_FIFO priority of both processes; 0 = SCHED_OTHER (default: a batch run at 100 %
    /// CPU under SCHED_FIFO would hit RT throttling).
    #[arg(long, value_name = "PRIO", default_value_t = 0, value_parser = clap::value_parser!(u8).range(0..=99))]
    fifo: u8,
    #[command(flatten)]
    common: Common,
}

#[derive(Args)]
struct ModelArgs {
    /// Scenario file: its robot's chain is measured.
    #[arg(long, default_value = "configs/scenarios/paper.toml")]
    scenario: PathBuf,
    /// Joint states drawn (within the joint limits) and cycled through by every quantity.
    #[arg(long, default_value_t = 64, value_parser = clap::value_parser!(u32).range(1..))]
    states: u32,
    /// Calls timed together as one sample.
    #[arg(long, default_value_t = 1000, value_parser = clap::value_parser!(u32).range(1..))]
    batch: u32,
    /// Samples per quantity (their per-call averages give the median and 90th percentile).
    #[arg(long, default_value_t = 200, value_parser = clap::value_parser!(u32).range(1..))]
    samples: u32,
    /// Seed of the states' xorshift64 generator (not 0).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..))]
    seed: u64,
    /// Pin the measuring thread to this CPU.
    #[arg(long)]
    core: Option<usize>,
}

#[derive(Args)]
struct GoalsArgs {
    /// Idle scenario (the controller holds and waits for goals).
    #[arg(long, default_value = "configs/scenarios/paper_idle.toml")]
    scenario: PathBuf,
    /// Goals sent.
    #[arg(long, default_value_t = 20, value_parser = clap::value_parser!(u32).range(1..))]
    goals: u32,
    /// Seed of the goals' draws.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Every this-many-th goal is sent mid-motion of the one before; 0: none.
    #[arg(long, default_value_t = 5)]
    preempt_every: u32,
    /// Half-width of the joint-space draw about the last goal [rad].
    #[arg(long, default_value_t = 0.25)]
    spread: f64,
    /// Stall tolerance [ms] of both processes (as the other benchmarks); 0: their defaults.
    #[arg(long, default_value_t = 250.0)]
    stall_tolerance_ms: f64,
    /// Directory for the children's logs, the scenario copies and the recordings.
    #[arg(long, default_value = "out/bench")]
    out: PathBuf,
    /// Only Baxter on the simulator, not the FR3 on franky-sim.
    #[arg(long)]
    no_fr3: bool,
    /// SCHED_FIFO priority of the controller's loop (the simulator ten below); 0 =
    /// SCHED_OTHER.
    #[arg(long, value_name = "PRIO", default_value_t = 80, value_parser = clap::value_parser!(u8).range(0..=99))]
    fifo: u8,
    /// Do not mlockall.
    #[arg(long)]
    no_lock_memory: bool,
    /// The controller holds /dev/cpu_dma_latency at 0 (system-wide; idle CPUs poll, so the
    /// loop wakes sooner).
    #[arg(long)]
    cpu_latency_zero: bool,
}

fn rt(fifo: u8, lock_memory: bool, c: &Common) -> RtSettings {
    RtSettings {
        fifo: (fifo > 0).then_some(fifo),
        lock_memory,
        cpu_latency_zero: c.cpu_latency_zero,
    }
}

fn print<R: Serialize>(json: bool, report: &R, human: impl Fn(&R) -> String) {
    if json {
        println!(
            "{}",
            serde_json::to_string(report).expect("reports serialise")
        );
    } else {
        print!("{}", human(report));
    }
}

/// Runs the benchmark the command line names and prints its report.
///
/// # Errors
/// [`BenchError`] if it cannot be set up, is interrupted or a run fails.
pub fn run(cli: &BenchCli) -> Result<(), BenchError> {
    let stop = rt::signal::stop_flag_or_exit(rt::ExitStatus::Runtime)
        .map_err(|e| bench::BenchError::Setup(format!("SIGINT/SIGTERM: {e}")))?;
    let machine = Machine::probe();
    match &cli.command {
        Cmd::Roundtrip(a) => {
            let (config, scenario) = bench::roundtrip_config(
                &machine,
                &a.common.scenario,
                a.iterations,
                a.warmup,
                a.same_core,
                a.cores,
                rt(a.fifo, !a.no_lock_memory, &a.common),
                a.common.stall_tolerance_ms,
                &a.common.out,
            )?;
            let report = bench::roundtrip(machine, config, &scenario, &stop)?;
            print(cli.json, &report, bench::RoundtripReport::human);
        }
        Cmd::Wakeup(a) => {
            let (config, scenario) = bench::wakeup_config(
                &machine,
                &a.common.scenario,
                a.seconds,
                a.rates.clone(),
                a.core,
                a.plant_core,
                rt(a.fifo, !a.no_lock_memory, &a.common),
                a.common.stall_tolerance_ms,
                a.bare_beside_plant,
                &a.common.out,
            )?;
            let report = bench::wakeup(machine, config, &scenario, &stop)?;
            print(cli.json, &report, bench::WakeupReport::human);
        }
        Cmd::Freshness(a) => {
            let (config, scenario) = bench::freshness_config(
                &machine,
                &a.common.scenario,
                a.ticks,
                a.runs,
                a.core,
                a.plant_core,
                a.spin_us,
                rt(a.fifo, !a.no_lock_memory, &a.common),
                a.common.stall_tolerance_ms,
                &a.common.out,
            )?;
            let report = bench::freshness(machine, config, &scenario, &stop)?;
            print(cli.json, &report, bench::FreshnessReport::human);
        }
        Cmd::Throughput(a) => {
            let (config, scenario) = bench::throughput_config(
                &machine,
                &a.common.scenario,
                a.duration,
                a.runs,
                a.same_core,
                a.cores,
                a.spin_us,
                rt(a.fifo, false, &a.common),
                a.common.stall_tolerance_ms,
                &a.common.out,
            )?;
            let report = bench::throughput(machine, config, &scenario, &stop)?;
            print(cli.json, &report, bench::ThroughputReport::human);
        }
        Cmd::Model(a) => {
            let config = bench::ModelConfig {
                scenario: a.scenario.clone(),
                states: a.states,
                batch: a.batch,
                samples: a.samples,
                seed: a.seed,
                core: a.core,
            };
            let report = bench::model_timing(machine, config)?;
            print(cli.json, &report, bench::ModelReport::human);
        }
        Cmd::Stream(a) => {
            let limits = [
                a.limits[0].clone(),
                a.limits[1].clone(),
                a.limits[2].clone(),
            ];
            let (config, scenario) = bench::stream_config(
                &a.scenario,
                a.seconds,
                a.rate,
                a.jitter,
                [a.radius, a.period],
                limits,
                a.stall_tolerance_ms,
                &a.out,
            )?;
            let report = bench::stream(machine, config, &scenario, &stop)?;
            print(cli.json, &report, bench::StreamReport::human);
        }
        Cmd::Goals(a) => {
            let (config, scenario) = bench::goals_config(
                &a.scenario,
                a.goals,
                a.seed,
                a.preempt_every,
                a.spread,
                a.stall_tolerance_ms,
                &a.out,
                !a.no_fr3,
                RtSettings {
                    fifo: (a.fifo > 0).then_some(a.fifo),
                    lock_memory: !a.no_lock_memory,
                    cpu_latency_zero: a.cpu_latency_zero,
                },
            )?;
            let report = bench::goals(machine, config, &scenario, &stop)?;
            print(cli.json, &report, bench::GoalsReport::human);
        }
    }
    Ok(())
}
