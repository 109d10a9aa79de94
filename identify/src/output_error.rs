//! The final estimate: the simulation (output) error, minimised by Levenberg-Marquardt.
//!
//! The model plant (sbw-plant's own Eq. 5 integration, ideal sensor) is driven by the recorded
//! commands from the recorded initial angle, and the parameters minimise Σ (ŷ_k − y_k)² over the
//! record. Unlike the regression this needs no derivative of the noisy angle, so it has no
//! errors-in-variables bias, and it sees the pre-sliding motion that σ0, σ1 shape. Parameters
//! are scaled by their initial values; the Jacobian is a forward difference, one simulation per
//! parameter, run in parallel.

use std::cell::Cell;

use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt};
use nalgebra::{DMatrix, DVector, Dyn, Owned};
use rayon::prelude::*;

use sbw_config::FieldError;
use sbw_plant::{Plant, PlantConfig, SensorConfig};

use crate::model::{FrictionKind, Rig, Structure};
use crate::record::Record;
use crate::smooth::SavitzkyGolay;

/// Residual of a sample the model cannot simulate (rad): large, so the step is refused.
const FAILED_RESIDUAL: f64 = 10.0;

/// Relative tolerance on the cost and on the parameters at which Levenberg-Marquardt stops:
/// parameters settle to about 1e-5 relative, far inside their standard errors, and the last
/// iterations that only polish digits are not run.
const TOLERANCE: f64 = 1e-10;

/// Relative step of the forward-difference Jacobian.
const JACOBIAN_STEP: f64 = 1e-6;

/// The simulated angle ŷ_k of `rig` for every sample of `record` in one free run: from the mean
/// of its first `rest` angles at rest (the bristle where it balances the torques), each command
/// held over its period. This is the run the fit's final stage minimises.
pub fn simulate(
    rig: &Rig,
    structure: Structure,
    base: &PlantConfig,
    record: &Record,
    rest: usize,
) -> Result<Vec<f64>, FieldError> {
    let run = Segment {
        start: 0,
        end: record.len(),
        angle: record.initial_angle(rest),
        rate: 0.0,
    };
    simulate_segments(rig, structure, base, record, &[run])
}

/// The options of the fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Options {
    /// Most iterations' worth of simulations: the fit stops after about
    /// `patience · (parameters + 1)` simulations.
    pub patience: usize,
    /// Use every `stride`-th sample in the residual (the simulation still runs at Ts).
    pub stride: usize,
    /// Length of the shooting segments (samples), each simulated from the measured state at its
    /// start: a long free run drifts (a stick position off by a little stays off), which gives the
    /// error surface local minima; short segments keep it smooth. `usize::MAX`: one free run.
    pub segment: usize,
    /// Savitzky-Golay half-width of the segments' initial angle and rate.
    pub half_width: usize,
}

/// Where a shooting segment starts: the smoothed measured state.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Segment {
    start: usize,
    end: usize,
    angle: f64,
    rate: f64,
}

fn segments(record: &Record, options: &Options) -> Vec<Segment> {
    let sg = SavitzkyGolay::new(options.half_width);
    let n = record.len();
    let len = options.segment.max(1);
    let mut out: Vec<Segment> = Vec::new();
    let mut start = 0;
    while start < n {
        let end = start.saturating_add(len).min(n);
        let smoothed = sg.at(record.angle(), start, record.ts());
        match (smoothed, out.last_mut()) {
            (Some(s), _) => out.push(Segment {
                start,
                end,
                angle: s.value,
                rate: s.rate,
            }),
            // No smoothed state here (the record's first samples, a gap): one longer segment.
            (None, Some(last)) => last.end = end,
            (None, None) => out.push(Segment {
                start,
                end,
                angle: record.initial_angle(2 * options.half_width + 1),
                rate: 0.0,
            }),
        }
        start = end;
    }
    out
}

/// The lag's output τ_sm at every sample start, `T τ̇ = u − τ` solved exactly with u held.
fn lagged_torque(record: &Record, lag: Option<f64>) -> Vec<f64> {
    let Some(t) = lag.filter(|t| *t > 0.0) else {
        return Vec::new();
    };
    let mut tau = 0.0;
    record
        .torque()
        .iter()
        .zip(record.dt())
        .map(|(&u, &dt)| {
            let now = tau;
            tau = u + (tau - u) * (-dt / t).exp();
            now
        })
        .collect()
}

/// The simulated angle of `rig` over the shooting segments: each from its measured angle and
/// rate, the bristle where it balances the torques (at most at the Stribeck level), the lag's
/// output where the recorded commands put it.
fn simulate_segments(
    rig: &Rig,
    structure: Structure,
    base: &PlantConfig,
    record: &Record,
    segments: &[Segment],
) -> Result<Vec<f64>, FieldError> {
    let config = rig.plant(structure.friction, base, SensorConfig::default());
    let tau = lagged_torque(record, rig.lag);
    let u = record.torque();
    let dt = record.dt();
    let mut out = vec![f64::NAN; record.len()];
    for s in segments {
        let mut c = config.clone();
        let applied = tau
            .get(s.start)
            .copied()
            .unwrap_or(u[s.start.saturating_sub(1)]);
        c.initial.angle = s.angle;
        c.initial.rate = s.rate;
        c.initial.actuator_torque = applied;
        c.initial.bristle = if structure.friction == FrictionKind::LuGre && rig.sigma0 > 0.0 {
            let level = rig.fc + (rig.fs - rig.fc) * (-(s.rate / rig.vs).powi(2)).exp();
            let level = if level.is_finite() { level.abs() } else { 0.0 };
            let balance = base.params.k * applied - rig.eta * s.angle.tanh() - rig.viscous * s.rate;
            balance.clamp(-level, level) / rig.sigma0
        } else {
            0.0
        };
        let mut plant = Plant::new(c)?;
        for k in s.start..s.end {
            out[k] = plant.angle();
            plant.step(u[k], dt[k]);
        }
    }
    Ok(out)
}

/// The fit's outcome.
#[derive(Debug, Clone, PartialEq)]
pub struct Fit {
    /// The estimate.
    pub rig: Rig,
    /// Standard error of each parameter (same order as [`Structure::names`]).
    pub std_errors: Vec<f64>,
    /// RMS of ŷ_k − y_k over the fitted samples (rad).
    pub residual_rms: f64,
    /// Simulations run.
    pub simulations: usize,
    /// Whether Levenberg-Marquardt met its convergence test (else it ran out of patience or
    /// found no better step).
    pub converged: bool,
    /// Why it stopped.
    pub termination: String,
}

/// What the residuals are computed from.
struct Context<'a> {
    record: &'a Record,
    base: &'a PlantConfig,
    structure: Structure,
    scale: Vec<f64>,
    fitted: Vec<usize>,
    segments: Vec<Segment>,
}

/// The least-squares problem handed to Levenberg-Marquardt.
struct Problem<'a> {
    ctx: Context<'a>,
    x: DVector<f64>,
    residuals: DVector<f64>,
    simulations: Cell<usize>,
    progress: &'a dyn Fn(usize, f64),
}

/// Residuals of the scaled parameters `x`.
fn residuals_of(x: &[f64], ctx: &Context) -> DVector<f64> {
    let p: Vec<f64> = x.iter().zip(&ctx.scale).map(|(x, s)| x * s).collect();
    let rig = Rig::from_slice(ctx.structure, &p);
    let y = ctx.record.angle();
    let fitted = &ctx.fitted;
    match simulate_segments(&rig, ctx.structure, ctx.base, ctx.record, &ctx.segments) {
        Ok(sim) => DVector::from_iterator(
            fitted.len(),
            fitted.iter().map(|&k| {
                let r = sim[k] - y[k];
                if r.is_finite() { r } else { FAILED_RESIDUAL }
            }),
        ),
        Err(_) => DVector::from_element(fitted.len(), FAILED_RESIDUAL),
    }
}

impl Problem<'_> {
    fn jacobian_matrix(&self) -> DMatrix<f64> {
        let (ctx, x0, r0) = (&self.ctx, &self.x, &self.residuals);
        let columns: Vec<DVector<f64>> = (0..x0.len())
            .into_par_iter()
            .map(|j| {
                let h = JACOBIAN_STEP * x0[j].abs().max(1e-3);
                let mut x = x0.clone();
                x[j] += h;
                let r = residuals_of(x.as_slice(), ctx);
                (r - r0) / h
            })
            .collect();
        self.simulations.set(self.simulations.get() + columns.len());
        DMatrix::from_columns(&columns)
    }
}

impl LeastSquaresProblem<f64, Dyn, Dyn> for Problem<'_> {
    type ResidualStorage = Owned<f64, Dyn>;
    type JacobianStorage = Owned<f64, Dyn, Dyn>;
    type ParameterStorage = Owned<f64, Dyn>;

    fn set_params(&mut self, x: &DVector<f64>) {
        self.x.copy_from(x);
        self.residuals = residuals_of(x.as_slice(), &self.ctx);
        self.simulations.set(self.simulations.get() + 1);
        let rms = self.residuals.norm() / (self.ctx.fitted.len() as f64).sqrt();
        (self.progress)(self.simulations.get(), rms);
    }

    fn params(&self) -> DVector<f64> {
        self.x.clone()
    }

    fn residuals(&self) -> Option<DVector<f64>> {
        Some(self.residuals.clone())
    }

    fn jacobian(&self) -> Option<DMatrix<f64>> {
        Some(self.jacobian_matrix())
    }
}

/// RMS of the output error of `rig`.
fn rms_of(rig: &Rig, ctx: &Context) -> f64 {
    let Ok(sim) = simulate_segments(rig, ctx.structure, ctx.base, ctx.record, &ctx.segments) else {
        return f64::INFINITY;
    };
    let y = ctx.record.angle();
    let sum: f64 = ctx.fitted.iter().map(|&k| (sim[k] - y[k]).powi(2)).sum();
    let rms = (sum / ctx.fitted.len() as f64).sqrt();
    if rms.is_finite() { rms } else { f64::INFINITY }
}

/// The candidate of `candidates` with the least output error (the first on ties).
fn best_of(candidates: Vec<Rig>, ctx: &Context) -> Rig {
    let costs: Vec<f64> = candidates.par_iter().map(|r| rms_of(r, ctx)).collect();
    let best = costs
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1))
        .map_or(0, |(i, _)| i);
    candidates[best]
}

/// Where Levenberg-Marquardt starts: the regression's rig, improved on coarse grids of what the
/// regression determines worst, one group after the other: the Stribeck curve (F_s / F_c, v_s),
/// the lag T, the bristle (σ0, σ1). The output error of the Stribeck curve has local minima
/// where F_c, B and a wide curve trade against each other; a start on the right side of them
/// converges. Returns the start and the simulations run.
fn grid_start(start: &Rig, ctx: &Context) -> (Rig, usize) {
    let mut best = *start;
    let mut runs = 0;
    let mut search = |candidates: Vec<Rig>, best: &mut Rig| {
        runs += candidates.len();
        *best = best_of(candidates, ctx);
    };
    if ctx.structure.friction.has_stribeck() {
        let mut c = vec![best];
        for r in [0.001, 0.1, 0.25, 0.5, 1.0] {
            for vs in [0.005, 0.01, 0.02, 0.05, 0.1, 0.2] {
                c.push(Rig {
                    fs: best.fc * (1.0 + r),
                    vs,
                    ..best
                });
            }
        }
        search(c, &mut best);
    }
    if ctx.structure.lag {
        let ts = ctx.record.ts();
        let c = [1.0, 3.0, 10.0, 30.0, 100.0]
            .map(|n| Rig {
                lag: Some(n * ts),
                ..best
            })
            .to_vec();
        search(c, &mut best);
    }
    if ctx.structure.friction == FrictionKind::LuGre {
        let mut c = Vec::new();
        for f0 in [0.1, 0.3, 1.0, 3.0, 10.0] {
            let sigma0 = best.sigma0 * f0;
            for z in [0.3, 1.0, 3.0] {
                let sigma1 = z * (sigma0 * best.j_e).sqrt();
                c.push(Rig {
                    sigma0,
                    sigma1,
                    ..best
                });
            }
        }
        search(c, &mut best);
    }
    (best, runs)
}

/// Levenberg-Marquardt on `ctx` from `start`: the fit, with its simulations (the final
/// Jacobian's included).
fn minimise(mut ctx: Context, start: &Rig, patience: usize, progress: &dyn Fn(usize, f64)) -> Fit {
    let structure = ctx.structure;
    let p0 = start.to_vec(structure);
    ctx.scale = p0
        .iter()
        .map(|p| if p.abs() > 0.0 { p.abs() } else { 1.0 })
        .collect();
    let n = p0.len();
    let mut problem = Problem {
        ctx,
        x: DVector::from_element(n, 1.0),
        residuals: DVector::zeros(0),
        simulations: Cell::new(0),
        progress,
    };
    problem.set_params(&DVector::from_element(n, 1.0));
    let (mut problem, report) = LevenbergMarquardt::new()
        .with_ftol(TOLERANCE)
        .with_xtol(TOLERANCE)
        .with_patience(patience.max(1))
        .minimize(problem);
    // The LM may end on a trial point: settle on its reported parameters.
    let x = problem.params();
    problem.set_params(&x);
    let m = problem.ctx.fitted.len();
    let rss = problem.residuals.norm_squared();
    let std_errors = standard_errors(&problem.jacobian_matrix(), rss, m, &problem.ctx.scale);
    let p: Vec<f64> = x
        .iter()
        .zip(&problem.ctx.scale)
        .map(|(x, s)| x * s)
        .collect();
    Fit {
        rig: Rig::from_slice(structure, &p),
        std_errors,
        residual_rms: (rss / m as f64).sqrt(),
        simulations: problem.simulations.get(),
        converged: report.termination.was_successful(),
        termination: format!("{:?}", report.termination),
    }
}

/// The samples of the residual: every `stride`-th recorded one, without the first `burn`
/// samples of every segment but the first (its start from a smoothed, noisy state is a
/// transient the model need not explain; fitting it would favour damping that hides it).
fn fitted_samples(record: &Record, segments: &[Segment], stride: usize, burn: usize) -> Vec<usize> {
    let mut out = Vec::new();
    for (i, s) in segments.iter().enumerate() {
        let from = if i == 0 {
            s.start
        } else {
            (s.start + burn).min(s.end)
        };
        out.extend((from..s.end).filter(|k| k % stride == 0 && record.angle()[*k].is_finite()));
    }
    out
}

/// Minimises the output error from `start`; `progress(simulations, rms)` after each residual.
///
/// First the grids of [`grid_start`] and Levenberg-Marquardt on one free run of the whole record
/// (the model from the record's initial rest under all its commands: no state is guessed, so
/// its optimum is unbiased). When that ends above `accept` (rad RMS; the noise floor) — a long
/// free run drifts, and a stick position off by a little stays off, so far from the optimum
/// its error has local minima — the same from shooting segments (each from the smoothed state
/// at its start, robust from a rough start), refined by a free run from there. The fit with
/// the least free-run error is kept.
pub fn fit(
    record: &Record,
    base: &PlantConfig,
    structure: Structure,
    start: &Rig,
    options: Options,
    accept: f64,
    progress: &dyn Fn(usize, f64),
) -> Fit {
    let stride = options.stride.max(1);
    let context = |segment: usize, burn: usize| {
        let segments = segments(record, &Options { segment, ..options });
        Context {
            record,
            base,
            structure,
            scale: Vec::new(),
            fitted: fitted_samples(record, &segments, stride, burn),
            segments,
        }
    };
    let (free_start, mut runs) = grid_start(start, &context(usize::MAX, 0));
    let at = runs;
    let mut fit = minimise(
        context(usize::MAX, 0),
        &free_start,
        options.patience,
        &|n, r| progress(at + n, r),
    );
    runs += fit.simulations;
    if fit.residual_rms > accept && options.segment < record.len() {
        let shooting = context(options.segment, options.segment / 5);
        let (start, grid) = grid_start(start, &shooting);
        runs += grid;
        let at = runs;
        let shot = minimise(shooting, &start, options.patience, &|n, r| {
            progress(at + n, r)
        });
        runs += shot.simulations;
        let at = runs;
        let refined = minimise(
            context(usize::MAX, 0),
            &shot.rig,
            options.patience,
            &|n, r| progress(at + n, r),
        );
        runs += refined.simulations;
        if refined.residual_rms < fit.residual_rms {
            fit = refined;
        }
    }
    fit.simulations = runs;
    fit
}

/// σ_i = s_i √(s² (JᵀJ)⁻¹_ii), s² = RSS / (m − n), in the parameters' units (NaN when the
/// normal matrix is singular: that parameter has no effect on the data).
fn standard_errors(j: &DMatrix<f64>, rss: f64, m: usize, scale: &[f64]) -> Vec<f64> {
    let n = j.ncols();
    let dof = m.saturating_sub(n).max(1) as f64;
    let s2 = rss / dof;
    match (j.transpose() * j).try_inverse() {
        Some(inv) => (0..n)
            .map(|i| scale[i] * (s2 * inv[(i, i)]).max(0.0).sqrt())
            .collect(),
        None => vec![f64::NAN; n],
    }
}
