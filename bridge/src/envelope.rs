//! The safety envelope: what the bridge lets through to the drive, whatever the controller sends.
//!
//! Pure: no I/O, no clock (the caller passes the monotonic time in nanoseconds), no allocation.
//! One [`SafetyEnvelope::step`] per bridge period turns the latest accepted command, the control
//! state and the measured angle into the torque set-point and the drive enable.
//!
//! Rules, in the order they are applied every period:
//! 1. **State**: the envelope starts [`EnvelopeState::Disabled`] and only an explicit
//!    [`ControlCommand::Enable`] arms it. E-stop ([`ControlCommand::EStop`]) latches
//!    [`EnvelopeState::EStop`]; only an explicit `Enable` leaves it (there is no separate reset
//!    message on the wire; `Enable` *is* the reset, so an operator must act). A drive fault
//!    latches [`EnvelopeState::DriveFault`]; `Enable` leaves it only once the drive reports no
//!    fault any more. Outside `Running` the torque is 0 and, except in the watchdog's zero-torque
//!    phase and after a safe-stop command, the drive is disabled.
//! 2. **Watchdog**: no accepted command for `watchdog_zero_ms` → zero torque (drive stays
//!    enabled; a fresh command resumes); none for `watchdog_disable_ms` → drive disabled,
//!    [`EnvelopeState::WatchdogDisabled`], left only by an explicit `Enable`. Both are measured
//!    from the arrival of the last accepted command (or from the `Enable` if none came since),
//!    and fire at the first step whose time is at or past the deadline: at most one bridge
//!    period late.
//! 3. **Command mode**: `Run` applies the torque; `SafeStop` holds zero torque with the drive
//!    enabled while the controller asks for it; `Disable` disables (and needs `Enable` again).
//! 4. **Torque limit** `|τ| ≤ max_torque`.
//! 5. **Angle soft limits**: within `soft_margin` of `angle_min`/`angle_max` (or beyond) only
//!    torque that drives the angle away from the limit passes; the rest is set to 0. No angle
//!    (sensor failure) → zero torque for that period.
//! 6. **Slew limit** `|τ_k − τ_{k−1}| ≤ max_slew · Δt`, with one exception: **zero torque is
//!    always applied at once** (every safety action goes to zero, and the safe state must never
//!    wait for a ramp). So every output satisfies `|τ| ≤ max_torque` and either the slew bound
//!    or `τ = 0` (property-tested).
//!
//! Every intervention is counted in [`InterventionCounters`].

use sbw_schemas::{ActuatorCommand, CommandMode, ControlCommand};
use serde::{Deserialize, Serialize};

use sbw_config::{at_least, finite, non_negative, positive, seconds};

use crate::error::ConfigError;

/// Longest bridge period [s]: a bench loop slower than 1 Hz is not steering anything, and the
/// bound keeps the period a valid `Duration` for the loop's timer.
pub const MAX_PERIOD_S: f64 = 1.0;

/// Parameters of the envelope. The defaults fit the Section 6 bench seen from the front wheels
/// (δ_f of a few tenths of a radian, torques of the Section 5/6 controller, 1 kHz bridge).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SafetyConfig {
    /// Bridge period Δt [s], at most [`MAX_PERIOD_S`]: the slew bound per step is
    /// `max_slew · Δt`. Default 1e-3.
    pub period_s: f64,
    /// Largest |τ_sm| passed to the drive [N·m]. Default 400.
    pub max_torque: f64,
    /// Largest torque rate [N·m/s]. Default 2e5 (200 N·m per 1 ms period).
    pub max_slew: f64,
    /// Lower angle soft limit δ_min [rad]. Default −0.6.
    pub angle_min: f64,
    /// Upper angle soft limit δ_max [rad]. Default 0.6.
    pub angle_max: f64,
    /// Width of the band inside each limit where only torque away from it passes [rad].
    /// Default 0.02.
    pub soft_margin: f64,
    /// Whether a positive torque increases the angle (the sign of k in Eq. 5). Default true.
    pub positive_torque_increases_angle: bool,
    /// No accepted command for this long → zero torque [ms] (N). Default 20.
    pub watchdog_zero_ms: u64,
    /// No accepted command for this long → drive disabled [ms] (M > N). Default 200.
    pub watchdog_disable_ms: u64,
    /// A command answering a sample older than this many samples is rejected as stale. Default 5.
    pub max_command_lag: u32,
}

impl Default for SafetyConfig {
    fn default() -> Self {
        Self {
            period_s: 1e-3,
            max_torque: 400.0,
            max_slew: 2e5,
            angle_min: -0.6,
            angle_max: 0.6,
            soft_margin: 0.02,
            positive_torque_increases_angle: true,
            watchdog_zero_ms: 20,
            watchdog_disable_ms: 200,
            max_command_lag: 5,
        }
    }
}

impl SafetyConfig {
    /// Rejects non-finite or non-positive values, a period over [`MAX_PERIOD_S`], an empty
    /// angle range and M ≤ N.
    pub fn validate(&self, field: &str) -> Result<(), ConfigError> {
        seconds(&format!("{field}.period_s"), self.period_s, MAX_PERIOD_S)?;
        positive(&format!("{field}.max_torque"), self.max_torque)?;
        positive(&format!("{field}.max_slew"), self.max_slew)?;
        finite(&format!("{field}.angle_min"), self.angle_min)?;
        finite(&format!("{field}.angle_max"), self.angle_max)?;
        non_negative(&format!("{field}.soft_margin"), self.soft_margin)?;
        if self.angle_min + 2.0 * self.soft_margin >= self.angle_max {
            return Err(ConfigError::invalid(
                &format!("{field}.angle_max"),
                self.angle_max,
                format!(
                    "must exceed angle_min + 2·soft_margin = {}",
                    self.angle_min + 2.0 * self.soft_margin
                ),
            ));
        }
        at_least(
            &format!("{field}.watchdog_zero_ms"),
            self.watchdog_zero_ms,
            1,
        )?;
        if self.watchdog_disable_ms <= self.watchdog_zero_ms {
            return Err(ConfigError::invalid(
                &format!("{field}.watchdog_disable_ms"),
                self.watchdog_disable_ms,
                format!("must exceed watchdog_zero_ms = {}", self.watchdog_zero_ms),
            ));
        }
        Ok(())
    }
}

/// Where the envelope is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum EnvelopeState {
    /// Not armed: drive disabled, waiting for an explicit `Enable` (the start state).
    #[default]
    Disabled,
    /// Armed and applying commands.
    Running,
    /// Armed, the controller asked for safe-stop: zero torque, drive enabled.
    SafeStop,
    /// Watchdog, first stage: zero torque, drive enabled; a fresh command resumes.
    WatchdogZero,
    /// Watchdog, second stage: drive disabled until `Enable`.
    WatchdogDisabled,
    /// E-stop latched: drive disabled until `Enable`.
    EStop,
    /// The drive reported a fault: drive disabled until the fault clears and `Enable` comes.
    DriveFault,
}

impl EnvelopeState {
    /// Whether torque may reach the drive in this state.
    pub fn is_running(self) -> bool {
        self == EnvelopeState::Running
    }
}

/// Every intervention of the envelope: the wire type itself, so the counters go into
/// `NodeStatus::interventions` unchanged. Limit counters count periods in which the rule changed
/// the output; event counters count transitions.
pub type InterventionCounters = sbw_schemas::Interventions;

/// What the envelope tells the drive for one period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EnvelopeOutput {
    /// Torque set-point τ_sm [N·m].
    pub torque: f64,
    /// Whether the drive's power stage must be enabled.
    pub drive_enable: bool,
    /// State after this step.
    pub state: EnvelopeState,
}

/// Why a command was not accepted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CommandRejection {
    /// Torque not finite.
    NonFinite,
    /// Answers a sample older than `max_command_lag`.
    Stale,
    /// The envelope is not armed.
    NotArmed,
}

/// The safety envelope (see the module docs for its rules).
#[derive(Debug, Clone)]
pub struct SafetyEnvelope {
    config: SafetyConfig,
    state: EnvelopeState,
    /// Torque and mode of the last accepted command.
    command: Option<(f64, CommandMode)>,
    /// Time of the last accepted command, or of the `Enable` that armed the envelope [ns].
    watchdog_origin_ns: u64,
    /// Whether the drive reports a fault right now.
    drive_fault: bool,
    last_torque: f64,
    counters: InterventionCounters,
}

impl SafetyEnvelope {
    /// A disabled envelope. Validates the configuration.
    pub fn new(config: SafetyConfig) -> Result<Self, ConfigError> {
        config.validate("safety")?;
        Ok(Self {
            config,
            state: EnvelopeState::Disabled,
            command: None,
            watchdog_origin_ns: 0,
            drive_fault: false,
            last_torque: 0.0,
            counters: InterventionCounters::default(),
        })
    }

    /// The configuration.
    pub fn config(&self) -> &SafetyConfig {
        &self.config
    }

    /// Current state.
    pub fn state(&self) -> EnvelopeState {
        self.state
    }

    /// Counters so far.
    pub fn counters(&self) -> &InterventionCounters {
        &self.counters
    }

    /// Torque of the last step.
    pub fn last_torque(&self) -> f64 {
        self.last_torque
    }

    /// When (on the `now_ns` clock of [`Self::step`]) the watchdog's next stage is due if no
    /// command arrives: zero torque while Running or SafeStop, disable while WatchdogZero; None
    /// when not armed. The bridge ends its wait for a command there, so the watchdog acts at
    /// its time rather than at the next period boundary.
    pub fn watchdog_due_ns(&self) -> Option<u64> {
        let ms = match self.state {
            EnvelopeState::Running | EnvelopeState::SafeStop => self.config.watchdog_zero_ms,
            EnvelopeState::WatchdogZero => self.config.watchdog_disable_ms,
            _ => return None,
        };
        Some(
            self.watchdog_origin_ns
                .saturating_add(ms.saturating_mul(1_000_000)),
        )
    }

    fn armed(&self) -> bool {
        matches!(
            self.state,
            EnvelopeState::Running | EnvelopeState::SafeStop | EnvelopeState::WatchdogZero
        )
    }

    /// An operator or launcher command. `Start` and `Stop` concern the loop, not the envelope;
    /// `Stop` disables for safety.
    pub fn on_control(&mut self, command: ControlCommand, now_ns: u64) {
        match command {
            ControlCommand::Start => {}
            ControlCommand::Enable => {
                if self.drive_fault {
                    self.counters.enable_refused += 1;
                    return;
                }
                if !self.armed() {
                    self.state = EnvelopeState::Running;
                    // No old command survives a (re-)enable: the controller must speak again.
                    self.command = None;
                    self.watchdog_origin_ns = now_ns;
                }
            }
            ControlCommand::Disable | ControlCommand::Stop => {
                if self.state != EnvelopeState::EStop && self.state != EnvelopeState::DriveFault {
                    self.state = EnvelopeState::Disabled;
                }
                self.command = None;
            }
            ControlCommand::EStop => {
                self.counters.estops += 1;
                self.state = EnvelopeState::EStop;
                self.command = None;
            }
        }
    }

    /// A command from the controller that passed the end-to-end checks. `latest_sample` is the
    /// sequence counter of the last sample the bridge published.
    pub fn on_command(
        &mut self,
        command: &ActuatorCommand,
        latest_sample: u32,
        now_ns: u64,
    ) -> Result<(), CommandRejection> {
        if !command.torque.is_finite() {
            self.counters.rejected_non_finite += 1;
            return Err(CommandRejection::NonFinite);
        }
        // Wrapping distance: the counters wrap at u32::MAX. A command from the future (a
        // distance beyond half the range) is as stale as a very old one.
        let lag = latest_sample.wrapping_sub(command.answers);
        if lag > self.config.max_command_lag {
            self.counters.rejected_stale += 1;
            return Err(CommandRejection::Stale);
        }
        if !self.armed() {
            self.counters.ignored_not_armed += 1;
            return Err(CommandRejection::NotArmed);
        }
        self.command = Some((command.torque, command.mode));
        self.watchdog_origin_ns = now_ns;
        match command.mode {
            CommandMode::Run => {
                if self.state != EnvelopeState::Running {
                    self.state = EnvelopeState::Running;
                }
            }
            CommandMode::SafeStop => {
                if self.state != EnvelopeState::SafeStop {
                    self.counters.controller_safe_requests += 1;
                }
                self.state = EnvelopeState::SafeStop;
            }
            CommandMode::Disable => {
                self.counters.controller_safe_requests += 1;
                self.state = EnvelopeState::Disabled;
                self.command = None;
            }
        }
        Ok(())
    }

    /// The drive's fault flag as last read. A rising edge latches [`EnvelopeState::DriveFault`].
    pub fn on_drive_fault(&mut self, fault: bool) {
        if fault && !self.drive_fault {
            self.counters.drive_faults += 1;
            self.state = EnvelopeState::DriveFault;
            self.command = None;
        }
        self.drive_fault = fault;
    }

    /// One bridge period at `now_ns` with the conditioned angle (None: no valid reading).
    pub fn step(&mut self, now_ns: u64, angle: Option<f64>) -> EnvelopeOutput {
        // Watchdog (rule 2).
        if self.armed() {
            let silent_ns = now_ns.saturating_sub(self.watchdog_origin_ns);
            if silent_ns >= self.config.watchdog_disable_ms.saturating_mul(1_000_000) {
                self.counters.watchdog_disable += 1;
                self.state = EnvelopeState::WatchdogDisabled;
                self.command = None;
            } else if silent_ns >= self.config.watchdog_zero_ms.saturating_mul(1_000_000) {
                if self.state != EnvelopeState::WatchdogZero {
                    self.counters.watchdog_zero += 1;
                    self.state = EnvelopeState::WatchdogZero;
                }
            } else if self.state == EnvelopeState::WatchdogZero {
                self.state = EnvelopeState::Running;
            }
        }
        let drive_enable = self.armed();
        // Target (rules 1 and 3).
        let mut target = match (self.state, self.command) {
            (EnvelopeState::Running, Some((t, CommandMode::Run))) => t,
            _ => 0.0,
        };
        // Torque limit (rule 4).
        let max = self.config.max_torque;
        if target.abs() > max {
            self.counters.torque_limited += 1;
            target = target.clamp(-max, max);
        }
        // Soft angle limits (rule 5).
        if target != 0.0 {
            match angle {
                None => {
                    self.counters.no_angle += 1;
                    target = 0.0;
                }
                Some(a) if !a.is_finite() => {
                    self.counters.no_angle += 1;
                    target = 0.0;
                }
                Some(a) => {
                    let towards_max = (target > 0.0) == self.config.positive_torque_increases_angle;
                    let near_max = a >= self.config.angle_max - self.config.soft_margin;
                    let near_min = a <= self.config.angle_min + self.config.soft_margin;
                    if (towards_max && near_max) || (!towards_max && near_min) {
                        self.counters.soft_limit_blocked += 1;
                        target = 0.0;
                    }
                }
            }
        }
        // Slew limit (rule 6); zero passes at once.
        let torque = if target == 0.0 {
            0.0
        } else {
            let d = self.config.max_slew * self.config.period_s;
            let lo = self.last_torque - d;
            let hi = self.last_torque + d;
            if target < lo || target > hi {
                self.counters.slew_limited += 1;
                target.clamp(lo, hi)
            } else {
                target
            }
        };
        self.last_torque = torque;
        EnvelopeOutput {
            torque,
            drive_enable,
            state: self.state,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    const MS: u64 = 1_000_000;

    fn cmd(torque: f64, answers: u32) -> ActuatorCommand {
        ActuatorCommand {
            torque,
            mode: CommandMode::Run,
            answers,
        }
    }

    fn armed() -> SafetyEnvelope {
        let mut e = SafetyEnvelope::new(SafetyConfig::default()).unwrap();
        e.on_control(ControlCommand::Enable, 0);
        e
    }

    #[test]
    fn defaults_validate_and_bad_values_name_field_and_value() {
        SafetyConfig::default().validate("safety").unwrap();
        let bad = SafetyConfig {
            max_torque: f64::NAN,
            ..SafetyConfig::default()
        };
        let msg = bad.validate("safety").unwrap_err().to_string();
        assert!(
            msg.contains("safety.max_torque") && msg.contains("NaN"),
            "{msg}"
        );
        let bad = SafetyConfig {
            max_slew: 0.0,
            ..SafetyConfig::default()
        };
        assert!(
            bad.validate("s")
                .unwrap_err()
                .to_string()
                .contains("s.max_slew")
        );
        let bad = SafetyConfig {
            watchdog_disable_ms: 20,
            ..SafetyConfig::default()
        };
        let msg = bad.validate("s").unwrap_err().to_string();
        assert!(
            msg.contains("s.watchdog_disable_ms") && msg.contains("20"),
            "{msg}"
        );
        let bad = SafetyConfig {
            angle_min: 0.5,
            angle_max: 0.5,
            ..SafetyConfig::default()
        };
        assert!(
            bad.validate("s")
                .unwrap_err()
                .to_string()
                .contains("s.angle_max")
        );
        let bad = SafetyConfig {
            watchdog_zero_ms: 0,
            ..SafetyConfig::default()
        };
        assert!(
            bad.validate("s")
                .unwrap_err()
                .to_string()
                .contains("watchdog_zero_ms")
        );
        assert!(SafetyEnvelope::new(bad).is_err());
        // A period that no timer can hold is refused, not left to panic in Duration arithmetic.
        for period_s in [1e20, f64::INFINITY, 0.0, 2.0] {
            let bad = SafetyConfig {
                period_s,
                ..SafetyConfig::default()
            };
            let e = bad.validate("s").unwrap_err().to_string();
            let shown = sbw_config::Number::shown(period_s);
            assert!(e.starts_with(&format!("s.period_s = {shown}: ")), "{e}");
        }
    }

    #[test]
    fn toml_round_trip_and_unknown_field() {
        let c = SafetyConfig::default();
        let text = toml::to_string(&c).unwrap();
        assert_eq!(toml::from_str::<SafetyConfig>(&text).unwrap(), c);
        assert!(toml::from_str::<SafetyConfig>("max_torq = 3.0").is_err());
    }

    #[test]
    fn starts_disabled_and_ignores_commands_until_enable() {
        let mut e = SafetyEnvelope::new(SafetyConfig::default()).unwrap();
        assert_eq!(e.state(), EnvelopeState::Disabled);
        assert_eq!(
            e.on_command(&cmd(10.0, 0), 0, 0),
            Err(CommandRejection::NotArmed)
        );
        let out = e.step(MS, Some(0.0));
        assert_eq!((out.torque, out.drive_enable), (0.0, false));
        assert_eq!(e.counters().ignored_not_armed, 1);
        // Start alone does not arm.
        e.on_control(ControlCommand::Start, MS);
        assert!(!e.step(2 * MS, Some(0.0)).drive_enable);
        e.on_control(ControlCommand::Enable, 2 * MS);
        e.on_command(&cmd(10.0, 1), 1, 2 * MS).unwrap();
        let out = e.step(3 * MS, Some(0.0));
        assert_eq!(
            (out.torque, out.drive_enable, out.state),
            (10.0, true, EnvelopeState::Running)
        );
    }

    #[test]
    fn torque_limit_clamps_and_counts() {
        let mut e = armed();
        e.on_command(&cmd(150.0, 0), 0, 0).unwrap();
        assert_eq!(e.step(MS, Some(0.0)).torque, 150.0);
        e.on_command(&cmd(1e9, 1), 1, MS).unwrap();
        assert_eq!(e.step(2 * MS, Some(0.0)).torque, 350.0); // slew: 150 + 200
        assert_eq!(e.step(3 * MS, Some(0.0)).torque, 400.0);
        e.on_command(&cmd(-1e9, 2), 2, 3 * MS).unwrap();
        assert_eq!(e.step(4 * MS, Some(0.0)).torque, 200.0);
        assert_eq!(e.counters().torque_limited, 3);
        assert_eq!(e.counters().slew_limited, 2);
    }

    #[test]
    fn slew_limit_but_zero_at_once() {
        let mut e = armed();
        e.on_command(&cmd(390.0, 0), 0, 0).unwrap();
        assert_eq!(e.step(MS, Some(0.0)).torque, 200.0);
        assert_eq!(e.step(2 * MS, Some(0.0)).torque, 390.0);
        e.on_command(&cmd(-390.0, 1), 1, 2 * MS).unwrap();
        assert_eq!(e.step(3 * MS, Some(0.0)).torque, 190.0);
        e.on_command(&cmd(0.0, 2), 2, 3 * MS).unwrap();
        assert_eq!(e.step(4 * MS, Some(0.0)).torque, 0.0);
    }

    #[test]
    fn soft_limits_pass_only_torque_away_from_the_limit() {
        let mut e = armed();
        // Near the upper limit (0.6 − 0.02): positive torque blocked, negative passes.
        e.on_command(&cmd(50.0, 0), 0, 0).unwrap();
        assert_eq!(e.step(MS, Some(0.59)).torque, 0.0);
        assert_eq!(e.counters().soft_limit_blocked, 1);
        e.on_command(&cmd(-50.0, 1), 1, MS).unwrap();
        assert_eq!(e.step(2 * MS, Some(0.59)).torque, -50.0);
        // Beyond the lower limit: negative blocked, positive passes.
        assert_eq!(e.step(3 * MS, Some(-0.7)).torque, 0.0);
        e.on_command(&cmd(50.0, 2), 2, 3 * MS).unwrap();
        assert_eq!(e.step(4 * MS, Some(-0.7)).torque, 50.0);
        // Inside the range both pass.
        assert_eq!(e.step(5 * MS, Some(0.0)).torque, 50.0);
        // Reversed sign convention.
        let mut e = SafetyEnvelope::new(SafetyConfig {
            positive_torque_increases_angle: false,
            ..SafetyConfig::default()
        })
        .unwrap();
        e.on_control(ControlCommand::Enable, 0);
        e.on_command(&cmd(50.0, 0), 0, 0).unwrap();
        assert_eq!(e.step(MS, Some(0.59)).torque, 50.0);
        assert_eq!(e.step(2 * MS, Some(-0.59)).torque, 0.0);
    }

    #[test]
    fn no_angle_means_zero_torque() {
        let mut e = armed();
        e.on_command(&cmd(50.0, 0), 0, 0).unwrap();
        assert_eq!(e.step(MS, None).torque, 0.0);
        assert_eq!(e.step(2 * MS, Some(f64::NAN)).torque, 0.0);
        assert_eq!(e.counters().no_angle, 2);
        assert!(e.step(3 * MS, None).drive_enable);
    }

    #[test]
    fn rejects_non_finite_and_stale_commands() {
        let mut e = armed();
        assert_eq!(
            e.on_command(&cmd(f64::INFINITY, 10), 10, 0),
            Err(CommandRejection::NonFinite)
        );
        assert_eq!(
            e.on_command(&cmd(1.0, 4), 10, 0),
            Err(CommandRejection::Stale)
        );
        assert_eq!(
            e.on_command(&cmd(1.0, 11), 10, 0),
            Err(CommandRejection::Stale)
        ); // from the future
        e.on_command(&cmd(1.0, 5), 10, 0).unwrap(); // lag 5 = max
        // Wrap-around: sample 2 after u32::MAX, command answering u32::MAX is 3 behind.
        e.on_command(&cmd(1.0, u32::MAX), 2, 0).unwrap();
        let c = e.counters();
        assert_eq!((c.rejected_non_finite, c.rejected_stale), (1, 2));
    }

    #[test]
    fn watchdog_fires_at_n_then_disables_at_m_exactly() {
        // Period 1 ms; last command at t = 0.
        let mut e = armed();
        e.on_command(&cmd(50.0, 0), 0, 0).unwrap();
        for k in 1..20u64 {
            let out = e.step(k * MS, Some(0.0));
            assert_eq!(out.torque, 50.0, "k = {k}");
        }
        let out = e.step(20 * MS, Some(0.0));
        assert_eq!(
            (out.torque, out.drive_enable, out.state),
            (0.0, true, EnvelopeState::WatchdogZero)
        );
        for k in 21..200u64 {
            let out = e.step(k * MS, Some(0.0));
            assert_eq!((out.torque, out.drive_enable), (0.0, true), "k = {k}");
        }
        let out = e.step(200 * MS, Some(0.0));
        assert_eq!(
            (out.torque, out.drive_enable, out.state),
            (0.0, false, EnvelopeState::WatchdogDisabled)
        );
        assert_eq!(
            (e.counters().watchdog_zero, e.counters().watchdog_disable),
            (1, 1)
        );
        // Commands do not revive it; Enable does.
        assert_eq!(
            e.on_command(&cmd(5.0, 1), 1, 201 * MS),
            Err(CommandRejection::NotArmed)
        );
        e.on_control(ControlCommand::Enable, 201 * MS);
        assert!(e.step(202 * MS, Some(0.0)).drive_enable);
    }

    #[test]
    fn watchdog_due_names_the_next_stage() {
        let mut e = armed();
        let c = SafetyConfig::default();
        assert_eq!(e.watchdog_due_ns(), Some(c.watchdog_zero_ms * 1_000_000));
        let due = e.watchdog_due_ns().unwrap();
        e.step(due - 1, Some(0.0));
        assert_eq!(e.state(), EnvelopeState::Running);
        e.step(due, Some(0.0));
        assert_eq!(e.state(), EnvelopeState::WatchdogZero);
        assert_eq!(e.watchdog_due_ns(), Some(c.watchdog_disable_ms * 1_000_000));
        e.step(c.watchdog_disable_ms * 1_000_000, Some(0.0));
        assert_eq!(e.state(), EnvelopeState::WatchdogDisabled);
        assert_eq!(e.watchdog_due_ns(), None);
    }

    #[test]
    fn watchdog_zero_stage_recovers_on_a_fresh_command() {
        let mut e = armed();
        e.on_command(&cmd(50.0, 0), 0, 0).unwrap();
        assert_eq!(
            e.step(25 * MS, Some(0.0)).state,
            EnvelopeState::WatchdogZero
        );
        e.on_command(&cmd(60.0, 1), 1, 26 * MS).unwrap();
        let out = e.step(26 * MS, Some(0.0));
        assert_eq!((out.torque, out.state), (60.0, EnvelopeState::Running));
    }

    #[test]
    fn watchdog_runs_from_enable_when_no_command_comes() {
        let mut e = SafetyEnvelope::new(SafetyConfig::default()).unwrap();
        e.on_control(ControlCommand::Enable, 100 * MS);
        assert_eq!(e.step(119 * MS, Some(0.0)).state, EnvelopeState::Running);
        assert_eq!(
            e.step(120 * MS, Some(0.0)).state,
            EnvelopeState::WatchdogZero
        );
        assert_eq!(
            e.step(300 * MS, Some(0.0)).state,
            EnvelopeState::WatchdogDisabled
        );
    }

    #[test]
    fn estop_latches_until_enable() {
        let mut e = armed();
        e.on_command(&cmd(50.0, 0), 0, 0).unwrap();
        e.step(MS, Some(0.0));
        e.on_control(ControlCommand::EStop, MS);
        let out = e.step(2 * MS, Some(0.0));
        assert_eq!(
            (out.torque, out.drive_enable, out.state),
            (0.0, false, EnvelopeState::EStop)
        );
        // Commands, Start and Disable do not leave it.
        assert!(e.on_command(&cmd(50.0, 1), 1, 2 * MS).is_err());
        e.on_control(ControlCommand::Start, 2 * MS);
        e.on_control(ControlCommand::Disable, 2 * MS);
        assert_eq!(e.step(3 * MS, Some(0.0)).state, EnvelopeState::EStop);
        e.on_control(ControlCommand::Enable, 3 * MS);
        assert_eq!(e.state(), EnvelopeState::Running);
        // The old command does not come back: zero until the controller speaks.
        assert_eq!(e.step(4 * MS, Some(0.0)).torque, 0.0);
        assert_eq!(e.counters().estops, 1);
    }

    #[test]
    fn drive_fault_goes_safe_and_enable_needs_the_fault_cleared() {
        let mut e = armed();
        e.on_command(&cmd(50.0, 0), 0, 0).unwrap();
        e.step(MS, Some(0.0));
        e.on_drive_fault(true);
        let out = e.step(2 * MS, Some(0.0));
        assert_eq!(
            (out.torque, out.drive_enable, out.state),
            (0.0, false, EnvelopeState::DriveFault)
        );
        e.on_control(ControlCommand::Enable, 2 * MS);
        assert_eq!(e.state(), EnvelopeState::DriveFault);
        assert_eq!(e.counters().enable_refused, 1);
        e.on_drive_fault(true); // still active: not a new fault
        e.on_drive_fault(false);
        assert_eq!(e.state(), EnvelopeState::DriveFault); // clearing alone does not re-arm
        e.on_control(ControlCommand::Enable, 3 * MS);
        assert_eq!(e.state(), EnvelopeState::Running);
        assert_eq!(e.counters().drive_faults, 1);
    }

    #[test]
    fn controller_safe_stop_and_disable() {
        let mut e = armed();
        e.on_command(&cmd(50.0, 0), 0, 0).unwrap();
        e.step(MS, Some(0.0));
        let ss = ActuatorCommand {
            torque: 50.0,
            mode: CommandMode::SafeStop,
            answers: 1,
        };
        e.on_command(&ss, 1, MS).unwrap();
        let out = e.step(2 * MS, Some(0.0));
        assert_eq!(
            (out.torque, out.drive_enable, out.state),
            (0.0, true, EnvelopeState::SafeStop)
        );
        e.on_command(&cmd(20.0, 2), 2, 2 * MS).unwrap();
        assert_eq!(e.step(3 * MS, Some(0.0)).torque, 20.0);
        let dis = ActuatorCommand {
            mode: CommandMode::Disable,
            ..ss
        };
        e.on_command(&dis, 3, 3 * MS).unwrap();
        let out = e.step(4 * MS, Some(0.0));
        assert_eq!(
            (out.torque, out.drive_enable, out.state),
            (0.0, false, EnvelopeState::Disabled)
        );
        assert_eq!(e.counters().controller_safe_requests, 2);
    }

    #[derive(Debug, Clone)]
    enum Ev {
        Cmd(f64, u8, i8),
        Ctl(u8),
        Fault(bool),
        Step(u8, Option<f64>),
    }

    fn ev() -> impl Strategy<Value = Ev> {
        prop_oneof![
            4 => (prop_oneof![any::<f64>(), -2000.0..2000.0f64], 0u8..3, -8i8..8).prop_map(|(t, m, l)| Ev::Cmd(t, m, l)),
            1 => (0u8..5).prop_map(Ev::Ctl),
            1 => any::<bool>().prop_map(Ev::Fault),
            6 => (1u8..40, prop_oneof![Just(None), (-1.0..1.0f64).prop_map(Some), any::<f64>().prop_map(Some)])
                .prop_map(|(d, a)| Ev::Step(d, a)),
        ]
    }

    proptest! {
        /// Whatever arrives, every output is within the torque limit and either within the slew
        /// bound of the previous output or exactly zero; the drive is never enabled while
        /// disabled, e-stopped or faulted; torque is zero whenever the drive is disabled.
        #[test]
        fn output_always_within_limits_and_slew(events in proptest::collection::vec(ev(), 1..300)) {
            let cfg = SafetyConfig::default();
            let mut e = SafetyEnvelope::new(cfg).unwrap();
            let mut now = 0u64;
            let mut seq = 0u32;
            let mut prev = 0.0f64;
            for ev in events {
                match ev {
                    Ev::Cmd(t, m, l) => {
                        let mode = [CommandMode::Run, CommandMode::SafeStop, CommandMode::Disable][m as usize];
                        let c = ActuatorCommand { torque: t, mode, answers: seq.wrapping_add_signed(l as i32) };
                        let _ = e.on_command(&c, seq, now);
                    }
                    Ev::Ctl(c) => {
                        let c = [ControlCommand::Start, ControlCommand::Stop, ControlCommand::Enable,
                                 ControlCommand::Disable, ControlCommand::EStop][c as usize];
                        e.on_control(c, now);
                    }
                    Ev::Fault(f) => e.on_drive_fault(f),
                    Ev::Step(d, a) => {
                        now += d as u64 * MS / 4;
                        seq = seq.wrapping_add(1);
                        let out = e.step(now, a);
                        prop_assert!(out.torque.is_finite());
                        prop_assert!(out.torque.abs() <= cfg.max_torque);
                        prop_assert!(out.torque == 0.0
                            || (out.torque - prev).abs() <= cfg.max_slew * cfg.period_s * (1.0 + 1e-12));
                        if !out.drive_enable { prop_assert_eq!(out.torque, 0.0); }
                        if matches!(out.state, EnvelopeState::Disabled | EnvelopeState::EStop
                            | EnvelopeState::DriveFault | EnvelopeState::WatchdogDisabled) {
                            prop_assert!(!out.drive_enable);
                        }
                        if out.state != EnvelopeState::Running { prop_assert_eq!(out.torque, 0.0); }
                        prev = out.torque;
                    }
                }
            }
        }

        /// With commands every period until t_last and none after, the zero stage fires at the
        /// first step at or after t_last + N, i.e. no later than one period past the deadline,
        /// and the disable stage likewise at t_last + M.
        #[test]
        fn watchdog_firing_time_exact_to_one_period(period_us in 100u64..5000, n_cmd in 1u64..50,
                                                    n_ms in 1u64..50, extra_ms in 1u64..100) {
            let cfg = SafetyConfig {
                period_s: period_us as f64 * 1e-6,
                watchdog_zero_ms: n_ms,
                watchdog_disable_ms: n_ms + extra_ms,
                ..SafetyConfig::default()
            };
            let mut e = SafetyEnvelope::new(cfg).unwrap();
            e.on_control(ControlCommand::Enable, 0);
            let p = period_us * 1000;
            let mut t_last = 0;
            let mut zero_at = None;
            let mut off_at = None;
            for k in 1..(n_cmd + (n_ms + extra_ms) * 1_000_000 / p + 3) {
                let now = k * p;
                if k <= n_cmd {
                    e.on_command(&cmd(1.0, k as u32), k as u32, now).unwrap();
                    t_last = now;
                }
                let out = e.step(now, Some(0.0));
                if zero_at.is_none() && out.state == EnvelopeState::WatchdogZero { zero_at = Some(now); }
                if off_at.is_none() && out.state == EnvelopeState::WatchdogDisabled { off_at = Some(now); }
            }
            let n = n_ms * 1_000_000;
            let m = (n_ms + extra_ms) * 1_000_000;
            if let Some(z) = zero_at {
                prop_assert!(z >= t_last + n && z < t_last + n + p, "zero at {z}, last {t_last}");
            } else {
                // Skipped only when the disable deadline came within the same period.
                prop_assert!(m - n < p);
            }
            let off = off_at.expect("disable stage fires");
            prop_assert!(off >= t_last + m && off < t_last + m + p, "off at {off}, last {t_last}");
        }
    }
}
