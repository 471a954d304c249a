//! One degree of freedom: a linear Kalman filter on (position, velocity)
//! with a constant-velocity model whose process noise is a random
//! acceleration, built on `adskalman`'s predict and update. A heading filter
//! wraps its innovation and its position into (-π, π]. A robot's x and y
//! filters carry three models, quiet, ramping and manoeuvring, mixed as an
//! interacting multiple model; their states also hold the acceleration, which
//! the ramping model keeps (constant acceleration) and the others do not.
//!
//! Every step can be recorded (prior, posterior, transition) so that a
//! Rauch–Tung–Striebel pass can smooth the track afterwards; the transition
//! changes from step to step because frames do not arrive at a fixed rate,
//! which is why the backward pass is written here rather than taken from the
//! crate (its smoother assumes one fixed transition model).

use crate::TimeNs;
use adskalman::{CovarianceUpdateMethod, ObservationModel, StateAndCovariance, TransitionModelLinearNoControl};
use nalgebra::allocator::Allocator;
use nalgebra::{
    DefaultAllocator, DimName, Matrix1, Matrix2, Matrix3, OMatrix, OVector, U1, U2, U3, Vector1, Vector2, Vector3,
};

/// Seconds between two times, signed (state arithmetic, not display).
pub(crate) fn seconds_between(from: TimeNs, to: TimeNs) -> f64 {
    (to.0 - from.0) as f64 * 1e-9
}

pub use crate::geom::wrap_angle;

/// A linear motion model over one step: transition and process noise.
struct LinearMotion<D: DimName>
where
    DefaultAllocator: Allocator<D, D>,
{
    f: OMatrix<f64, D, D>,
    ft: OMatrix<f64, D, D>,
    q: OMatrix<f64, D, D>,
}

impl<D: DimName> LinearMotion<D>
where
    DefaultAllocator: Allocator<D, D>,
{
    fn new(f: OMatrix<f64, D, D>, q: OMatrix<f64, D, D>) -> LinearMotion<D> {
        LinearMotion { ft: f.transpose(), f, q }
    }
}

/// Constant velocity over `dt`, with white acceleration noise held over the step.
fn constant_velocity(dt_s: f64, accel_sigma: f64) -> LinearMotion<U2> {
    let f = Matrix2::new(1.0, dt_s, 0.0, 1.0);
    let (dt2, s2) = (dt_s * dt_s, accel_sigma * accel_sigma);
    LinearMotion::new(f, Matrix2::new(dt2 * dt2 / 4.0, dt2 * dt_s / 2.0, dt2 * dt_s / 2.0, dt2) * s2)
}

/// [`constant_velocity`] on (position, velocity, acceleration): whatever acceleration the state held
/// is dropped for one unknown, of spread `unknown_accel_sigma`, so a model of steady motion can be
/// mixed with one that ramps.
fn constant_velocity_dropping_acceleration(dt_s: f64, accel_sigma: f64, unknown_accel_sigma: f64) -> LinearMotion<U3> {
    let cv = constant_velocity(dt_s, accel_sigma);
    let mut f = Matrix3::zeros();
    let mut q = Matrix3::zeros();
    f.fixed_view_mut::<2, 2>(0, 0).copy_from(&cv.f);
    q.fixed_view_mut::<2, 2>(0, 0).copy_from(&cv.q);
    q[(2, 2)] = unknown_accel_sigma * unknown_accel_sigma;
    LinearMotion::new(f, q)
}

/// Constant acceleration over `dt`, with white jerk noise held over the step.
fn constant_acceleration(dt_s: f64, jerk_sigma: f64) -> LinearMotion<U3> {
    let dt2 = dt_s * dt_s;
    let f = Matrix3::new(1.0, dt_s, dt2 / 2.0, 0.0, 1.0, dt_s, 0.0, 0.0, 1.0);
    let g = Vector3::new(dt2 * dt_s / 6.0, dt2 / 2.0, dt_s);
    LinearMotion::new(f, g * g.transpose() * (jerk_sigma * jerk_sigma))
}

impl<D: DimName> TransitionModelLinearNoControl<f64, D> for LinearMotion<D>
where
    DefaultAllocator: Allocator<D, D> + Allocator<D>,
{
    fn F(&self) -> &OMatrix<f64, D, D> {
        &self.f
    }
    fn FT(&self) -> &OMatrix<f64, D, D> {
        &self.ft
    }
    fn Q(&self) -> &OMatrix<f64, D, D> {
        &self.q
    }
}

/// A direct measurement of the position, the state's first component.
struct PositionObservation<D: DimName>
where
    DefaultAllocator: Allocator<U1, D> + Allocator<D, U1>,
{
    h: OMatrix<f64, U1, D>,
    ht: OMatrix<f64, D, U1>,
    r: Matrix1<f64>,
}

impl<D: DimName> PositionObservation<D>
where
    DefaultAllocator: Allocator<U1, D> + Allocator<D, U1>,
{
    fn new(sigma: f64) -> PositionObservation<D> {
        let mut h = OMatrix::<f64, U1, D>::zeros();
        h[0] = 1.0;
        PositionObservation { ht: h.transpose(), h, r: Matrix1::new(sigma * sigma) }
    }
}

impl<D: DimName> ObservationModel<f64, D, U1> for PositionObservation<D>
where
    DefaultAllocator:
        Allocator<D, D> + Allocator<D> + Allocator<U1, D> + Allocator<D, U1> + Allocator<U1, U1> + Allocator<U1>,
{
    fn H(&self) -> &OMatrix<f64, U1, D> {
        &self.h
    }
    fn HT(&self) -> &OMatrix<f64, D, U1> {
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

/// The models of a robot axis's mixture.
const MODELS: usize = 3;
/// Standing or cruising: constant velocity with little process noise.
const QUIET: usize = 0;
/// Speeding up or slowing down steadily: constant acceleration with little jerk.
const RAMP: usize = 1;
/// Anything else (a start, a stop, a turn): constant velocity with much process noise.
const MANOEUVRE: usize = 2;

/// How a robot axis's models are set up: see [`AxisFilter::with_modes`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModeSetup {
    /// Acceleration noise of the quiet model, per second squared.
    pub quiet_accel_sigma: f64,
    /// Jerk noise of the ramping model, per second cubed; negative for no ramping model.
    pub ramp_jerk_sigma: f64,
    /// How unsure of the acceleration the steady models are, per second squared: they do not use it, but
    /// the ramping model starts from their mixture, and with none it could never learn a ramp that
    /// began while they held the motion.
    pub unknown_accel_sigma: f64,
    /// Mean time spent in each model (quiet, ramping, manoeuvring) before switching, seconds.
    pub sojourn_s: [f64; MODELS],
}

/// The models of one axis, mixed as an interacting multiple model (Blom and Bar-Shalom 1988): the
/// quiet model smooths hard while the motion is steady, the ramping one while it speeds up or slows
/// down at a steady rate, the manoeuvring one takes over within a frame or two of a change.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Modes {
    /// Each model's (position, velocity, acceleration).
    x: [Vector3<f64>; MODELS],
    p: [Matrix3<f64>; MODELS],
    /// Probability of each model.
    mu: [f64; MODELS],
    setup: ModeSetup,
}

/// `switch[i][j]`: the chance of going from model `i` to model `j` over a step.
type Switch = [[f64; MODELS]; MODELS];

/// How many step lengths' switching chances a filter keeps.
const SWITCH_MEMORY: usize = 4;

impl Modes {
    fn ramps(&self) -> bool {
        self.setup.ramp_jerk_sigma >= 0.0
    }

    /// The switching chances over a step of `dt_s`: each model lasts it as its sojourn says, and one
    /// left goes to each other model alike (never to a ramping model switched off).
    fn switching(&self, dt_s: f64) -> Switch {
        let enabled = [true, self.ramps(), true];
        let stay = self.setup.sojourn_s.map(|s| libm::exp(-dt_s / s));
        let mut switch = [[0.0; MODELS]; MODELS];
        for (i, row) in switch.iter_mut().enumerate() {
            let others = (0..MODELS).filter(|&j| j != i && enabled[j]).count() as f64;
            for (j, chance) in row.iter_mut().enumerate() {
                *chance = if i == j {
                    stay[i]
                } else if enabled[j] {
                    (1.0 - stay[i]) / others
                } else {
                    0.0
                };
            }
        }
        switch
    }

    /// The models' mixture under weights `w` as one mean and covariance.
    fn mixture(&self, w: &[f64; MODELS], wrap: bool) -> (Vector3<f64>, Matrix3<f64>) {
        mixture(&self.x, &self.p, w, wrap)
    }

    /// [`Modes::mixture`] (not of an angle) for position and velocity alone.
    fn position_and_velocity_mixture(&self, w: &[f64; MODELS]) -> (Vector2<f64>, Matrix2<f64>) {
        position_and_velocity_mixture(&self.x, &self.p, w)
    }
}

/// Each model's (position, velocity, acceleration) and covariance: a step works on these apart from
/// the [`Modes`] it came from and writes them back model by model once all is well, as a copy of the
/// whole mixture (some 400 bytes, for every axis of every detection) would cost more than the sums.
type ModelStates = ([Vector3<f64>; MODELS], [Matrix3<f64>; MODELS]);

/// The models' mixture under weights `w` as one mean and covariance.
fn mixture(
    xs: &[Vector3<f64>; MODELS],
    ps: &[Matrix3<f64>; MODELS],
    w: &[f64; MODELS],
    wrap: bool,
) -> (Vector3<f64>, Matrix3<f64>) {
    if !wrap {
        // The same sums without the detour through the first model's state, which only an angle needs.
        let mut mean = Vector3::zeros();
        for (wj, xj) in w.iter().zip(xs) {
            mean += *wj * xj;
        }
        let mut p = Matrix3::zeros();
        for ((wj, xj), pj) in w.iter().zip(xs).zip(ps) {
            let d = xj - mean;
            p += *wj * (pj + d * d.transpose());
        }
        return (mean, p.symmetric_part());
    }
    let x0 = xs[0];
    let mut mean = Vector3::zeros();
    for (wj, xj) in w.iter().zip(xs) {
        mean += *wj * (x0 + offset(*xj, x0, wrap));
    }
    let mut p = Matrix3::zeros();
    for ((wj, xj), pj) in w.iter().zip(xs).zip(ps) {
        let d = offset(x0 + offset(*xj, x0, wrap), mean, wrap);
        p += *wj * (pj + d * d.transpose());
    }
    if wrap {
        mean[0] = wrap_angle(mean[0]);
    }
    (mean, p.symmetric_part())
}

/// The mixture of the models under their probabilities `mu` as one (position, velocity) and covariance.
fn combined(
    xs: &[Vector3<f64>; MODELS],
    ps: &[Matrix3<f64>; MODELS],
    mu: &[f64; MODELS],
    wrap: bool,
) -> (Vector2<f64>, Matrix2<f64>) {
    if wrap {
        let (x, p) = mixture(xs, ps, mu, wrap);
        return (x.fixed_rows::<2>(0).into_owned(), p.fixed_view::<2, 2>(0, 0).into_owned());
    }
    position_and_velocity_mixture(xs, ps, mu)
}

/// [`mixture`] (not of an angle) for position and velocity alone: its sums for the entries kept, and
/// only those (the acceleration's row and column are dropped), in the same order, so the same numbers.
fn position_and_velocity_mixture(
    xs: &[Vector3<f64>; MODELS],
    ps: &[Matrix3<f64>; MODELS],
    w: &[f64; MODELS],
) -> (Vector2<f64>, Matrix2<f64>) {
    let mut mean = [0.0; 2];
    for (wj, xj) in w.iter().zip(xs) {
        for (m, xi) in mean.iter_mut().zip(xj.iter()) {
            *m += *wj * *xi;
        }
    }
    let mut p = [[0.0; 2]; 2];
    for ((wj, xj), pj) in w.iter().zip(xs).zip(ps) {
        let d = [xj[0] - mean[0], xj[1] - mean[1]];
        for (r, row) in p.iter_mut().enumerate() {
            for (c, entry) in row.iter_mut().enumerate() {
                *entry += *wj * (pj[(r, c)] + d[r] * d[c]);
            }
        }
    }
    // As `symmetric_part`: each entry and its mirror added, then halved.
    let sym = |r: usize, c: usize| (p[c][r] + p[r][c]) * 0.5;
    (Vector2::new(mean[0], mean[1]), Matrix2::new(sym(0, 0), sym(0, 1), sym(1, 0), sym(1, 1)))
}

/// Writes `states` and `mu` into `m` model by model (see [`ModelStates`]).
fn commit(m: &mut Modes, states: &ModelStates, mu: [f64; MODELS]) {
    for j in 0..MODELS {
        m.x[j] = states.0[j];
        m.p[j] = states.1[j];
    }
    m.mu = mu;
}

/// The IMM's interaction and prediction: each model starts from the mixture of all weighted by the
/// chance of having switched into it over `dt_s` (`switch`), then is carried by its own motion; `sigmas` the
/// quiet and the manoeuvring model's acceleration noise; `shift` the control shift of (position,
/// velocity).
fn mix_and_predict(
    m: &Modes,
    wrap: bool,
    dt_s: f64,
    switch: &Switch,
    sigmas: [f64; 2],
    shift: Vector2<f64>,
) -> (ModelStates, [f64; MODELS]) {
    let mut out: ModelStates = ([Vector3::zeros(); MODELS], [Matrix3::zeros(); MODELS]);
    let mut mu = [0.0; MODELS];
    // Model j reads column j of `switch` and writes its own entries of `out`: an index serves both.
    #[allow(clippy::needless_range_loop)]
    for j in 0..MODELS {
        if j == RAMP && !m.ramps() {
            out.0[j] = m.x[j];
            out.1[j] = m.p[j];
            continue;
        }
        let into_j: [f64; MODELS] = std::array::from_fn(|i| switch[i][j] * m.mu[i]);
        let c: f64 = into_j.iter().sum();
        let w = if c > 0.0 { into_j.map(|v| v / c) } else { [1.0 / MODELS as f64; MODELS] };
        let sigma = if j == QUIET { sigmas[0] } else { sigmas[1] };
        if j == RAMP || wrap {
            let (x0, p0) = m.mixture(&w, wrap);
            let motion = match j {
                RAMP => constant_acceleration(dt_s, m.setup.ramp_jerk_sigma),
                _ => constant_velocity_dropping_acceleration(dt_s, sigma, m.setup.unknown_accel_sigma),
            };
            let prior = motion.predict(&StateAndCovariance::new(x0, p0));
            out.0[j] = prior.state() + Vector3::new(shift[0], shift[1], 0.0);
            out.1[j] = *prior.covariance();
        } else {
            // A steady model drops the acceleration: its transition's last row and column are zero,
            // so the acceleration's mixture is multiplied by nothing but zeros. Position and velocity
            // are carried as `constant_velocity` carries them (the same sums, less those zeros), and
            // the acceleration is what that leaves: nought, with the unknown's spread.
            let (x0, p0) = m.position_and_velocity_mixture(&w);
            let prior = constant_velocity(dt_s, sigma).predict(&StateAndCovariance::new(x0, p0));
            let (x, p) = (prior.state(), prior.covariance());
            out.0[j] = Vector3::new(x[0] + shift[0], x[1] + shift[1], 0.0);
            let u = m.setup.unknown_accel_sigma;
            out.1[j] = Matrix3::new(p[(0, 0)], p[(0, 1)], 0.0, p[(1, 0)], p[(1, 1)], 0.0, 0.0, 0.0, u * u);
        }
        mu[j] = c;
    }
    let total: f64 = mu.iter().sum();
    let mu = if total > 0.0 { mu.map(|v| v / total) } else { [1.0 / MODELS as f64; MODELS] };
    (out, mu)
}

/// Whether every value is a number and not infinite. Each value is looked at (no early way out), which
/// lets the compiler check several at once: with every step of every filter asking, that is the
/// cheaper way, and a value that is not finite is rare.
fn all_finite(values: &[f64]) -> bool {
    values.iter().fold(true, |finite, v| finite & v.is_finite())
}

/// `a - b`, the position the short way round for an angle.
fn offset<D: DimName>(a: OVector<f64, D>, b: OVector<f64, D>, wrap: bool) -> OVector<f64, D>
where
    DefaultAllocator: Allocator<D>,
{
    let mut d = a - b;
    if wrap {
        d[0] = wrap_angle(d[0]);
    }
    d
}

/// A state and its covariance.
type Estimate<D> = (OVector<f64, D>, OMatrix<f64, D, D>);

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
    /// The switching chances over the last few step lengths (by their bits), the oldest replaced
    /// first. Frames come at a steady rate, but a period in whole nanoseconds comes in two lengths,
    /// and a robot that two cameras see steps by the gaps between their frames: a handful of
    /// lengths over and over.
    switch_of: [Option<(u64, Switch)>; SWITCH_MEMORY],
    /// The entry of `switch_of` to replace next.
    switch_next: usize,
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
            switch_of: [None; SWITCH_MEMORY],
            switch_next: 0,
        }
    }

    /// Makes this a robot axis's filter of three models: besides the constant-velocity model with the
    /// acceleration noise given to each step (manoeuvring), a quiet one and a ramping one as `setup` says.
    /// It starts manoeuvring.
    pub fn with_modes(mut self, setup: ModeSetup) -> AxisFilter {
        let valid = setup.quiet_accel_sigma.is_finite()
            && setup.quiet_accel_sigma >= 0.0
            && !setup.ramp_jerk_sigma.is_nan()
            && setup.unknown_accel_sigma.is_finite()
            && setup.unknown_accel_sigma >= 0.0
            && setup.sojourn_s.iter().all(|s| *s > 0.0);
        if valid {
            let x = Vector3::new(self.x[0], self.x[1], 0.0);
            let mut p = Matrix3::zeros();
            p.fixed_view_mut::<2, 2>(0, 0).copy_from(&self.p);
            let mut mu = [0.0; MODELS];
            mu[MANOEUVRE] = 1.0;
            self.modes = Some(Modes { x: [x; MODELS], p: [p; MODELS], mu, setup });
        }
        self
    }

    /// Probability that the motion is in the quiet model (0 for a one-model filter).
    pub fn quiet_probability(&self) -> f64 {
        self.modes.map_or(0.0, |m| m.mu[QUIET])
    }

    /// Probability that the motion is in the ramping model (0 for a one-model filter).
    pub fn ramp_probability(&self) -> f64 {
        self.modes.map_or(0.0, |m| m.mu[RAMP])
    }

    /// The acceleration estimate, per second squared (0 for a one-model filter).
    pub fn acceleration(&self) -> f64 {
        self.modes.map_or(0.0, |m| m.mixture(&m.mu, self.wrap).0[2])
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
        let model = constant_velocity(seconds_between(self.time_ns, time_ns), accel_sigma);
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
        self.predict_modes(time_ns, None, accel_sigma, Vector2::new(d_position, d_velocity));
    }

    /// Carries the filter to `time_ns` with a robot's own command as the control input: every model is
    /// shifted by the commanded effect (`d_position`, `d_velocity`), and the quiet one becomes the robot
    /// doing as it was told, with `commanded_accel_sigma` for what the firmware and the wheels make of
    /// it. The manoeuvring model keeps `accel_sigma`, so a robot that does not do as told (blocked,
    /// bumped) is still followed. A one-model filter takes the command with `commanded_accel_sigma`.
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
            self.predict_modes(time_ns, Some(commanded_accel_sigma), accel_sigma, shift);
        } else {
            self.predict_modes(time_ns, None, commanded_accel_sigma, shift);
        }
    }

    /// The prediction step: the quiet model's acceleration sigma (`None`: its own), the manoeuvring
    /// one's (a one-model filter's), and the control shift of (position, velocity).
    fn predict_modes(&mut self, time_ns: TimeNs, quiet_sigma: Option<f64>, accel_sigma: f64, shift: Vector2<f64>) {
        let dt = seconds_between(self.time_ns, time_ns);
        let model = constant_velocity(dt, accel_sigma);
        // The models are read where they live: a copy of them is some 400 bytes, and this runs for
        // every axis of every detection.
        let (x, p, next) = match &self.modes {
            None => {
                let prior = model.predict(&StateAndCovariance::new(self.x, self.p));
                (prior.state() + shift, *prior.covariance(), None)
            }
            Some(m) => {
                let quiet_sigma = quiet_sigma.unwrap_or(m.setup.quiet_accel_sigma);
                let dt_pos = dt.max(0.0);
                let bits = dt_pos.to_bits();
                let switch = match self.switch_of.iter().flatten().find(|(b, _)| *b == bits) {
                    Some((_, switch)) => *switch,
                    None => {
                        let switch = m.switching(dt_pos);
                        self.switch_of[self.switch_next] = Some((bits, switch));
                        self.switch_next = (self.switch_next + 1) % SWITCH_MEMORY;
                        switch
                    }
                };
                let (states, mu) = mix_and_predict(m, self.wrap, dt, &switch, [quiet_sigma, accel_sigma], shift);
                let (x, p) = combined(&states.0, &states.1, &mu, self.wrap);
                (x, p, Some((states, mu)))
            }
        };
        let mut x = x;
        if self.wrap {
            x[0] = wrap_angle(x[0]);
        }
        let finite = all_finite(x.as_slice())
            && all_finite(p.as_slice())
            && next.as_ref().is_none_or(|((xs, ps), mu)| {
                all_finite(mu)
                    && xs.iter().all(|x| all_finite(x.as_slice()))
                    && ps.iter().all(|p| all_finite(p.as_slice()))
            });
        if finite {
            self.x = x;
            self.p = p;
            if let (Some(m), Some((states, mu))) = (&mut self.modes, &next) {
                commit(m, states, *mu);
            }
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
        let (mut x, p, modes) = match &self.modes {
            None => {
                let (x, p) = self.updated(self.x, self.p, z, sigma, CovarianceUpdateMethod::JosephForm)?;
                (x, p, None)
            }
            Some(m) => {
                let mut out: ModelStates = (m.x, m.p);
                let mut log_l = [f64::NEG_INFINITY; MODELS];
                for (j, l) in log_l.iter_mut().enumerate() {
                    if m.mu[j] <= 0.0 {
                        continue;
                    }
                    let nu = if self.wrap { wrap_angle(z - m.x[j][0]) } else { z - m.x[j][0] };
                    *l = log_likelihood(nu, m.p[j][(0, 0)].max(0.0) + sigma * sigma);
                    // The plain form, made symmetric: a third of the Joseph form's work, and each model's
                    // covariance is checked below as the combined one is.
                    (out.0[j], out.1[j]) =
                        self.updated(m.x[j], m.p[j], z, sigma, CovarianceUpdateMethod::OptimalKalmanForcedSymmetric)?;
                }
                // Bayes on the model probabilities, in logs so that a far measurement does not underflow them all.
                let top = log_l.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                // The likeliest model's factor is exp(0), one exactly, so it is left out.
                let w: [f64; MODELS] = std::array::from_fn(|j| {
                    if m.mu[j] > 0.0 {
                        if log_l[j] == top && top.is_finite() { m.mu[j] } else { m.mu[j] * libm::exp(log_l[j] - top) }
                    } else {
                        0.0
                    }
                });
                let total: f64 = w.iter().sum();
                if !(total.is_finite() && total > 0.0) {
                    return Err(FilterRejection::Degenerate);
                }
                let mu = w.map(|v| v / total);
                let (x, p) = combined(&out.0, &out.1, &mu, self.wrap);
                (x, p, Some((out, mu)))
            }
        };
        if !(all_finite(x.as_slice()) && all_finite(p.as_slice())) || p[(0, 0)] < 0.0 || p[(1, 1)] < 0.0 {
            return Err(FilterRejection::Degenerate);
        }
        if self.wrap {
            x[0] = wrap_angle(x[0]);
        }
        self.x = x;
        self.p = p;
        if let (Some(m), Some((states, mu))) = (&mut self.modes, &modes) {
            commit(m, states, *mu);
        }
        if let Some(step) = self.history.as_mut().and_then(|h| h.last_mut()) {
            step.post_x = x;
            step.post_p = p;
        }
        Ok(())
    }

    /// One Kalman update of (`x`, `p`) with position `z`.
    fn updated<D: DimName>(
        &self,
        x: OVector<f64, D>,
        p: OMatrix<f64, D, D>,
        z: f64,
        sigma: f64,
        method: CovarianceUpdateMethod,
    ) -> Result<Estimate<D>, FilterRejection>
    where
        DefaultAllocator:
            Allocator<D, D> + Allocator<D> + Allocator<U1, D> + Allocator<D, U1> + Allocator<U1, U1> + Allocator<U1>,
    {
        // An angle is unwrapped next to the prediction, so the innovation the crate forms is the short way round.
        let z = if self.wrap { x[0] + wrap_angle(z - x[0]) } else { z };
        let post = PositionObservation::<D>::new(sigma)
            .update(&StateAndCovariance::new(x, p), &Vector1::new(z), method)
            .map_err(|_| FilterRejection::Degenerate)?;
        // The forced-symmetric form has made it symmetric already, to the bit (each entry and its
        // mirror are one sum halved); the others are made so here.
        let (x, p) = match method {
            CovarianceUpdateMethod::OptimalKalmanForcedSymmetric => (post.state().clone(), post.covariance().clone()),
            _ => (post.state().clone(), post.covariance().symmetric_part()),
        };
        if !(all_finite(x.as_slice()) && all_finite(p.as_slice())) || p[(0, 0)] < 0.0 || p[(1, 1)] < 0.0 {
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
        let two = one.clone().with_modes(setup(200.0, -1.0, [0.5, 0.3, 0.2]));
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

    fn setup(quiet_accel_sigma: f64, ramp_jerk_sigma: f64, sojourn_s: [f64; MODELS]) -> ModeSetup {
        ModeSetup { quiet_accel_sigma, ramp_jerk_sigma, unknown_accel_sigma: 1000.0, sojourn_s }
    }

    /// On a robot that speeds up and slows down at a steady 2.5 m/s² for a second at a time, the
    /// ramping model takes over, learns the acceleration, and follows the ramps closer than the
    /// filter without it.
    #[test]
    fn ramping_model_follows_steady_acceleration() {
        let mut rng = SeededRng::new(11, 0);
        let start = AxisFilter::new(TimeNs::ZERO, 0.0, 0.0, 1.3, 100.0, false);
        let mut with = start.clone().with_modes(setup(100.0, 2000.0, [3.0, 0.6, 0.2]));
        let mut without = start.with_modes(setup(100.0, -1.0, [3.0, 0.6, 0.2]));
        let (mut err_with, mut err_without, mut t) = (0.0, 0.0, TimeNs::ZERO);
        let (mut pos, mut vel) = (0.0, 0.0);
        let (mut ramp_sum, mut accel_sq, mut n) = (0.0, 0.0, 0.0);
        for k in 1..=300 {
            t = t + FRAME;
            let dt = FRAME.as_secs_f64();
            // A second up, a second down, and so on.
            let accel = if (k - 1) / 60 % 2 == 0 { 2500.0 } else { -2500.0 };
            pos += vel * dt + accel * dt * dt / 2.0;
            vel += accel * dt;
            let z = pos + rng.gaussian(1.3);
            for f in [&mut with, &mut without] {
                f.predict_to(t, 4000.0, 0.0, 0.0);
                f.update(z, 1.3).unwrap();
            }
            // The second half of each ramp: it is known by then (a turn of the acceleration shows in the
            // positions only over a score of frames).
            if k > 60 && (k - 1) % 60 >= 30 {
                err_with += (with.position() - pos).powi(2);
                err_without += (without.position() - pos).powi(2);
                ramp_sum += with.ramp_probability();
                accel_sq += (with.acceleration() - accel).powi(2);
                n += 1.0;
            }
            assert_eq!(without.ramp_probability(), 0.0);
        }
        assert!(ramp_sum / n > 0.5, "mean ramp probability {}", ramp_sum / n);
        assert!(libm::sqrt(accel_sq / n) < 800.0, "acceleration RMSE {}", libm::sqrt(accel_sq / n));
        assert!(err_with < 0.7 * err_without, "with the ramping model {err_with} vs without {err_without}");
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

        /// The mixture filter, with or without its ramping model, fed anything (NaN, huge jumps, long gaps),
        /// keeps finite estimates and mode probabilities that sum to one; its combined variance is never
        /// below the smallest live model's.
        #[test]
        fn mixture_filter_stays_a_distribution(
            zs in proptest::collection::vec(prop_oneof![any::<f64>(), -1e5..1e5f64], 1..40),
            gaps in proptest::collection::vec(0i64..500_000_000, 40),
            quiet in 0.0..1000.0f64,
            ramp in prop_oneof![Just(-1.0), 0.0..50_000.0f64],
            wrap in any::<bool>(),
        ) {
            let mut f = AxisFilter::new(TimeNs::ZERO, 0.0, 0.0, 10.0, 100.0, wrap)
                .with_modes(setup(quiet, ramp, [0.5, 0.3, 0.2]));
            let mut t = TimeNs::ZERO;
            for (z, gap) in zs.iter().zip(&gaps) {
                t = t + TimeNs(*gap);
                let mut g = f.clone();
                g.predict_to(t, 4000.0, 0.0, 0.0);
                if g.update(*z, 1.3).is_ok() {
                    f = g;
                }
                let m = f.modes.expect("a mixture");
                prop_assert!(f.position().is_finite() && f.velocity().is_finite() && f.position_sigma().is_finite());
                prop_assert!((m.mu.iter().sum::<f64>() - 1.0).abs() < 1e-9 && m.mu.iter().all(|p| (0.0..=1.0).contains(p)));
                prop_assert!(ramp >= 0.0 || m.mu[RAMP] == 0.0);
                let smallest = (0..MODELS).filter(|&j| m.mu[j] > 0.0).map(|j| m.p[j][(0, 0)]).fold(f64::INFINITY, f64::min);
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
