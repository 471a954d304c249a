//! The robots' firmware: it takes the latest radio command, drives the
//! motors, and runs the seed's stability control — it compares what the
//! gyro and accelerometer measure with what was commanded and corrects the
//! wheel vector between radio packets, so wheel slip and imbalance do not
//! turn into heading and path drift. The control can be switched off to
//! measure what it buys (`wingers eval drift`).

use super::geom::V2;
use super::physics::{MotorCommand, RobotBody};
use pipeline::SeededRng;

/// A command as the radio delivers it to one robot (robot frame).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DriveCommand {
    /// Forward velocity, millimetres per second.
    pub forward_mm_per_s: f64,
    /// Leftward velocity, millimetres per second.
    pub left_mm_per_s: f64,
    /// Turn rate, radians per second.
    pub omega_rad_per_s: f64,
    /// Kick speed when the ball is at the front, millimetres per second; 0 for none.
    pub kick_mm_per_s: f64,
    /// Dribbler on.
    pub dribble: bool,
}

/// Seconds without a packet after which the robot stops (a lost link).
pub const LINK_TIMEOUT_S: f64 = 0.25;

/// Gyro noise, rad/s (one sigma per sample).
const GYRO_SIGMA_RAD_PER_S: f64 = 0.004;
/// Accelerometer noise, mm/s² (one sigma per sample).
const ACCEL_SIGMA_MM_PER_S2: f64 = 40.0;

/// Largest path turn one step may read as slip, radians: the wheels' slip turns the path by a few
/// degrees at top speed; a robot sliding along a wall or off another robot runs far more askew of
/// its wheels, and learning that as slip would send it astray once it is free.
const MAX_SLIP_TURN_RAD: f64 = 0.15;
/// Largest slip the firmware believes in, rad per mm/s: above any robot's wheels (the physics gives
/// at most 0.035e-3), so that no run of bad readings turns the path by more than this at speed.
const MAX_SLIP_RAD_PER_MM_PER_S: f64 = 0.05e-3;

/// One robot's firmware state.
#[derive(Debug, Clone)]
pub struct Firmware {
    /// Stability control on.
    pub stability: bool,
    command: DriveCommand,
    since_packet_s: f64,
    yaw_error_integral_rad: f64,
    /// Velocity in the robot frame as the accelerometer integrates it.
    velocity_estimate: V2,
    /// The learned path turn per speed, rad per mm/s.
    slip_rad_per_mm_per_s: f64,
    /// The wheel vector sent last step, robot frame.
    last_wheels: V2,
    rng: SeededRng,
}

impl Firmware {
    /// Firmware for one robot; `seed` drives its sensor noise.
    pub fn new(stability: bool, seed: u64, robot_index: u64) -> Firmware {
        Firmware {
            stability,
            command: DriveCommand::default(),
            since_packet_s: f64::INFINITY,
            yaw_error_integral_rad: 0.0,
            velocity_estimate: V2::ZERO,
            slip_rad_per_mm_per_s: 0.0,
            last_wheels: V2::ZERO,
            rng: SeededRng::new(seed, 0xF1A3 + robot_index),
        }
    }

    /// A radio packet for this robot arrived.
    pub fn receive(&mut self, command: DriveCommand) {
        self.command = command;
        self.since_packet_s = 0.0;
    }

    /// The command in force (zero once the link timed out).
    pub fn command(&self) -> DriveCommand {
        if self.since_packet_s > LINK_TIMEOUT_S { DriveCommand::default() } else { self.command }
    }

    /// The motor command for the next physics step of `dt_s`, from the body's sensors.
    pub fn motors(&mut self, body: &RobotBody, dt_s: f64) -> MotorCommand {
        self.since_packet_s += dt_s;
        let c = self.command();
        // What the sensors report this step.
        let gyro = body.omega_rad_per_s + self.rng.gaussian_fast(GYRO_SIGMA_RAD_PER_S);
        let accel_body = body.accel.rotate(-body.heading_rad)
            + V2::new(self.rng.gaussian_fast(ACCEL_SIGMA_MM_PER_S2), self.rng.gaussian_fast(ACCEL_SIGMA_MM_PER_S2));
        // The body frame turns under the estimate; the accelerometer changes it.
        self.velocity_estimate = self.velocity_estimate.rotate(-gyro * dt_s) + accel_body * dt_s;

        let wanted = V2::new(c.forward_mm_per_s, c.left_mm_per_s);
        if !self.stability {
            self.yaw_error_integral_rad = 0.0;
            return MotorCommand {
                forward_mm_per_s: wanted.x,
                left_mm_per_s: wanted.y,
                omega_rad_per_s: c.omega_rad_per_s,
                kick_mm_per_s: c.kick_mm_per_s,
                dribble: c.dribble,
            };
        }
        // Yaw: PI on the gyro's turn-rate error cancels the wheels' imbalance.
        let yaw_error = c.omega_rad_per_s - gyro;
        self.yaw_error_integral_rad = (self.yaw_error_integral_rad + yaw_error * dt_s).clamp(-2.0, 2.0);
        let omega = c.omega_rad_per_s + 0.4 * yaw_error + 8.0 * self.yaw_error_integral_rad;
        // Path: the accelerometer-integrated velocity shows how far the wheels'
        // push is turned by slip; learn that turn per unit speed and pre-turn
        // the wheel vector against it.
        let measured_speed = self.velocity_estimate.norm();
        let pushed = V2::new(self.last_wheels.x, self.last_wheels.y);
        // Only on straight, steady runs: while turning or speeding up the lag would read as slip.
        let steady = c.omega_rad_per_s.abs() < 0.2 && gyro.abs() < 0.3 && accel_body.norm() < 500.0;
        if steady && measured_speed > 300.0 && pushed.norm() > 300.0 {
            let turned_rad = super::geom::wrap_angle(self.velocity_estimate.angle() - pushed.angle());
            if turned_rad.abs() <= MAX_SLIP_TURN_RAD {
                let per_mm = turned_rad / measured_speed;
                self.slip_rad_per_mm_per_s = (self.slip_rad_per_mm_per_s
                    + 0.01 * (per_mm - self.slip_rad_per_mm_per_s))
                    .clamp(-MAX_SLIP_RAD_PER_MM_PER_S, MAX_SLIP_RAD_PER_MM_PER_S);
            }
        }
        let wheels = wanted.rotate(-self.slip_rad_per_mm_per_s * wanted.norm());
        self.last_wheels = wheels;
        MotorCommand {
            forward_mm_per_s: wheels.x,
            left_mm_per_s: wheels.y,
            omega_rad_per_s: omega,
            kick_mm_per_s: c.kick_mm_per_s,
            dribble: c.dribble,
        }
    }
}
