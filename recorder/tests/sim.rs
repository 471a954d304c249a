//! The simulated field as a whole: lockstep determinism, physics that
//! behaves like the real thing where it matters (kicks, sliding and
//! rolling, walls), a built-in team that scores against one that stands
//! still, a referee that keeps the match going, and firmware whose
//! stability control reduces drift, and our pipeline driving a team through
//! the radio.

use pipeline::{Family, GameState, Message, RefereeCommand, Team, TimeNs};
use recorder::LogEntry;
use recorder::sim::{
    DriveCommand, Firmware, MotorCommand, OpponentStyle, Physics, Preset, SimConfig, Simulation, TeamControl, V2,
    wrap_angle,
};

fn sim(seed: u64, blue: TeamControl, yellow: TeamControl) -> Simulation {
    let mut config = SimConfig::new(Preset::load("small-2005").unwrap(), seed);
    config.blue = blue;
    config.yellow = yellow;
    Simulation::new(config)
}

#[test]
fn lockstep_runs_with_one_seed_are_identical() {
    let run = |seed| {
        let mut s =
            sim(seed, TeamControl::Builtin(OpponentStyle::Balanced), TeamControl::Builtin(OpponentStyle::Aggressive));
        let mut out = Vec::new();
        s.run_until(TimeNs::from_secs(20), &mut out);
        out
    };
    let a = run(4);
    assert_eq!(a, run(4));
    assert_ne!(a, run(5));
    assert!(a.iter().any(|e| matches!(e.message, Message::Detections(_))));
}

#[test]
fn the_builtin_team_scores_against_a_team_that_stands_still() {
    let mut s = sim(1, TeamControl::Builtin(OpponentStyle::Idle), TeamControl::Builtin(OpponentStyle::Balanced));
    let mut out = Vec::new();
    s.run_until(TimeNs::from_secs(90), &mut out);
    assert!(s.referee.score_yellow >= 1, "yellow scored {} in 90 s", s.referee.score_yellow);
    assert_eq!(s.referee.score_blue, 0);
    let goals: Vec<&LogEntry> = out
        .iter()
        .filter(|e| matches!(&e.message, Message::Referee(u) if u.command == RefereeCommand::Goal(Team::Yellow)))
        .collect();
    assert_eq!(goals.len() as u32, s.referee.score_yellow);
}

/// Two built-in teams on the small field with 20 s halves (half time from 20 s to 35 s).
fn short_match(seed: u64) -> Simulation {
    let mut preset = Preset::load("small-2005").unwrap();
    preset.half_duration_s = 20.0;
    Simulation::new(SimConfig::new(preset, seed))
}

#[test]
fn a_match_has_two_halves_and_ends() {
    let mut s = short_match(3);
    let mut out = Vec::new();
    s.run_until(TimeNs::from_secs(120), &mut out);
    assert!(s.finished());
    let stages: Vec<GameState> = out
        .iter()
        .filter_map(|e| match &e.message {
            Message::Referee(u) => Some(u.stage),
            _ => None,
        })
        .collect();
    for stage in [GameState::FirstHalf, GameState::HalfTime, GameState::SecondHalf, GameState::PostGame] {
        assert!(stages.contains(&stage), "{stage:?} missing");
    }
    assert!(s.now() < TimeNs::from_secs(60), "ends after two halves and half time");
}

/// In the half-time break both built-in teams drive over to the end they defend next, round the
/// ball, so the second half's kick-off does not send them through each other across the field.
#[test]
fn both_teams_change_ends_in_the_half_time_break() {
    let mut s = short_match(3);
    let mut out = Vec::new();
    // Half time runs from 20 s to 35 s.
    s.run_until(TimeNs::from_millis(34_500), &mut out);
    assert_eq!(s.referee.stage(), GameState::HalfTime);
    let ball = s.physics.ball.pos;
    for r in s.physics.robots.iter().filter(|r| r.active) {
        let next = recorder::sim::defended_side(r.team, GameState::SecondHalf);
        assert!(r.pos.x * next.sign() > 0.0, "{:?} {} still at {:?}", r.team, r.robot_id, r.pos);
        assert!(r.pos.dist(ball) >= 500.0, "{:?} {} at {:?}, the ball at {ball:?}", r.team, r.robot_id, r.pos);
    }
}

/// A ball pushed off the field while play is stopped is put back inside before the restart, and
/// one knocked off the centre spot before a kick-off is put back on it.
#[test]
fn a_ball_pushed_out_while_play_is_stopped_is_put_back() {
    use recorder::sim::{AutoReferee, PlayState};
    let mut p = physics();
    let mut referee = AutoReferee::new(60.0, Team::Blue);
    let mut updates = Vec::new();
    referee.step(TimeNs::ZERO, &mut p, &[], &mut updates);
    assert!(matches!(referee.play(), PlayState::PrepareKickoff(Team::Blue)));
    p.place_ball(V2::new(400.0, 100.0));
    referee.step(TimeNs::from_millis(10), &mut p, &[], &mut updates);
    assert_eq!(p.ball.pos, V2::ZERO, "knocked off the spot before the kick-off");
    // Kick-off taken, then out over the side line: a stop, the ball placed inside.
    referee.step(TimeNs::from_secs(5), &mut p, &[], &mut updates);
    assert!(matches!(referee.play(), PlayState::Kickoff(Team::Blue)));
    p.place_ball(V2::new(300.0, 0.0));
    referee.step(TimeNs::from_millis(5_010), &mut p, &[], &mut updates);
    assert_eq!(referee.play(), PlayState::Running);
    let outside = V2::new(500.0, p.field.half_width_mm() + 100.0);
    p.place_ball(outside);
    referee.step(TimeNs::from_millis(5_020), &mut p, &[], &mut updates);
    assert_eq!(referee.play(), PlayState::Stop);
    let placed = p.ball.pos;
    assert!(p.field.contains(placed.point()));
    // Pushed out again during the stop: back in.
    p.place_ball(outside);
    referee.step(TimeNs::from_millis(5_030), &mut p, &[], &mut updates);
    assert_eq!(referee.play(), PlayState::Stop);
    assert!(p.field.contains(p.ball.pos.point()), "{:?}", p.ball.pos);
}

/// The referee calls pushing (the rules' 0.2 m): play stops, the side pushed gets the free kick, and
/// the foul is listed with who pushed whom. Before the ball is in play it is not called.
#[test]
fn a_push_while_the_ball_is_in_play_stops_play_for_a_free_kick_to_the_side_pushed() {
    use recorder::sim::{AutoReferee, PhysicsEvent, PlayState, PushingFoul};
    let mut p = physics();
    let mut referee = AutoReferee::new(60.0, Team::Blue);
    let mut updates = Vec::new();
    let push = [PhysicsEvent::Push { team: Team::Yellow, robot_id: 2, pushed_id: 1 }];
    referee.step(TimeNs::ZERO, &mut p, &[], &mut updates);
    referee.step(TimeNs::from_millis(10), &mut p, &push, &mut updates);
    assert!(referee.pushing_fouls().is_empty(), "called while getting ready for the kick-off");
    referee.step(TimeNs::from_secs(5), &mut p, &[], &mut updates);
    p.place_ball(V2::new(300.0, 0.0));
    referee.step(TimeNs::from_millis(5_010), &mut p, &[], &mut updates);
    assert_eq!(referee.play(), PlayState::Running);
    referee.step(TimeNs::from_millis(5_020), &mut p, &push, &mut updates);
    assert_eq!(referee.play(), PlayState::Stop);
    assert_eq!(
        referee.pushing_fouls(),
        &[PushingFoul { time_ns: TimeNs::from_millis(5_020), team: Team::Yellow, robot_id: 2, pushed_id: 1 }]
    );
    referee.step(TimeNs::from_millis(7_030), &mut p, &[], &mut updates);
    assert_eq!(referee.play(), PlayState::FreeKick(Team::Blue));
}

/// Who pushes whom, as the physics tells it: a robot driving on into a robot of the other team that
/// stands moves it back more than 0.2 m, a push by the one driving and only by it; two driving
/// into each other alike move neither; one following close behind another that drives away as fast
/// moves it no further than its own wheels take it; and team mates never push each other.
#[test]
fn driving_an_opponent_back_more_than_0_2_m_is_a_push_and_nothing_else_is() {
    use recorder::sim::PhysicsEvent;
    let pushes = |gap_mm: f64, yellow_speed_mm_per_s: f64, yellow_heading_rad: f64, same_team: bool| {
        let p0 = Preset::load("small-2005").unwrap();
        let mut p = Physics::new(p0.field, p0.robot, p0.ball, 2, 1);
        p.slip = false;
        p.place_ball(V2::new(0.0, 2000.0));
        let runner = p.index_of(Team::Blue, 0).unwrap();
        let other = if same_team { p.index_of(Team::Blue, 1) } else { p.index_of(Team::Yellow, 0) }.unwrap();
        for (i, r) in p.robots.iter_mut().enumerate() {
            r.active = i == runner || i == other;
        }
        p.robots[runner].pos = V2::new(-1000.0, 0.0);
        p.robots[runner].heading_rad = 0.0;
        p.robots[other].pos = V2::new(-1000.0 + gap_mm, 0.0);
        p.robots[other].heading_rad = yellow_heading_rad;
        let mut motors = vec![MotorCommand::default(); p.robots.len()];
        motors[runner] = MotorCommand { forward_mm_per_s: 1000.0, ..Default::default() };
        motors[other] = MotorCommand { forward_mm_per_s: yellow_speed_mm_per_s, ..Default::default() };
        let mut all = Vec::new();
        for _ in 0..1500 {
            let mut events = Vec::new();
            p.step(0.001, &motors, &mut events);
            all.extend(events.into_iter().filter(|e| matches!(e, PhysicsEvent::Push { .. })));
        }
        all
    };
    // From far enough for the runner to reach its speed: a robot braking against a push holds as hard
    // as the other drives, so only the speed it came in with moves it.
    let standing = pushes(600.0, 0.0, 0.0, false);
    assert!(!standing.is_empty(), "driving into a standing robot at 1 m/s is a push");
    assert!(
        standing.iter().all(|e| *e == PhysicsEvent::Push { team: Team::Blue, robot_id: 0, pushed_id: 0 }),
        "{standing:?}"
    );
    assert_eq!(pushes(600.0, 1000.0, std::f64::consts::PI, false), [], "head on, alike");
    assert_eq!(pushes(181.0, 1000.0, 0.0, false), [], "following one that drives away");
    assert_eq!(pushes(600.0, 0.0, 0.0, true), [], "a team mate");
}

/// In the half-time break the ball stays on the centre spot the second half kicks off from: one
/// knocked off by a robot changing ends is put back, not left to roll into a goal mouth.
#[test]
fn a_ball_knocked_off_the_spot_in_the_half_time_break_is_put_back() {
    use recorder::sim::AutoReferee;
    let mut p = physics();
    let mut referee = AutoReferee::new(60.0, Team::Blue);
    let mut updates = Vec::new();
    referee.step(TimeNs::ZERO, &mut p, &[], &mut updates);
    referee.step(TimeNs::from_secs(60), &mut p, &[], &mut updates);
    assert_eq!(referee.stage(), GameState::HalfTime);
    assert_eq!(p.ball.pos, V2::ZERO, "the break starts with the ball on the spot");
    p.place_ball(V2::new(1500.0, 300.0));
    referee.step(TimeNs::from_millis(61_000), &mut p, &[], &mut updates);
    assert_eq!(referee.stage(), GameState::HalfTime);
    assert_eq!(p.ball.pos, V2::ZERO, "knocked off in the break");
}

fn physics() -> Physics {
    let p = Preset::load("small-2005").unwrap();
    let mut physics = Physics::new(p.field, p.robot, p.ball, 1, 1);
    physics.slip = false;
    for r in &mut physics.robots {
        r.active = false;
    }
    physics
}

#[test]
fn a_kicked_ball_slides_then_rolls_at_five_sevenths() {
    let mut p = physics();
    p.place_ball(V2::new(-2000.0, 0.0));
    p.ball.vel = V2::new(4000.0, 0.0);
    p.ball.sliding = true;
    p.ball.roll_below_mm_per_s = 4000.0 * 5.0 / 7.0;
    let mut events = Vec::new();
    let mut rolled_at = None;
    for step in 0..3000 {
        p.step(0.001, &[], &mut events);
        if rolled_at.is_none() && !p.ball.sliding {
            rolled_at = Some((step, p.ball.vel.norm()));
        }
    }
    let (step, speed) = rolled_at.expect("the ball starts rolling");
    assert!((speed - 4000.0 * 5.0 / 7.0).abs() < 10.0, "rolls from {speed}");
    // 1143 mm/s lost at 3.4 m/s² takes about 0.34 s.
    assert!((300..400).contains(&step), "slid for {step} ms");
    assert!(p.ball.vel.norm() < 2857.0 - 0.35 * 2000.0, "rolling slows it further");
}

#[test]
fn the_ball_bounces_off_the_wall_losing_speed() {
    let mut p = physics();
    p.place_ball(V2::new(0.0, 1500.0));
    p.ball.vel = V2::new(0.0, 2000.0);
    let mut events = Vec::new();
    for _ in 0..600 {
        p.step(0.001, &[], &mut events);
    }
    assert!(p.ball.vel.y < 0.0, "came back off the wall");
    assert!(p.ball.vel.norm() < 2000.0 * 0.6 + 1.0);
}

#[test]
fn a_robot_takes_the_ball_on_its_dribbler_and_kicks_it() {
    let p0 = Preset::load("small-2005").unwrap();
    let mut p = Physics::new(p0.field, p0.robot, p0.ball, 1, 1);
    p.slip = false;
    let kicker = p.index_of(Team::Blue, 0).unwrap();
    for (i, r) in p.robots.iter_mut().enumerate() {
        r.active = i == kicker;
    }
    p.robots[kicker].pos = V2::new(-1000.0, 0.0);
    p.robots[kicker].heading_rad = 0.0;
    p.place_ball(V2::new(-700.0, 0.0));
    let mut motors = vec![MotorCommand::default(); p.robots.len()];
    motors[kicker] = MotorCommand { forward_mm_per_s: 500.0, dribble: true, ..Default::default() };
    let mut events = Vec::new();
    for _ in 0..1500 {
        p.step(0.001, &motors, &mut events);
    }
    assert_eq!(p.ball.held_by, Some((Team::Blue, 0)), "the dribbler holds the ball");
    motors[kicker] = MotorCommand { kick_mm_per_s: 9000.0, ..Default::default() };
    p.step(0.001, &motors, &mut events);
    assert!(p.ball.held_by.is_none());
    let speed = p.ball.vel.norm();
    assert!(speed > 6000.0 && speed < 7100.0, "kicks are capped near 6.5 m/s, got {speed}");
    assert!(events.iter().any(|e| matches!(e, recorder::sim::PhysicsEvent::Kick { .. })));
}

/// A robot that runs into a dribbled ball knocks it off, and the dribbler cannot grip it again
/// at once: before, the holder took it back in the same step, so a dribbler could not be tackled.
#[test]
fn a_robot_running_into_a_dribbled_ball_knocks_it_off() {
    let p0 = Preset::load("small-2005").unwrap();
    let front = p0.robot.front_mm + p0.ball.radius_mm;
    let mut p = Physics::new(p0.field, p0.robot, p0.ball, 1, 1);
    p.slip = false;
    let holder = p.index_of(Team::Yellow, 0).unwrap();
    let tackler = p.index_of(Team::Blue, 0).unwrap();
    p.robots[holder].pos = V2::new(0.0, 0.0);
    p.robots[holder].heading_rad = 0.0;
    p.robots[tackler].pos = V2::new(600.0, 40.0);
    p.robots[tackler].heading_rad = std::f64::consts::PI;
    p.place_ball(V2::new(front, 0.0));
    let mut motors = vec![MotorCommand::default(); p.robots.len()];
    motors[holder] = MotorCommand { dribble: true, ..Default::default() };
    let mut events = Vec::new();
    for _ in 0..200 {
        p.step(0.001, &motors, &mut events);
    }
    assert_eq!(p.ball.held_by, Some((Team::Yellow, 0)), "the dribbler holds the ball");
    // The tackler drives into the ball, dribbler off: a bump, not a take.
    motors[tackler] = MotorCommand { forward_mm_per_s: 800.0, ..Default::default() };
    let mut knocked_at = None;
    for step in 0..1500 {
        p.step(0.001, &motors, &mut events);
        if knocked_at.is_none() && p.ball.held_by.is_none() {
            knocked_at = Some(step);
        }
        if let Some(at) = knocked_at
            && step < at + 250
        {
            assert_ne!(p.ball.held_by, Some((Team::Yellow, 0)), "gripped again {} ms after the knock", step - at);
        }
    }
    assert!(knocked_at.is_some(), "the ball never came off the dribbler");
}

/// What an accelerometer reports adds up to the change in velocity, bumps included: a robot
/// driven into another and then into the wall has its every knock in `accel`, so the
/// firmware's integrated velocity does not keep a knock as a lasting error. The robot driven
/// into is marked as shoved by the other team; the one driving is not.
#[test]
fn the_accelerometer_feels_bumps_and_walls() {
    let p0 = Preset::load("small-2005").unwrap();
    let mut p = Physics::new(p0.field, p0.robot, p0.ball, 1, 1);
    p.slip = false;
    let runner = p.index_of(Team::Blue, 0).unwrap();
    let standing = p.index_of(Team::Yellow, 0).unwrap();
    p.robots[runner].pos = V2::new(0.0, 0.0);
    p.robots[runner].heading_rad = 0.0;
    p.robots[standing].pos = V2::new(800.0, 30.0);
    let mut motors = vec![MotorCommand::default(); p.robots.len()];
    motors[runner] = MotorCommand { forward_mm_per_s: 1500.0, ..Default::default() };
    let mut events = Vec::new();
    let dt_s = 0.001;
    let mut felt = [V2::ZERO; 2];
    let start = [p.robots[runner].vel, p.robots[standing].vel];
    let mut bumped = false;
    for _ in 0..4000 {
        p.step(dt_s, &motors, &mut events);
        for (k, i) in [runner, standing].into_iter().enumerate() {
            felt[k] += p.robots[i].accel * dt_s;
        }
        bumped |= p.robots[standing].vel.norm() > 100.0;
    }
    assert!(bumped, "the runner never reached the other robot");
    for (k, i) in [runner, standing].into_iter().enumerate() {
        let change = p.robots[i].vel - start[k];
        assert!((felt[k] - change).norm() < 1e-6, "robot {k}: felt {felt:?}, velocity changed by {change:?}");
    }
    assert!(p.robots[standing].shoved_s_ago < 4.0, "the robot driven into is marked shoved");
    assert!(p.robots[runner].shoved_s_ago.is_infinite(), "the robot driving is not");
}

/// A robot that slid along a wall, its wheels pushing askew of its path for seconds, has not
/// learnt that as wheel slip: driven straight once it is free, it goes where it is told within a
/// few degrees. (The firmware once learnt the slide as slip, and this robot then ran 16° off its
/// command.)
#[test]
fn sliding_along_a_wall_is_not_learnt_as_slip() {
    let p0 = Preset::load("div-b").unwrap();
    let mut p = Physics::new(p0.field.clone(), p0.robot.clone(), p0.ball, 1, 3);
    let i = p.index_of(Team::Blue, 0).unwrap();
    let wall_y = p0.field.half_width_mm() + p0.field.boundary_mm - p0.robot.radius_mm;
    p.robots[i].pos = V2::new(-3000.0, wall_y - 1.0);
    p.robots[i].heading_rad = 0.0;
    for (k, r) in p.robots.iter_mut().enumerate() {
        if k != i {
            r.pos = V2::new(0.0, -2000.0 + 300.0 * k as f64); // out of the way
        }
    }
    let mut fw = Firmware::new(true, 3, i as u64);
    let mut motors = vec![MotorCommand::default(); p.robots.len()];
    let mut events = Vec::new();
    let mut drive = |p: &mut Physics, fw: &mut Firmware, command, ms: u32| {
        for step in 0..ms {
            if step % 33 == 0 {
                fw.receive(command); // a packet every interval, so the link stays up
            }
            motors[i] = fw.motors(&p.robots[i], 0.001);
            p.step(0.001, &motors, &mut events);
        }
    };
    // Forward and into the wall on the left: the robot slides along it.
    let into_wall = DriveCommand { forward_mm_per_s: 1200.0, left_mm_per_s: 1200.0, ..Default::default() };
    drive(&mut p, &mut fw, into_wall, 3000);
    assert!(
        p.robots[i].pos.y > wall_y - 5.0 && p.robots[i].pos.x > -2000.0,
        "it slid along the wall: {:?}",
        p.robots[i].pos
    );
    // Away from the wall, then straight on: the path must follow the command.
    let away = DriveCommand { left_mm_per_s: -1000.0, ..Default::default() };
    drive(&mut p, &mut fw, away, 1200);
    let heading = p.robots[i].heading_rad;
    let straight = DriveCommand { forward_mm_per_s: 2000.0, ..Default::default() };
    drive(&mut p, &mut fw, straight, 600);
    let v = p.robots[i].vel;
    let off_rad = wrap_angle(v.y.atan2(v.x) - heading);
    assert!(
        v.norm() > 1500.0 && off_rad.abs() < 0.1,
        "course {:.1}° off the command at {:.0} mm/s",
        off_rad.to_degrees(),
        v.norm()
    );
}

#[test]
fn stability_control_reduces_drift() {
    let preset = Preset::load("div-b").unwrap();
    let off = recorder::sim::eval::drift(&preset, false, 3, 1500.0, 2.0).unwrap();
    let on = recorder::sim::eval::drift(&preset, true, 3, 1500.0, 2.0).unwrap();
    let small = Preset::load("small-2005").unwrap();
    assert!(recorder::sim::eval::drift(&small, true, 1, 1500.0, 4.0).unwrap_err().to_string().contains("too small"));
    assert!(on.heading_drift_deg < off.heading_drift_deg / 3.0, "heading {on:?} with control, {off:?} without");
    assert!(on.path_drift_mm < off.path_drift_mm / 2.0, "path {on:?} with control, {off:?} without");
}

mod rendering {
    use super::*;
    use recorder::sim::{LightScenario, Renderer};

    fn pixel(frame: &pipeline::CameraFrame, (u, v): (f64, f64)) -> [u8; 3] {
        let i = (v as usize * frame.width_px as usize + u as usize) * 3;
        [frame.data[i], frame.data[i + 1], frame.data[i + 2]]
    }

    /// A frame in play: every robot's team dot shows its team colour where
    /// the camera model puts it, the carpet is green, and the same moment
    /// renders to the same bytes.
    #[test]
    fn frames_show_what_the_truth_says_where_the_lens_puts_it() {
        let preset = Preset::load("small-2005").unwrap();
        let mut s = Simulation::new(SimConfig::new(preset.clone(), 2));
        let mut sink = Vec::new();
        s.run_until(TimeNs::from_secs(6), &mut sink);
        let truth = s.truth();
        let renderer = Renderer::new(&preset, s.cameras(), LightScenario::Uniform, 2);
        let frame = renderer.render(0, 7, s.now(), &truth);
        assert_eq!((frame.width_px, frame.height_px, frame.data.len()), (640, 480, 640 * 480 * 3));
        frame.validate().unwrap();
        assert_eq!(frame, renderer.render(0, 7, s.now(), &truth));
        let cam = &s.cameras()[0];
        let mut checked = 0;
        for r in truth.robots.iter().filter(|r| r.visible_to_cameras.contains(&0)) {
            let px = cam.project([r.x_mm, r.y_mm, preset.robot.height_mm]).unwrap();
            let [red, green, blue] = pixel(&frame, px);
            match r.team {
                Team::Blue => assert!(blue > 150 && red < 90, "robot {} at {px:?}: {red} {green} {blue}", r.robot_id),
                Team::Yellow => assert!(
                    red > 170 && green > 150 && blue < 90,
                    "robot {} at {px:?}: {red} {green} {blue}",
                    r.robot_id
                ),
            }
            checked += 1;
        }
        assert!(checked >= 3, "camera 0 sees several robots");
        // Somewhere plain: the middle of the defence area in front of the negative goal.
        let carpet = cam.project([-preset.field.half_length_mm() + 250.0, 250.0, 0.0]).unwrap();
        let [red, green, blue] = pixel(&frame, carpet);
        assert!(green > red + 40 && green > blue + 40, "carpet is green: {red} {green} {blue}");
    }

    #[test]
    fn darker_scenarios_are_darker() {
        let preset = Preset::load("small-2005").unwrap();
        let s = Simulation::new(SimConfig::new(preset.clone(), 1));
        let mean = |scenario| {
            let frame = Renderer::new(&preset, s.cameras(), scenario, 1).render(0, 0, TimeNs::from_secs(4), &s.truth());
            frame.data.iter().map(|&b| f64::from(b)).sum::<f64>() / frame.data.len() as f64
        };
        let uniform = mean(LightScenario::Uniform);
        assert!(mean(LightScenario::Dim) < uniform * 0.6);
        assert!(mean(LightScenario::LightsOff) < uniform * 0.95, "at 4 s the light is off");
        assert!(mean(LightScenario::Shadows) < uniform);
    }

    #[test]
    fn a_rendered_match_records_frames_of_both_cameras() {
        let mut config = SimConfig::new(Preset::load("small-2005").unwrap(), 1);
        config.frames = Some(LightScenario::Gradient);
        config.vision = None;
        let mut s = Simulation::new(config);
        let mut out = Vec::new();
        s.run_until(TimeNs::from_millis(500), &mut out);
        let frames: Vec<&pipeline::CameraFrame> = out
            .iter()
            .filter_map(|e| match &e.message {
                Message::CameraFrame(f) => Some(f),
                _ => None,
            })
            .collect();
        assert!(frames.iter().filter(|f| f.camera_id == 0).count() >= 29);
        assert!(frames.iter().filter(|f| f.camera_id == 1).count() >= 29);
        assert!(out.windows(2).all(|w| w[0].receive_ns <= w[1].receive_ns), "delivered in receive order");
    }

    #[test]
    fn dropped_frames_leave_gaps_in_the_frame_numbers() {
        let mut config = SimConfig::new(Preset::load("small-2005").unwrap(), 1);
        config.frame_drop = 0.2;
        let mut s = Simulation::new(config);
        let mut out = Vec::new();
        s.run_until(TimeNs::from_secs(5), &mut out);
        let seqs: Vec<u32> = out
            .iter()
            .filter_map(|e| match &e.message {
                Message::Detections(d) if d.camera_id == 0 => Some(d.frame_seq),
                _ => None,
            })
            .collect();
        let gaps = seqs.windows(2).filter(|w| w[1] > w[0] + 1).count();
        assert!(seqs.len() > 200 && seqs.len() < 270, "{} of 300 frames delivered", seqs.len());
        assert!(gaps > 20, "{gaps} gaps");
    }

    #[test]
    fn a_preset_may_bring_its_own_pattern_table() {
        let text = include_str!("../presets/small-2005.toml").to_owned()
            + "\n[pattern]\nteam_dot_radius_mm = 25.0\nmarker_radius_mm = 20.0\npink = [[true, true, true, true]]\n\n[[pattern.markers]]\nangle_rad = 1.0\ndistance_mm = 65.0\n";
        let err = Preset::from_toml(&text, "mine.toml").unwrap_err().to_string();
        assert!(err.contains("mine.toml"), "a pattern with one marker is refused: {err}");
        let mut preset = Preset::load("small-2005").unwrap();
        preset.pattern.pink.truncate(3);
        let text = toml::to_string(&preset).unwrap();
        let err = Preset::from_toml(&text, "short.toml").unwrap_err().to_string();
        assert!(err.contains("fewer than robots_per_team = 5"), "{err}");
    }

    #[test]
    fn scenario_names_parse_and_bad_ones_list_the_good() {
        for s in LightScenario::ALL {
            assert_eq!(s.name().parse::<LightScenario>().unwrap(), s);
        }
        let err = "disco".parse::<LightScenario>().unwrap_err();
        assert!(err.contains("lights-off") && err.contains("warm"), "{err}");
    }
}

/// Vision's blob finders on a rendered frame in even light: both find every
/// visible robot's team dot where the lens puts it, in the team's colour.
mod blobs_on_rendered_frames {
    use super::*;
    use pipeline::vision::{
        ColourCalibration, GrowLimits, HsvLut, NearestRegionTable, RgbLut, adaptive_blobs, lut_blobs,
    };
    use recorder::sim::{LightScenario, Renderer};

    #[test]
    fn both_finders_see_every_team_dot() {
        let preset = Preset::load("small-2005").unwrap();
        let mut s = Simulation::new(SimConfig::new(preset.clone(), 2));
        let mut sink = Vec::new();
        s.run_until(TimeNs::from_secs(6), &mut sink);
        let truth = s.truth();
        let frame = Renderer::new(&preset, s.cameras(), LightScenario::Uniform, 2).render(0, 0, s.now(), &truth);
        let cal = ColourCalibration::ssl_default();
        let table = cal.table().unwrap();
        let lut = RgbLut::build(&table);
        let nearest = NearestRegionTable::build(&table);
        let hsv = HsvLut::build(&table);
        let w = frame.width_px as usize;
        let plain = lut_blobs(&frame.data, w, &lut, 4);
        let grown = adaptive_blobs(&frame.data, w, &hsv, &table, &nearest, &GrowLimits::default());
        let cam = &s.cameras()[0];
        let mut seen = 0;
        for r in truth.robots.iter().filter(|r| r.visible_to_cameras.contains(&0)) {
            let (u, v) = cam.project([r.x_mm, r.y_mm, preset.robot.height_mm]).unwrap();
            let team = table.label_id(if r.team == Team::Blue { "blue" } else { "yellow" }).unwrap();
            for (name, blobs) in [("lookup table", &plain), ("adaptive", &grown)] {
                let hit = blobs.iter().any(|b| {
                    let (bx, by) = b.centroid_px();
                    b.label == team && (bx - u).hypot(by - v) < 2.0 && b.area_px > 20
                });
                assert!(hit, "{name}: no {:?} dot for robot {} near ({u:.1}, {v:.1})", r.team, r.robot_id);
            }
            seen += 1;
        }
        assert!(seen >= 3);
    }
}

/// Vision end to end on rendered frames in even light, against the truth.
mod vision_on_rendered_frames {
    use super::*;
    use pipeline::PatternLayout;
    use pipeline::vision::{BlobMode, ColourCalibration, Vision};
    use recorder::sim::{LightScenario, Renderer};

    #[test]
    fn robots_are_found_with_id_position_and_heading() {
        let preset = Preset::load("small-2005").unwrap();
        let mut s = Simulation::new(SimConfig::new(preset.clone(), 5));
        let renderer = Renderer::new(&preset, s.cameras(), LightScenario::Uniform, 5);
        let mut vision =
            Vision::new(&ColourCalibration::ssl_default(), s.cameras().to_vec(), PatternLayout::standard()).unwrap();
        let mut sink = Vec::new();
        let (mut found, mut expected, mut worst_mm, mut worst_deg) = (0, 0, 0.0f64, 0.0f64);
        for mode in [BlobMode::Adaptive, BlobMode::LookupTable] {
            vision.mode = mode;
            for k in 0..6 {
                s.run_until(TimeNs::from_secs(3 + 2 * k), &mut sink);
                let truth = s.truth();
                for cam in 0..2u8 {
                    let frame = renderer.render(usize::from(cam), k as u32, s.now(), &truth);
                    let det = vision.process(&frame).unwrap();
                    for r in truth.robots.iter().filter(|r| r.visible_to_cameras.contains(&cam)) {
                        expected += 1;
                        let Some(d) = det.robots.iter().find(|d| d.team == r.team && d.robot_id == r.robot_id) else {
                            continue;
                        };
                        found += 1;
                        worst_mm = worst_mm.max((d.x_mm - r.x_mm).hypot(d.y_mm - r.y_mm));
                        worst_deg =
                            worst_deg.max(recorder::sim::wrap_angle(d.heading_rad - r.heading_rad).abs().to_degrees());
                    }
                    assert!(det.robots.len() <= truth.robots.len(), "no phantom robots");
                }
            }
        }
        assert!(found as f64 >= expected as f64 * 0.95, "found {found} of {expected}");
        assert!(worst_mm < 8.0 && worst_deg < 6.0, "worst error {worst_mm:.2} mm, {worst_deg:.2}°");
    }

    #[test]
    fn cameras_in_parallel_give_what_one_at_a_time_gives() {
        let preset = Preset::load("div-b").unwrap();
        let mut s = Simulation::new(SimConfig::new(preset.clone(), 3));
        let mut sink = Vec::new();
        s.run_until(TimeNs::from_secs(4), &mut sink);
        let truth = s.truth();
        let renderer = Renderer::new(&preset, s.cameras(), LightScenario::Shadows, 3);
        let frames: Vec<pipeline::CameraFrame> = (0..4).map(|c| renderer.render(c, 0, s.now(), &truth)).collect();
        let refs: Vec<&pipeline::CameraFrame> = frames.iter().collect();
        let vision =
            Vision::new(&ColourCalibration::ssl_default(), s.cameras().to_vec(), PatternLayout::standard()).unwrap();
        let parallel: Vec<_> = vision.process_all(&refs).into_iter().map(|r| r.unwrap()).collect();
        let one_by_one: Vec<_> = frames.iter().map(|f| vision.process(f).unwrap()).collect();
        assert_eq!(parallel, one_by_one);
        let two_threads = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
        let again: Vec<_> = two_threads.install(|| vision.process_all(&refs)).into_iter().map(|r| r.unwrap()).collect();
        assert_eq!(again, one_by_one);
    }

    #[test]
    fn frames_vision_cannot_read_are_errors() {
        let preset = Preset::load("small-2005").unwrap();
        let s = Simulation::new(SimConfig::new(preset, 5));
        let vision =
            Vision::new(&ColourCalibration::ssl_default(), s.cameras().to_vec(), PatternLayout::standard()).unwrap();
        let small = pipeline::CameraFrame::black(0, 0, TimeNs::ZERO, 32, 24);
        assert!(vision.process(&small).unwrap_err().to_string().contains("calibrated at 640x480"));
        let mut short = pipeline::CameraFrame::black(1, 0, TimeNs::ZERO, 640, 480);
        short.data.truncate(100);
        assert!(vision.process(&short).is_err());
        assert!(
            vision
                .process(&pipeline::CameraFrame::black(9, 0, TimeNs::ZERO, 640, 480))
                .unwrap_err()
                .to_string()
                .contains("camera 9")
        );
    }
}

/// Our pipeline plays the built-in team: every tick records its five outputs,
/// the radio bytes reach the simulated robots, and the same seed gives the
/// same record (the determinism contract, over the whole loop).
#[test]
fn pipeline_match_records_every_output_and_repeats_exactly() {
    use recorder::play::{Match, MatchSetup};
    let record = || {
        let preset = Preset::load("div-b").unwrap();
        let setup = MatchSetup::new(preset, 5, Team::Blue, OpponentStyle::Balanced);
        let mut game = Match::new(setup).unwrap();
        let mut out = Vec::new();
        game.run_until(TimeNs::from_secs(6), &mut |e| {
            out.push(e);
            Ok::<(), ()>(())
        })
        .unwrap();
        (out, game.result())
    };
    let (a, result) = record();
    let count = |f: Family| a.iter().filter(|e| e.message.family() == f).count();
    let ticks = count(Family::Tick);
    assert!(ticks >= 170, "{ticks} ticks in 6 s");
    for f in [Family::World, Family::Decision, Family::Commands, Family::Radio] {
        assert_eq!(count(f), ticks, "{f:?}");
    }
    assert!(count(Family::Detections) > 1000);
    assert_eq!(result.radio_errors, 0);
    assert!(result.radio_sent > 0);
    // The robots moved on our commands: at least one of ours is away from its kick-off spot.
    let moved = a.iter().any(|e| match &e.message {
        Message::Commands(c) => c.commands.iter().any(|c| c.forward_mm_per_s.abs() > 300.0),
        _ => false,
    });
    assert!(moved);
    let (b, _) = record();
    assert!(a == b, "two runs of the same seed differ");
}
