//! The identification data: the measured angle y_k and the command u_k of every control period.

use crate::error::IdentifyError;

/// Fewest samples a record must hold.
pub const MIN_SAMPLES: usize = 200;

/// A recorded run at a fixed control period: sample k was measured at t_k = k·Ts, and the command
/// u_k that answered it was held over [t_k, t_{k+1}) (zero-order hold, as the rig applies it).
#[derive(Debug, Clone, PartialEq)]
pub struct Record {
    ts: f64,
    angle: Vec<f64>,
    torque: Vec<f64>,
    /// Time from sample k to sample k + 1 (s): Ts, unless [`Record::with_times`] says otherwise.
    dt: Vec<f64>,
}

impl Record {
    /// A record of `angle[k]` = y_k (rad; NaN where the sample was lost) and `torque[k]` = u_k
    /// (N·m, motor side; NaN where the command was lost: the previous one is held, as the rig
    /// holds it).
    pub fn new(ts: f64, angle: Vec<f64>, mut torque: Vec<f64>) -> Result<Self, IdentifyError> {
        if !(ts.is_finite() && ts > 0.0) {
            return Err(IdentifyError::Record(format!(
                "control period ts = {ts}: must be a positive number"
            )));
        }
        if angle.len() != torque.len() {
            return Err(IdentifyError::Record(format!(
                "{} angles but {} torques: one command per sample",
                angle.len(),
                torque.len()
            )));
        }
        let valid = angle.iter().filter(|y| y.is_finite()).count();
        if valid < MIN_SAMPLES {
            return Err(IdentifyError::Record(format!(
                "{valid} usable angle samples: at least {MIN_SAMPLES} needed"
            )));
        }
        let mut held = 0.0;
        for u in &mut torque {
            if u.is_finite() {
                held = *u;
            } else {
                *u = held;
            }
        }
        let dt = vec![ts; angle.len()];
        Ok(Self {
            ts,
            angle,
            torque,
            dt,
        })
    }

    /// The record with the instants `t[k]` (s) its samples were taken, for a rig on a clock
    /// whose periods are not all Ts (a late period slips the schedule: the samples after it are
    /// later than k·Ts). A step whose instants are missing, out of order or more than 10 Ts
    /// apart keeps Ts.
    pub fn with_times(mut self, t: &[f64]) -> Self {
        let max = 10.0 * self.ts;
        for (k, dt) in self.dt.iter_mut().enumerate() {
            if let (Some(a), Some(b)) = (t.get(k), t.get(k + 1)) {
                let d = b - a;
                if d.is_finite() && d > 0.0 && d <= max {
                    *dt = d;
                }
            }
        }
        self
    }

    /// Time from each sample to the next (s).
    pub fn dt(&self) -> &[f64] {
        &self.dt
    }

    /// The control period Ts (s).
    pub fn ts(&self) -> f64 {
        self.ts
    }

    /// y_k (rad), NaN where lost.
    pub fn angle(&self) -> &[f64] {
        &self.angle
    }

    /// u_k (N·m), lost commands replaced by the one held.
    pub fn torque(&self) -> &[f64] {
        &self.torque
    }

    /// The same record with each command acting `d` periods after its sample: u'_k = u_{k−d}
    /// (0 before the first). A rig on a clock applies a command when it arrives, and one that
    /// arrives after the rig's next step acts a period late: a dead time the lockstep model has
    /// not.
    pub fn delayed(&self, d: usize) -> Self {
        let n = self.torque.len();
        let torque = (0..n)
            .map(|k| if k >= d { self.torque[k - d] } else { 0.0 })
            .collect();
        Self {
            ts: self.ts,
            angle: self.angle.clone(),
            torque,
            dt: self.dt.clone(),
        }
    }

    /// Number of control periods.
    pub fn len(&self) -> usize {
        self.angle.len()
    }

    /// True when the record holds no sample (never, once built).
    pub fn is_empty(&self) -> bool {
        self.angle.is_empty()
    }

    /// Samples whose angle was recorded.
    pub fn valid(&self) -> usize {
        self.angle.iter().filter(|y| y.is_finite()).count()
    }

    /// The angle at rest before the run: the mean of the first `n` recorded angles (one reading
    /// alone carries its noise into every sample a simulation holds still).
    pub fn initial_angle(&self, n: usize) -> f64 {
        let first: Vec<f64> = self
            .angle
            .iter()
            .copied()
            .filter(|y| y.is_finite())
            .take(n.max(1))
            .collect();
        first.iter().sum::<f64>() / first.len().max(1) as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn refuses_short_mismatched_or_timeless_records() {
        let y = vec![0.0; 300];
        assert!(Record::new(0.0, y.clone(), y.clone()).is_err());
        assert!(Record::new(1e-3, y.clone(), vec![0.0; 299]).is_err());
        let e = Record::new(1e-3, vec![0.0; 10], vec![0.0; 10]).unwrap_err();
        assert!(e.to_string().contains("10 usable"), "{e}");
    }

    #[test]
    fn instants_give_the_steps_where_they_are_sound() {
        let t: Vec<f64> = (0..300)
            .map(|k| f64::from(k) * 1e-3 + if k >= 100 { 2e-3 } else { 0.0 })
            .collect();
        let r = Record::new(1e-3, vec![0.0; 300], vec![0.0; 300])
            .unwrap()
            .with_times(&t);
        assert!((r.dt()[99] - 3e-3).abs() < 1e-12);
        assert!((r.dt()[100] - 1e-3).abs() < 1e-12);
        assert_eq!(r.dt()[299], 1e-3);
        let back = r.clone().with_times(&[5.0, 4.0]);
        assert!((back.dt()[0] - 1e-3).abs() < 1e-12);
    }

    #[test]
    fn a_delay_shifts_the_commands() {
        let u: Vec<f64> = (0..300).map(f64::from).collect();
        let r = Record::new(1e-3, vec![0.0; 300], u).unwrap().delayed(2);
        assert_eq!(&r.torque()[..4], &[0.0, 0.0, 0.0, 1.0]);
        assert_eq!(r.len(), 300);
    }

    #[test]
    fn lost_commands_hold_the_previous_one() {
        let mut u = vec![1.0; 300];
        u[5] = f64::NAN;
        u[0] = f64::NAN;
        let r = Record::new(1e-3, vec![0.0; 300], u).unwrap();
        assert_eq!(r.torque()[0], 0.0);
        assert_eq!(r.torque()[5], 1.0);
    }
}
