//! `sbw sim`: one scenario in one tight loop, the four steps of [`LoopCore`] in their order.

use std::time::Instant;

use sbw_controller::ControlOutput;
use sbw_controller::metrics::{MetricsReport, StepResult};

use crate::loop_core::{Divergence, LoopCore};
use crate::scenario::{ControllerKind, FieldError, Scenario};
use crate::scorer::Scorer;
use crate::trace::{Trace, Truth};

/// Options of one run.
#[derive(Debug, Clone, Copy, Default)]
pub struct RunOptions {
    /// Keep the decimated time series.
    pub trace: bool,
}

/// Everything a run produces.
#[derive(Debug)]
pub struct RunResult {
    /// Scenario name.
    pub scenario: String,
    /// Controller run.
    pub controller: ControllerKind,
    /// Control steps completed.
    pub steps: u64,
    /// Per-window and overall metrics of the true tracking error.
    pub metrics: MetricsReport,
    /// Overshoot and settling per switch (step analysis).
    pub step_results: Vec<StepResult>,
    /// Set when the run was stopped early.
    pub diverged: Option<Divergence>,
    /// Time series (with [`RunOptions::trace`]).
    pub trace: Option<Trace>,
    /// Final Θ.
    pub theta: Vec<f64>,
    /// Wall time of the loop (s).
    pub wall_s: f64,
}

/// Runs `scenario` with `kind`; `progress(done_steps)` is called every 2^16 steps.
pub fn run(
    scenario: &Scenario,
    kind: ControllerKind,
    options: RunOptions,
    progress: &mut dyn FnMut(u64),
) -> Result<RunResult, FieldError> {
    let mut core = LoopCore::new(scenario, kind)?;
    let theta_len = core.law.controller.theta().len();
    let mut rec = Scorer::new(scenario, theta_len, options.trace)?;
    let n = core.steps();
    let start = Instant::now();
    let mut diverged = None;
    let mut last = ControlOutput::default();
    let mut done = n;
    for k in 0..n {
        let (m, r) = core.sample(k);
        let out = core.control(&m, &r);
        // Only trace rows need the whole true state (friction torque, τ_e, …).
        let truth = if rec.wants_row(k) {
            Truth::of(&core.rig.plant)
        } else {
            Truth {
                angle: core.rig.plant.angle(),
                ..Truth::default()
            }
        };
        rec.record(k, m.t, &truth, &r, &out, core.law.controller.theta());
        last = out;
        if let Err(d) = core.apply(k, out.tau_sm) {
            diverged = Some(d);
            done = k + 1;
            break;
        }
        if k & 0xFFFF == 0xFFFF {
            progress(k + 1);
        }
    }
    if diverged.is_none() {
        let (m, r) = core.sample(n);
        rec.record(
            n,
            m.t,
            &Truth::of(&core.rig.plant),
            &r,
            &last,
            core.law.controller.theta(),
        );
    }
    progress(done);
    let wall_s = start.elapsed().as_secs_f64();
    Ok(RunResult {
        scenario: scenario.name.clone(),
        controller: kind,
        steps: done,
        metrics: rec.report(),
        step_results: rec.step_results(),
        diverged,
        theta: core.law.controller.theta().to_vec(),
        trace: rec.into_trace(),
        wall_s,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn scenario(extra: &str) -> Scenario {
        let src = format!(
            "name = \"t\"\nts = 1e-4\nduration = 0.5\n[metrics]\nend_s = 0.5\nwindow_s = 0.25\n{extra}"
        );
        Scenario::from_toml_str(&src, "t.toml").expect("valid")
    }

    #[test]
    fn run_equals_the_four_step_sequence_called_by_hand() {
        let s = scenario("");
        let r = run(
            &s,
            ControllerKind::Ait2fls,
            RunOptions::default(),
            &mut |_| {},
        )
        .unwrap();
        // The same calls a node pair makes, by hand.
        let mut core = LoopCore::new(&s, ControllerKind::Ait2fls).unwrap();
        let mut rec = Scorer::new(&s, 0, false).unwrap();
        let mut last = ControlOutput::default();
        for k in 0..core.steps() {
            let (m, reference) = core.sample(k);
            let out = core.control(&m, &reference);
            rec.record(k, m.t, &Truth::of(&core.rig.plant), &reference, &out, &[]);
            last = out;
            core.apply(k, out.tau_sm).unwrap();
        }
        let (m, reference) = core.sample(core.steps());
        rec.record(
            core.steps(),
            m.t,
            &Truth::of(&core.rig.plant),
            &reference,
            &last,
            &[],
        );
        assert_eq!(rec.report(), r.metrics);
        assert_eq!(r.steps, 5000);
        assert!(r.diverged.is_none());
        assert_eq!(r.metrics.windows.len(), 2);
        assert_eq!(r.metrics.overall.samples, 501);
    }

    #[test]
    fn the_true_friction_torque_is_sampled_only_for_a_law_that_reads_it() {
        let s = scenario("");
        for (kind, reads) in [
            (ControllerKind::Ait2fls, false),
            (ControllerKind::Pid, false),
            (ControllerKind::Nastsm, true),
        ] {
            let core = LoopCore::new(&s, kind).unwrap();
            let (m, _) = core.sample(0);
            let want = reads.then(|| core.rig.plant.friction_torque());
            assert_eq!(m.friction_torque, want, "{kind}");
            // The rig side (a plant node) always offers it.
            assert_eq!(
                core.rig.sample(0).0.friction_torque,
                Some(core.rig.plant.friction_torque())
            );
        }
    }

    #[test]
    fn divergence_stops_the_run_and_says_why() {
        let s = scenario("[divergence]\nmax_angle = 0.05\n");
        let r = run(&s, ControllerKind::Pid, RunOptions::default(), &mut |_| {}).unwrap();
        let d = r
            .diverged
            .expect("the 0.3 rad sine leaves a 0.05 rad bound");
        assert!(d.reason.contains("max_angle"), "{}", d.reason);
        assert!(r.steps < 5000 && r.steps == d.k + 1);
        assert!((d.t - (d.k + 1) as f64 * 1e-4).abs() < 1e-12);
    }

    #[test]
    fn non_finite_torque_is_a_divergence() {
        let s = scenario("");
        let mut core = LoopCore::new(&s, ControllerKind::Pid).unwrap();
        let d = core.apply(3, f64::NAN).unwrap_err();
        assert!(d.reason.contains("non-finite torque"), "{}", d.reason);
        assert_eq!(d.k, 3);
    }

    #[test]
    fn trace_has_every_signal_at_the_record_period() {
        let s = scenario("[output]\nrecord_period = 1e-2\n");
        let r = run(
            &s,
            ControllerKind::Ait2fls,
            RunOptions { trace: true },
            &mut |_| {},
        )
        .unwrap();
        let t = r.trace.as_ref().unwrap();
        assert_eq!(t.len(), 51);
        assert_eq!(
            t.columns()
                .iter()
                .filter(|c| c.starts_with("theta_") && c.as_str() != "theta_norm")
                .count(),
            5
        );
        let time = t.column("t").unwrap();
        assert!((time[1] - 0.01).abs() < 1e-12 && (time[50] - 0.5).abs() < 1e-12);
        let e = t.column("e").unwrap();
        let d = t.column("delta").unwrap();
        let dd = t.column("delta_d").unwrap();
        for i in 0..t.len() {
            assert_eq!(e[i], d[i] - dd[i]);
        }
        assert!(t.column("theta_5").unwrap().iter().all(|v| v.is_finite()));
        let mut csv = Vec::new();
        t.write_csv(&mut csv).unwrap();
        let text = String::from_utf8(csv).unwrap();
        assert_eq!(text.lines().count(), 52);
        assert!(text.starts_with("t,delta,delta_meas,delta_d"));
    }

    #[test]
    fn the_seed_moves_only_the_noise() {
        let noisy = "[plant.sensor]\nnoise_std = 1e-3\n";
        let a = run(
            &scenario(noisy),
            ControllerKind::Pid,
            RunOptions::default(),
            &mut |_| {},
        )
        .unwrap();
        let b = run(
            &scenario(noisy),
            ControllerKind::Pid,
            RunOptions::default(),
            &mut |_| {},
        )
        .unwrap();
        assert_eq!(a.metrics, b.metrics);
        let c = run(
            &scenario(&format!("{noisy}[controller]\n")).clone_with_seed(5),
            ControllerKind::Pid,
            RunOptions::default(),
            &mut |_| {},
        )
        .unwrap();
        assert_ne!(a.metrics, c.metrics);
        let quiet = run(
            &scenario("").clone_with_seed(5),
            ControllerKind::Pid,
            RunOptions::default(),
            &mut |_| {},
        )
        .unwrap();
        let quiet0 = run(
            &scenario(""),
            ControllerKind::Pid,
            RunOptions::default(),
            &mut |_| {},
        )
        .unwrap();
        assert_eq!(
            quiet.metrics, quiet0.metrics,
            "no noise: the seed changes nothing"
        );
    }

    impl Scenario {
        fn clone_with_seed(&self, seed: u64) -> Self {
            Self {
                seed,
                ..self.clone()
            }
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(12))]
        /// Whatever the (stable) PID gains and period, a run is finite or reported as diverged.
        #[test]
        fn runs_are_finite_or_diverged(kp in 10.0f64..5000.0, ts_ms in 0.05f64..2.0) {
            let src = format!(
                "name = \"p\"\nts = {}\nduration = 0.2\n[metrics]\nend_s = 0.2\nwindow_s = 0.1\n[controller]\ndefault = \"pid\"\n[controller.pid]\nkp = {kp}\n",
                ts_ms * 1e-3
            );
            let s = Scenario::from_toml_str(&src, "p.toml").unwrap();
            let r = run(&s, ControllerKind::Pid, RunOptions::default(), &mut |_| {}).unwrap();
            if r.diverged.is_none() {
                prop_assert!(r.metrics.overall.rmse.is_finite());
                prop_assert!(r.metrics.overall.mae <= s.divergence.max_angle + 0.3);
            }
        }
    }
}
