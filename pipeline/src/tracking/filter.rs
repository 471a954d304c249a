//! One degree of freedom: a linear Kalman filter on (position, velocity)
//! with a constant-velocity model whose process noise is a random
//! acceleration, built on `adskalman`'s predict and update. A heading filter
//! wraps its innovation and its position into (-π, π]. A robot's x and y
//! filters carry two such models, quiet and manoeuvring, mixed as an
//! interacting multiple model.
//!
//! Every step can be recorded (prior, posterior, transition) so that a
//! Rauch–Tung–Striebel pass can smooth the track afterwards; the transition
//! changes from step to step because frames do not arrive at a fixed rate,
//! which is why the backward pass is written here rather than taken from the
//! crate (its smoother assumes one fixed transition model).

use crate::TimeNs;
use adskalman::{CovarianceUpdateMethod, ObservationModel, StateAndCovariance, TransitionModelLinearNoControl};
use nalgebra::{Matrix1, Matrix1x2, Matrix2, Matrix2x1, U1, U2, Vector1, Vector2};

/// Seconds between two times, signed (state arithmetic, not display).
pub(crate) fn seconds_between(from: TimeNs, to: TimeNs) -> f64 {
    (to.0 - from.0) as f64 * 1e-9
}

pub use crate::geom::wrap_angle;

/// Constant velocity over `dt`, with white acceleration noise held over the step.
struct ConstantVelocity {
    f: Matrix2<f64>,
    ft: Matrix2<f64>,
    q: Matrix2<f64>,
}

impl ConstantVelocity {
    fn new(dt_s: f64, accel_sigma: f64) -> ConstantVelocity {
        let f = Matrix2::new(1.0, dt_s, 0.0, 1.0);
        let (dt2, s2) = (dt_s * dt_s, accel_sigma * accel_sigma);
        let q = Matrix2::new(dt2 * dt2 / 4.0, dt2 * dt_s / 2.0, dt2 * dt_s / 2.0, dt2) * s2;
        ConstantVelocity { f, ft: f.transpose(), q }
    }
}

impl TransitionModelLinearNoControl<f64, U2> for ConstantVelocity {
    fn F(&self) -> &Matrix2<f64> {
        &self.f
    }
    fn FT(&self) -> &Matrix2<f64> {
        &self.ft
    }
    fn Q(&self) -> &Matrix2<f64> {
        &self.q
    }
}

/// A direct measurement of the position.
struct PositionObservation {
    h: Matrix1x2<f64>,
    ht: Matrix2x1<f64>,
    r: Matrix1<f64>,
}

impl PositionObservation {
    fn new(sigma: f64) -> PositionObservation {
        let h = Matrix1x2::new(1.0, 0.0);
        PositionObservation { h, ht: h.transpose(), r: Matrix1::new(sigma * sigma) }
    }
}

impl ObservationModel<f64, U2, U1> for PositionObservation {
    fn H(&self) -> &Matrix1x2<f64> {
        &self.h
    }
    fn HT(&self) -> &Matrix2x1<f64> {
        &self.ht
    }
    fn R(&self) -> &Matrix1<f64> {
        &self.r
    }
}

/// One recorded filter step, for smoothing.
#[derive(Debug, Clone)]
pub(crate) struct AxisStep {
    pub time_ns: TimeNs,
    /// Transition from the previous step to this one.
    pub f: Matrix2<f64>,
    pub prior_x: Vector2<f64>,
    pub prior_p: Matrix2<f64>,
    pub post_x: Vector2<f64>,
    pub post_p: Matrix2<f64>,
}

/// A filter's state before a tentative step.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Snapshot {
    x: Vector2<f64>,
    p: Matrix2<f64>,
    modes: Option<Modes>,
    time_ns: TimeNs,
    steps: usize,
}

/// Two constant-velocity models of one axis, a quiet one (cruising or standing) and a manoeuvring one,
/// mixed as an interacting multiple model (Blom and Bar-Shalom 1988): the quiet model smooths hard
/// while the motion is steady, the manoeuvring one takes over within a frame or two of a change.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Modes {
    x: [Vector2<f64>; 2],
    p: [Matrix2<f64>; 2],
    /// Probability of each model (quiet, manoeuvring).
    mu: [f64; 2],
    quiet_accel_sigma: f64,
    /// Mean time spent in each model before switching, seconds.
    sojourn_s: [f64; 2],
}

impl Modes {
    /// The mixture of the models as one mean and covariance.
    fn combined(&self, wrap: bool) -> (Vector2<f64>, Matrix2<f64>) {
        let x0 = self.x[0];
        let mut mean = Vector2::zeros();
        for j in 0..2 {
            mean += self.mu[j] * (x0 + offset(self.x[j], x0, wrap));
        }
        let mut p = Matrix2::zeros();
        for j in 0..2 {
            let d = offset(x0 + offset(self.x[j], x0, wrap), mean, wrap);
            p += self.mu[j] * (self.p[j] + d * d.transpose());
        }
        if wrap {
            mean[0] = wrap_angle(mean[0]);
        }
        (mean, p.symmetric_part())
    }
}

/// `a - b`, the position the short way round for an angle.
fn offset(a: Vector2<f64>, b: Vector2<f64>, wrap: bool) -> Vector2<f64> {
    let mut d = a - b;
    if wrap {
        d[0] = wrap_angle(d[0]);
    }
    d
}

/// Log of the normal density of innovation `nu` with variance `s`.
fn log_likelihood(nu: f64, s: f64) -> f64 {
    -0.5 * (nu * nu / s + libm::log(std::f64::consts::TAU * s))
}

/// A filter step that could not be taken; the filter is left as it was.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FilterRejection {
    /// The measurement or its sigma was NaN or infinite.
    NonFinite,
    /// The update produced a non-finite or non-positive covariance.
    Degenerate,
}

/// A Kalman filter on one degree of freedom: position and velocity.
#[derive(Debug, Clone)]
pub struct AxisFilter {
    x: Vector2<f64>,
    p: Matrix2<f64>,
    time_ns: TimeNs,
    wrap: bool,
    modes: Option<Modes>,
    history: Option<Vec<AxisStep>>,
    /// The chance of each model staying over the last step's length (by its bits): frames come at a
    /// steady rate, so most steps ask for the very same two exponentials.
    stay_of: Option<(u64, [f64; 2])>,
}

impl AxisFilter {
    /// A filter at `position` and `velocity` at `time_ns` with the given one-sigma uncertainties;
    /// `wrap` makes it an angle filter.
    pub fn new(
        time_ns: TimeNs,
        position: f64,
        velocity: f64,
        position_sigma: f64,
        velocity_sigma: f64,
        wrap: bool,
    ) -> AxisFilter {
        let position = if wrap { wrap_angle(position) } else { position };
        AxisFilter {
            x: Vector2::new(position, velocity),
            p: Matrix2::new(position_sigma * position_sigma, 0.0, 0.0, velocity_sigma * velocity_sigma),
            time_ns,
            wrap,
            modes: None,
            history: None,
            stay_of: None,
        }
    }

    /// Makes this a two-model filter: besides the constant-velocity model with the acceleration noise given
    /// to each step, a quiet one with `quiet_accel_sigma`; each kept for `sojourn_s` seconds on average
    /// (quiet, manoeuvring) before the motion switches. It starts manoeuvring.
    pub fn with_quiet_mode(mut self, quiet_accel_sigma: f64, sojourn_s: [f64; 2]) -> AxisFilter {
        let valid = quiet_accel_sigma.is_finite() && quiet_accel_sigma >= 0.0 && sojourn_s.iter().all(|s| *s > 0.0);
        if valid {
            self.modes = Some(Modes { x: [self.x; 2], p: [self.p; 2], mu: [0.0, 1.0], quiet_accel_sigma, sojourn_s });
        }
        self
    }

    /// Probability that the motion is in the quiet model (0 for a one-model filter).
    pub fn quiet_probability(&self) -> f64 {
        self.modes.map_or(0.0, |m| m.mu[0])
    }

    /// Keeps every step from now on, for [`crate::tracking::smooth_detections`].
    pub(crate) fn record(&mut self) {
        let first = AxisStep {
            time_ns: self.time_ns,
            f: Matrix2::identity(),
            prior_x: self.x,
            prior_p: self.p,
            post_x: self.x,
            post_p: self.p,
        };
        self.history = Some(vec![first]);
    }

    pub(crate) fn take_history(&mut self) -> Vec<AxisStep> {
        self.history.take().unwrap_or_default()
    }

    /// The state to go back to if a tentative step is refused.
    pub(crate) fn snapshot(&self) -> Snapshot {
        Snapshot {
            x: self.x,
            p: self.p,
            modes: self.modes,
            time_ns: self.time_ns,
            steps: self.history.as_ref().map_or(0, Vec::len),
        }
    }

    /// Back to `snapshot`, forgetting the steps recorded since.
    pub(crate) fn restore(&mut self, snapshot: Snapshot) {
        self.x = snapshot.x;
        self.p = snapshot.p;
        self.modes = snapshot.modes;
        self.time_ns = snapshot.time_ns;
        if let Some(h) = &mut self.history {
            h.truncate(snapshot.steps);
        }
    }

    /// Time of the estimate (the capture time of the last measurement).
    pub fn time_ns(&self) -> TimeNs {
        self.time_ns
    }

    /// Position estimate.
    pub fn position(&self) -> f64 {
        self.x[0]
    }

    /// Velocity estimate, per second.
    pub fn velocity(&self) -> f64 {
        self.x[1]
    }

    /// One-sigma position uncertainty.
    pub fn position_sigma(&self) -> f64 {
        libm::sqrt(self.p[(0, 0)].max(0.0))
    }

    /// One-sigma velocity uncertainty.
    pub fn velocity_sigma(&self) -> f64 {
        libm::sqrt(self.p[(1, 1)].max(0.0))
    }

    /// The estimate carried to `time_ns` by the constant-velocity model, without changing the filter:
    /// (position, velocity, position variance).
    pub fn predicted(&self, time_ns: TimeNs, accel_sigma: f64) -> (f64, f64, f64) {
        let model = ConstantVelocity::new(seconds_between(self.time_ns, time_ns), accel_sigma);
        let prior = model.predict(&StateAndCovariance::new(self.x, self.p));
        let pos = if self.wrap { wrap_angle(prior.state()[0]) } else { prior.state()[0] };
        (pos, prior.state()[1], prior.covariance()[(0, 0)])
    }

    /// Innovation (measurement minus prediction, wrapped for angles) and its variance, for a
    /// measurement `z` with one-sigma `sigma` at `time_ns`.
    pub fn innovation(&self, time_ns: TimeNs, accel_sigma: f64, z: f64, sigma: f64) -> (f64, f64) {
        let (pos, _, var) = self.predicted(time_ns, accel_sigma);
        let nu = if self.wrap { wrap_angle(z - pos) } else { z - pos };
        (nu, var + sigma * sigma)
    }

    /// Carries the filter to `time_ns` (a prior), shifted by a known control effect
    /// (`d_position`, `d_velocity`) such as the ball's friction.
    pub fn predict_to(&mut self, time_ns: TimeNs, accel_sigma: f64, d_position: f64, d_velocity: f64) {
        let shift = Vector2::new(d_position, d_velocity);
        self.predict_modes(time_ns, None, accel_sigma, [shift; 2]);
    }

    /// Carries the filter to `time_ns` with a robot's own command as the control input of the quiet
    /// model, which becomes the robot doing as it was told: shifted by the commanded effect
    /// (`d_position`, `d_velocity`), with `commanded_accel_sigma` for what the firmware and the
    /// wheels make of it. The manoeuvring model keeps plain constant velocity with `accel_sigma`, so a
    /// robot that does not do as told (blocked, bumped) is followed by it. A one-model filter takes
    /// the command with `commanded_accel_sigma`.
    pub fn predict_commanded(
        &mut self,
        time_ns: TimeNs,
        accel_sigma: f64,
        commanded_accel_sigma: f64,
        d_position: f64,
        d_velocity: f64,
    ) {
        let shift = Vector2::new(d_position, d_velocity);
        if self.modes.is_some() {
            self.predict_modes(time_ns, Some(commanded_accel_sigma), accel_sigma, [shift, Vector2::zeros()]);
        } else {
            self.predict_modes(time_ns, None, commanded_accel_sigma, [shift; 2]);
        }
    }

    /// The prediction step: the quiet model's acceleration sigma (`None`: its own), the manoeuvring
    /// one's, and each model's control shift (quiet, manoeuvring); a one-model filter takes the
    /// manoeuvring sigma and the second shift.
    fn predict_modes(
        &mut self,
        time_ns: TimeNs,
        quiet_sigma: Option<f64>,
        accel_sigma: f64,
        shifts: [Vector2<f64>; 2],
    ) {
        let dt = seconds_between(self.time_ns, time_ns);
        let model = ConstantVelocity::new(dt, accel_sigma);
        let (x, p, modes) = match self.modes {
            None => {
                let prior = model.predict(&StateAndCovariance::new(self.x, self.p));
                (prior.state() + shifts[1], *prior.covariance(), None)
            }
            Some(m) => {
                let sigmas = [quiet_sigma.unwrap_or(m.quiet_accel_sigma), accel_sigma];
                let dt_pos = dt.max(0.0);
                let stay = match self.stay_of {
                    Some((bits, stay)) if bits == dt_pos.to_bits() => stay,
                    _ => {
                        let stay = [libm::exp(-dt_pos / m.sojourn_s[0]), libm::exp(-dt_pos / m.sojourn_s[1])];
                        self.stay_of = Some((dt_pos.to_bits(), stay));
                        stay
                    }
                };
                let m = self.mix_and_predict(m, dt, stay, sigmas, shifts);
                let (x, p) = m.combined(self.wrap);
                (x, p, Some(m))
            }
        };
        let mut x = x;
        if self.wrap {
            x[0] = wrap_angle(x[0]);
        }
        let finite = x.iter().chain(p.iter()).all(|v| v.is_finite())
            && modes.is_none_or(|m| {
                m.mu.iter().chain(m.x.iter().flatten()).chain(m.p.iter().flatten()).all(|v| v.is_finite())
            });
        if finite {
            self.x = x;
            self.p = p;
            self.modes = modes;
            self.time_ns = time_ns;
            if let Some(h) = &mut self.history {
                h.push(AxisStep {
                    time_ns,
                    f: model.f,
                    prior_x: self.x,
                    prior_p: self.p,
                    post_x: self.x,
                    post_p: self.p,
                });
            }
        }
    }

    /// The IMM's interaction and prediction: each model starts from the mixture of both weighted by the
    /// chance of having switched into it over `dt_s`, then is carried by its own process noise.
    /// `stay` is each model's chance of lasting the step.
    fn mix_and_predict(
        &self,
        m: Modes,
        dt_s: f64,
        stay: [f64; 2],
        sigmas: [f64; 2],
        shifts: [Vector2<f64>; 2],
    ) -> Modes {
        // switch[i][j]: from model i to model j.
        let switch = [[stay[0], 1.0 - stay[0]], [1.0 - stay[1], stay[1]]];
        let mut out = m;
        for (j, (sigma, shift)) in sigmas.into_iter().zip(shifts).enumerate() {
            let into_j = [switch[0][j] * m.mu[0], switch[1][j] * m.mu[1]];
            let c = into_j[0] + into_j[1];
            let w = if c > 0.0 { [into_j[0] / c, into_j[1] / c] } else { [0.5, 0.5] };
            let (x0, p0) = Modes { mu: w, ..m }.combined(self.wrap);
            let prior = ConstantVelocity::new(dt_s, sigma).predict(&StateAndCovariance::new(x0, p0));
            out.x[j] = prior.state() + shift;
            out.p[j] = *prior.covariance();
            out.mu[j] = c;
        }
        let total = out.mu[0] + out.mu[1];
        out.mu = if total > 0.0 { [out.mu[0] / total, out.mu[1] / total] } else { [0.5, 0.5] };
        out
    }

    /// Adds variance to the velocity (a kick or a collision: the model no longer holds).
    pub fn loosen_velocity(&mut self, velocity_sigma: f64) {
        if velocity_sigma.is_finite() {
            self.p[(1, 1)] += velocity_sigma * velocity_sigma;
            if let Some(m) = &mut self.modes {
                for p in &mut m.p {
                    p[(1, 1)] += velocity_sigma * velocity_sigma;
                }
            }
            if let Some(step) = self.history.as_mut().and_then(|h| h.last_mut()) {
                step.prior_p = self.p;
                step.post_p = self.p;
            }
        }
    }

    /// Updates the filter (already carried to the measurement's time) with position `z` of one-sigma `sigma`.
    pub fn update(&mut self, z: f64, sigma: f64) -> Result<(), FilterRejection> {
        if !z.is_finite() || !sigma.is_finite() || sigma <= 0.0 {
            return Err(FilterRejection::NonFinite);
        }
        let (mut x, p, modes) = match self.modes {
            None => {
                let (x, p) = self.updated(self.x, self.p, z, sigma)?;
                (x, p, None)
            }
            Some(m) => {
                let mut out = m;
                let mut log_l = [0.0; 2];
                for (j, l) in log_l.iter_mut().enumerate() {
                    let nu = if self.wrap { wrap_angle(z - m.x[j][0]) } else { z - m.x[j][0] };
                    *l = log_likelihood(nu, m.p[j][(0, 0)].max(0.0) + sigma * sigma);
                    (out.x[j], out.p[j]) = self.updated(m.x[j], m.p[j], z, sigma)?;
                }
                // Bayes on the model probabilities, in logs so that a far measurement does not underflow both.
                let top = log_l[0].max(log_l[1]);
                let w = [m.mu[0] * libm::exp(log_l[0] - top), m.mu[1] * libm::exp(log_l[1] - top)];
                let total = w[0] + w[1];
                if !(total.is_finite() && total > 0.0) {
                    return Err(FilterRejection::Degenerate);
                }
                out.mu = [w[0] / total, w[1] / total];
                let (x, p) = out.combined(self.wrap);
                (x, p, Some(out))
            }
        };
        if !x.iter().chain(p.iter()).all(|v| v.is_finite()) || p[(0, 0)] < 0.0 || p[(1, 1)] < 0.0 {
            return Err(FilterRejection::Degenerate);
        }
        if self.wrap {
            x[0] = wrap_angle(x[0]);
        }
        self.x = x;
        self.p = p;
        self.modes = modes;
        if let Some(step) = self.history.as_mut().and_then(|h| h.last_mut()) {
            step.post_x = x;
            step.post_p = p;
        }
        Ok(())
    }

    /// One Kalman update of (`x`, `p`) with position `z`.
    fn updated(
        &self,
        x: Vector2<f64>,
        p: Matrix2<f64>,
        z: f64,
        sigma: f64,
    ) -> Result<(Vector2<f64>, Matrix2<f64>), FilterRejection> {
        // An angle is unwrapped next to the prediction, so the innovation the crate forms is the short way round.
        let z = if self.wrap { x[0] + wrap_angle(z - x[0]) } else { z };
        let post = PositionObservation::new(sigma)
            .update(&StateAndCovariance::new(x, p), &Vector1::new(z), CovarianceUpdateMethod::JosephForm)
            .map_err(|_| FilterRejection::Degenerate)?;
        let (x, p) = (*post.state(), post.covariance().symmetric_part());
        if !x.iter().chain(p.iter()).all(|v| v.is_finite()) || p[(0, 0)] < 0.0 || p[(1, 1)] < 0.0 {
            return Err(FilterRejection::Degenerate);
        }
        Ok((x, p))
    }
}

/// The Rauch–Tung–Striebel backward pass over one axis's recorded steps:
/// the smoothed (state, covariance) at every step, in time order.
pub(crate) fn smooth_axis(steps: &[AxisStep], wrap: bool) -> Vec<(Vector2<f64>, Matrix2<f64>)> {
    let n = steps.len();
    let mut out: Vec<(Vector2<f64>, Matrix2<f64>)> = steps.iter().map(|s| (s.post_x, s.post_p)).collect();
    if n < 2 {
        return out;
    }
    for k in (0..n - 1).rev() {
        let next = &steps[k + 1];
        let Some(prior_inv) = next.prior_p.try_inverse() else { continue };
        let gain = steps[k].post_p * next.f.transpose() * prior_inv;
        let mut residual = out[k + 1].0 - next.prior_x;
        if wrap {
            residual[0] = wrap_angle(residual[0]);
        }
        let mut x = steps[k].post_x + gain * residual;
        let p = steps[k].post_p + gain * (out[k + 1].1 - next.prior_p) * gain.transpose();
        if wrap {
            x[0] = wrap_angle(x[0]);
        }
        if x.iter().chain(p.iter()).all(|v| v.is_finite()) {
            out[k] = (x, p.symmetric_part());
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::SeededRng;
    use proptest::prelude::*;
    use std::f64::consts::PI;

    const FRAME: TimeNs = TimeNs(16_666_667);

    /// Converges on a constant velocity from noisy positions: position and velocity errors end small.
    #[test]
    fn converges_on_constant_velocity() {
        let mut rng = SeededRng::new(1, 0);
        let mut f = AxisFilter::new(TimeNs::ZERO, 0.0, 0.0, 100.0, 2000.0, false);
        let mut t = TimeNs::ZERO;
        for k in 1..240 {
            t = t + FRAME;
            let truth = 1200.0 * t.as_secs_f64();
            f.predict_to(t, 1000.0, 0.0, 0.0);
            f.update(truth + rng.gaussian(1.3), 1.3).unwrap();
            if k > 120 {
                assert!((f.position() - truth).abs() < 4.0, "position {} vs {truth}", f.position());
                assert!((f.velocity() - 1200.0).abs() < 100.0, "velocity {}", f.velocity());
            }
        }
    }

    /// A heading that turns through ±π stays continuous: the filter never swings the long way round.
    #[test]
    fn heading_wraps_around_pi() {
        let mut f = AxisFilter::new(TimeNs::ZERO, 3.0, 2.0, 0.01, 0.1, true);
        let mut t = TimeNs::ZERO;
        for _ in 0..120 {
            t = t + FRAME;
            let truth = wrap_angle(3.0 + 2.0 * t.as_secs_f64());
            f.predict_to(t, 5.0, 0.0, 0.0);
            f.update(truth, 0.01).unwrap();
            assert!(wrap_angle(f.position() - truth).abs() < 0.02, "{} vs {truth}", f.position());
            assert!(f.position() > -PI && f.position() <= PI);
            assert!((f.velocity() - 2.0).abs() < 0.5, "turn rate {}", f.velocity());
        }
    }

    /// The two-model filter smooths a steady robot harder than the one-model filter, and after a sudden
    /// acceleration its quiet probability falls and it follows within a few frames.
    #[test]
    fn quiet_mode_smooths_steady_motion_and_yields_to_a_manoeuvre() {
        let mut rng = SeededRng::new(7, 0);
        let one = AxisFilter::new(TimeNs::ZERO, 0.0, 500.0, 1.3, 100.0, false);
        let two = one.clone().with_quiet_mode(200.0, [0.5, 0.2]);
        let (mut one, mut two) = (one, two);
        let (mut err_one, mut err_two) = (0.0, 0.0);
        let mut t = TimeNs::ZERO;
        for k in 1..=300 {
            t = t + FRAME;
            let s = t.as_secs_f64();
            // Steady at 500 mm/s for 3 s, then 3 m/s² of acceleration.
            let truth = if s <= 3.0 { 500.0 * s } else { 1500.0 + 500.0 * (s - 3.0) + 1500.0 * (s - 3.0).powi(2) };
            let z = truth + rng.gaussian(1.3);
            for f in [&mut one, &mut two] {
                f.predict_to(t, 4000.0, 0.0, 0.0);
                f.update(z, 1.3).unwrap();
            }
            if (60..180).contains(&k) {
                err_one += (one.position() - truth).powi(2);
                err_two += (two.position() - truth).powi(2);
                assert!(two.quiet_probability() > 0.5, "steady at frame {k}: {}", two.quiet_probability());
            }
            if k > 190 {
                assert!(two.quiet_probability() < 0.5, "accelerating at frame {k}");
                assert!((two.position() - truth).abs() < 5.0, "frame {k}: {} vs {truth}", two.position());
            }
        }
        assert!(err_two < 0.7 * err_one, "two-model {err_two} vs one-model {err_one}");
    }

    /// A NaN or infinite measurement is refused and leaves the filter as it was.
    #[test]
    fn nan_measurement_never_poisons() {
        let mut f = AxisFilter::new(TimeNs::ZERO, 10.0, 1.0, 1.0, 1.0, false);
        f.predict_to(FRAME, 100.0, 0.0, 0.0);
        let before = (f.position(), f.velocity(), f.position_sigma());
        assert_eq!(f.update(f64::NAN, 1.0), Err(FilterRejection::NonFinite));
        assert_eq!(f.update(f64::INFINITY, 1.0), Err(FilterRejection::NonFinite));
        assert_eq!(f.update(1.0, f64::NAN), Err(FilterRejection::NonFinite));
        assert_eq!(before, (f.position(), f.velocity(), f.position_sigma()));
        f.predict_to(TimeNs(i64::MAX), f64::NAN, 0.0, 0.0);
        assert!(f.position().is_finite() && f.position_sigma().is_finite());
    }

    /// The smoother's estimates are closer to the truth than the forward filter's.
    #[test]
    fn smoothing_beats_filtering() {
        let mut rng = SeededRng::new(3, 0);
        let mut f = AxisFilter::new(TimeNs::ZERO, 0.0, 0.0, 100.0, 2000.0, false);
        f.record();
        let (mut t, mut filtered_sq) = (TimeNs::ZERO, 0.0);
        let mut truths = vec![0.0];
        for _ in 1..200 {
            t = t + FRAME;
            let truth = 500.0 * t.as_secs_f64() + 300.0 * libm::sin(3.0 * t.as_secs_f64());
            f.predict_to(t, 3000.0, 0.0, 0.0);
            f.update(truth + rng.gaussian(2.0), 2.0).unwrap();
            filtered_sq += (f.position() - truth).powi(2);
            truths.push(truth);
        }
        let smoothed = smooth_axis(&f.take_history(), false);
        let smoothed_sq: f64 = smoothed.iter().zip(&truths).skip(1).map(|(s, t)| (s.0[0] - t).powi(2)).sum();
        assert!(smoothed_sq < 0.7 * filtered_sq, "smoothed {smoothed_sq} vs filtered {filtered_sq}");
    }

    proptest! {
        /// Whatever finite or non-finite numbers arrive, the state stays finite and the variance non-negative.
        #[test]
        fn never_poisoned(zs in proptest::collection::vec(prop_oneof![any::<f64>(), -1e4..1e4f64], 1..40),
                          gaps in proptest::collection::vec(0i64..200_000_000, 40)) {
            let mut f = AxisFilter::new(TimeNs::ZERO, 0.0, 0.0, 10.0, 100.0, true);
            let mut t = TimeNs::ZERO;
            for (z, gap) in zs.iter().zip(&gaps) {
                t = t + TimeNs(*gap);
                let mut g = f.clone();
                g.predict_to(t, 10.0, 0.0, 0.0);
                if g.update(*z, 0.01).is_ok() {
                    f = g;
                }
                prop_assert!(f.position().is_finite() && f.velocity().is_finite());
                prop_assert!(f.position_sigma().is_finite());
                prop_assert!(f.position() > -PI - 1e-12 && f.position() <= PI + 1e-12);
            }
        }

        /// The two-model filter, fed anything (NaN, huge jumps, long gaps), keeps finite estimates and mode
        /// probabilities that sum to one; its combined variance is never below the smaller model's.
        #[test]
        fn two_model_filter_stays_a_distribution(
            zs in proptest::collection::vec(prop_oneof![any::<f64>(), -1e5..1e5f64], 1..40),
            gaps in proptest::collection::vec(0i64..500_000_000, 40),
            quiet in 0.0..1000.0f64,
            wrap in any::<bool>(),
        ) {
            let mut f = AxisFilter::new(TimeNs::ZERO, 0.0, 0.0, 10.0, 100.0, wrap).with_quiet_mode(quiet, [0.5, 0.2]);
            let mut t = TimeNs::ZERO;
            for (z, gap) in zs.iter().zip(&gaps) {
                t = t + TimeNs(*gap);
                let mut g = f.clone();
                g.predict_to(t, 4000.0, 0.0, 0.0);
                if g.update(*z, 1.3).is_ok() {
                    f = g;
                }
                let m = f.modes.expect("two models");
                prop_assert!(f.position().is_finite() && f.velocity().is_finite() && f.position_sigma().is_finite());
                prop_assert!((m.mu[0] + m.mu[1] - 1.0).abs() < 1e-9 && m.mu.iter().all(|p| (0.0..=1.0).contains(p)));
                let smallest = m.p[0][(0, 0)].min(m.p[1][(0, 0)]);
                prop_assert!(f.p[(0, 0)] >= smallest * (1.0 - 1e-9));
            }
        }

        /// Wrapping keeps an angle's direction and lands in (-π, π].
        #[test]
        fn wrap_keeps_direction(a in -100.0..100.0f64) {
            let w = wrap_angle(a);
            prop_assert!(w > -PI && w <= PI);
            prop_assert!((libm::sin(w) - libm::sin(a)).abs() < 1e-9 && (libm::cos(w) - libm::cos(a)).abs() < 1e-9);
        }
    }
}
