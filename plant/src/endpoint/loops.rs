//! The plant's loops (the module docs of [`super`] describe each): real time and
//! lockstep for a stepped driver, robot-clocked for a hardware bridge.

use super::{Endpoint, LOCKSTEP_RESEND, MAX_CATCH_UP_STEPS, PlantStop};
use crate::driver::{Driver, DriverFault};
use crate::supervisor::Phase;
use core::sync::atomic::{AtomicBool, Ordering};
use core::time::Duration;
use protocol::ipc::PortError;
use protocol::plant_to_controller::FaultFlags;
use rt::clock::sleep_until_ns_or_stop;
use rt::monotonic_ns;

impl<const N: usize, D: Driver<N>> Endpoint<'_, N, D> {
    /// The real-time loop of a stepped driver.
    pub(super) fn real_time(
        &mut self,
        physics_rate_hz: f64,
        stop: &AtomicBool,
    ) -> Result<PlantStop, PortError> {
        let h = 1.0 / physics_rate_hz;
        let h_ns = (libm::round(h * 1e9) as u64).max(1);
        let sensor_ns = (libm::round(1e9 / self.config.sensor_rate_hz) as u64).max(1);
        let end_ns = self.config.duration.map(|d| libm::round(d * 1e9) as u64);
        // Loop time: iterations × h. It is the plant time as long as every step succeeds,
        // and keeps the sensor schedule going (with the frozen state) when one fails.
        let mut loop_ns = 0u64;
        let mut next_sensor_ns = 0u64;
        let mut deadline = monotonic_ns();
        loop {
            if stop.load(Ordering::Relaxed) {
                return Ok(PlantStop::Signal);
            }
            if !sleep_until_ns_or_stop(deadline, stop) {
                return Ok(PlantStop::Signal);
            }
            let late = monotonic_ns().saturating_sub(deadline);
            self.lateness.saturating_record(late);
            // The arm does not stop while this process is late: the iterations of the
            // deadlines passed are run now, stepping under the torque held over them (zero-
            // order hold) and publishing the samples due (each on its sensor instant), but
            // neither reading commands nor ticking the watchdog; plant time keeps wall time.
            let missed = late / h_ns;
            deadline += (missed + 1) * h_ns;
            self.report.overruns += missed;
            let catch_up = missed.min(MAX_CATCH_UP_STEPS);
            self.report.skipped_steps += missed - catch_up;
            for i in 0..=catch_up {
                if loop_ns >= next_sensor_ns {
                    let reading = self.driver.read();
                    self.publish(&reading, reading.time_ns as f64 * 1e-9)?;
                    next_sensor_ns += sensor_ns;
                    if self.session_ended() {
                        return Ok(PlantStop::SessionEnded);
                    }
                }
                if end_ns.is_some_and(|end| loop_ns >= end) {
                    return Ok(PlantStop::Duration);
                }
                if i == catch_up {
                    self.ports.drain_command_events()?;
                    if let Some(command) = self.receive()? {
                        self.on_command(&command);
                    }
                    self.on_iteration();
                }
                self.step(h);
                loop_ns += h_ns;
            }
        }
    }

    /// The lockstep loop of a stepped driver; it spins up to `spin` for each answer before
    /// blocking.
    pub(super) fn lockstep(
        &mut self,
        timeout: Duration,
        spin: Duration,
        stop: &AtomicBool,
    ) -> Result<PlantStop, PortError> {
        let period = self.config.control_period;
        let last_tick = self.config.duration.map(|d| libm::round(d / period) as u64);
        let timeout_ns = timeout.as_nanos() as u64;
        let resend_ns = LOCKSTEP_RESEND.as_nanos() as u64;
        let mut k = 0u64;
        let reading = self.driver.read();
        self.publish(&reading, 0.0)?;
        let mut published_at = monotonic_ns();
        let mut sent_at = published_at;
        loop {
            if stop.load(Ordering::Relaxed) {
                return Ok(PlantStop::Signal);
            }
            if let Some(command) = self.receive()? {
                let before = (self.supervisor.status(), self.supervisor.faults());
                let outcome = self.on_command(&command);
                if outcome.fresh && command.0.state_sequence == self.sequence {
                    self.step(period);
                    k += 1;
                    if last_tick.is_some_and(|last| k > last) {
                        return Ok(PlantStop::Duration);
                    }
                    let reading = self.driver.read();
                    self.publish(&reading, k as f64 * period)?;
                    published_at = monotonic_ns();
                    sent_at = published_at;
                } else if before != (self.supervisor.status(), self.supervisor.faults()) {
                    self.resend()?;
                    sent_at = monotonic_ns();
                }
                continue;
            }
            if self.session_ended() {
                return Ok(PlantStop::SessionEnded);
            }
            let now = monotonic_ns();
            if self.supervisor.phase() != Phase::Safe && now - published_at >= timeout_ns {
                let outcome = self.supervisor.fault(FaultFlags::COMMAND_TIMEOUT);
                self.after(outcome, None);
                self.resend()?;
                sent_at = now;
            } else if now - sent_at >= resend_ns {
                self.resend()?;
                sent_at = now;
            }
            let mut wake = sent_at + resend_ns;
            if self.supervisor.phase() != Phase::Safe {
                wake = wake.min(published_at + timeout_ns);
            }
            self.ports
                .wait_command_event(Duration::from_nanos(wake.saturating_sub(now).max(1)), spin)?;
        }
    }

    fn resend(&mut self) -> Result<(), PortError> {
        self.report.resends += 1;
        self.send()
    }

    /// The loop of a robot-clocked driver (hardware bridge).
    pub(super) fn robot_clocked(
        &mut self,
        sensor_rate_hz: f64,
        stop: &AtomicBool,
    ) -> Result<PlantStop, PortError> {
        let period_ns = (libm::round(1e9 / sensor_rate_hz) as u64).max(1);
        let sample_timeout = Duration::from_nanos(period_ns * 10);
        let start_ns = monotonic_ns();
        let end_ns = self.config.duration.map(|d| libm::round(d * 1e9) as u64);
        loop {
            if stop.load(Ordering::Relaxed) {
                return Ok(PlantStop::Signal);
            }
            let fault = match self.driver.wait_sample(sample_timeout) {
                Ok(true) => None,
                Ok(false) => Some(DriverFault::NoSample),
                Err(fault) => Some(fault),
            };
            if let Some(fault) = fault {
                // The controller hears of it at once: the last good reading again, as a
                // new state flagged with the fault (the driver is in its safe mode).
                self.driver_fault(fault);
                let reading = self.driver.read();
                self.publish(&reading, reading.time_ns as f64 * 1e-9)?;
                continue;
            }
            let reading = self.driver.read();
            self.publish(&reading, reading.time_ns as f64 * 1e-9)?;
            if self.session_ended() {
                return Ok(PlantStop::SessionEnded);
            }
            if end_ns.is_some_and(|end| monotonic_ns() - start_ns >= end) {
                return Ok(PlantStop::Duration);
            }
            // Give the controller half a period to answer this state.
            let answer_by = monotonic_ns() + period_ns / 2;
            loop {
                if let Some(command) = self.receive()? {
                    let outcome = self.on_command(&command);
                    if command.0.state_sequence == self.sequence || !outcome.fresh {
                        break;
                    }
                }
                let now = monotonic_ns();
                if now >= answer_by {
                    break;
                }
                self.ports
                    .wait_command_event(Duration::from_nanos(answer_by - now), Duration::ZERO)?;
            }
            self.on_iteration();
        }
    }
}
