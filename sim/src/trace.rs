//! The true state of the rig at t_k ([`Truth`]) and the decimated time series of every signal
//! ([`Trace`]), preallocated so that recording a row never allocates.

use sbw_controller::{ControlOutput, Reference};
use sbw_plant::Plant;

/// The true state of the rig at t_k, as the recorder needs it.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Truth {
    /// δ_f (rad).
    pub angle: f64,
    /// δ̇_f (rad/s).
    pub rate: f64,
    /// Sensor reading (rad).
    pub measured: f64,
    /// τ_fric (N·m).
    pub friction_torque: f64,
    /// τ_e = η tanh δ_f (N·m).
    pub self_aligning_torque: f64,
    /// τ_sm applied by the actuator (N·m).
    pub actuator_torque: f64,
    /// LuGre bristle z.
    pub bristle: f64,
    /// Active friction segment.
    pub segment: usize,
}

impl Truth {
    /// Reads the plant.
    #[inline]
    pub fn of(plant: &Plant) -> Self {
        Self {
            angle: plant.angle(),
            rate: plant.rate(),
            measured: plant.measure(),
            friction_torque: plant.friction_torque(),
            self_aligning_torque: plant.self_aligning_torque(),
            actuator_torque: plant.actuator_torque(),
            bristle: plant.bristle_state(),
            segment: plant.active_segment(),
        }
    }
}

/// Names of the fixed CSV columns; `theta_1..theta_M` follow `theta_norm`, then the rest.
const HEAD: [&str; 21] = [
    "t",
    "delta",
    "delta_meas",
    "delta_d",
    "delta_d_dot",
    "e",
    "e_hat1",
    "e_hat2",
    "y_tilde",
    "delta_hat",
    "rate",
    "tau_sm",
    "tau_applied",
    "tau_c",
    "tau_r",
    "tau_fric_hat",
    "zeta",
    "nussbaum",
    "varpi_hat",
    "sigma",
    "theta_norm",
];
const TAIL: [&str; 5] = [
    "tau_fric",
    "tau_e",
    "bristle_z",
    "segment",
    "projection_active",
];

/// A decimated time series of every signal, preallocated.
#[derive(Clone, Debug, PartialEq)]
pub struct Trace {
    columns: Vec<String>,
    data: Vec<f64>,
    width: usize,
}

impl Trace {
    pub(crate) fn new(theta_len: usize, rows: usize) -> Self {
        let mut columns: Vec<String> = HEAD.iter().map(|s| (*s).to_owned()).collect();
        columns.extend((1..=theta_len).map(|i| format!("theta_{i}")));
        columns.extend(TAIL.iter().map(|s| (*s).to_owned()));
        let width = columns.len();
        Self {
            columns,
            data: Vec::with_capacity(rows * width),
            width,
        }
    }

    /// Column names, in order.
    pub fn columns(&self) -> &[String] {
        &self.columns
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.data.len() / self.width
    }

    /// True without rows.
    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }

    /// Row `i`.
    pub fn row(&self, i: usize) -> &[f64] {
        &self.data[i * self.width..(i + 1) * self.width]
    }

    /// Values of the column `name` (allocates; for plots and tests).
    pub fn column(&self, name: &str) -> Option<Vec<f64>> {
        let j = self.columns.iter().position(|c| c == name)?;
        Some(self.data.chunks_exact(self.width).map(|r| r[j]).collect())
    }

    #[inline]
    pub(crate) fn push(
        &mut self,
        t: f64,
        truth: &Truth,
        r: &Reference,
        out: &ControlOutput,
        theta: &[f64],
    ) {
        let d = &out.diagnostics;
        // Capacity was reserved for every row; this never reallocates.
        self.data.extend_from_slice(&[
            t,
            truth.angle,
            truth.measured,
            r.delta_d,
            r.delta_d_dot,
            truth.angle - r.delta_d,
            d.e_hat[0],
            d.e_hat[1],
            d.y_tilde,
            r.delta_d + d.e_hat[0],
            truth.rate,
            out.tau_sm,
            truth.actuator_torque,
            d.tau_c,
            d.tau_r,
            d.tau_fric_hat,
            d.zeta,
            d.nussbaum,
            d.varpi_hat,
            d.sigma,
            d.theta_norm,
        ]);
        let want = self.width - HEAD.len() - TAIL.len();
        for i in 0..want {
            self.data.push(theta.get(i).copied().unwrap_or(f64::NAN));
        }
        self.data.extend_from_slice(&[
            truth.friction_torque,
            truth.self_aligning_torque,
            truth.bristle,
            truth.segment as f64,
            f64::from(u8::from(d.projection_active)),
        ]);
    }

    /// Writes the trace as CSV (header line, then one line per row; `{}` formatting of f64,
    /// which round-trips exactly).
    pub fn write_csv(&self, mut w: impl std::io::Write) -> std::io::Result<()> {
        writeln!(w, "{}", self.columns.join(","))?;
        let mut line = String::new();
        for row in self.data.chunks_exact(self.width) {
            line.clear();
            for (j, v) in row.iter().enumerate() {
                if j > 0 {
                    line.push(',');
                }
                line.push_str(&v.to_string());
            }
            writeln!(w, "{line}")?;
        }
        Ok(())
    }
}
