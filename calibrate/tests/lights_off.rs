//! Calibrating a simulator frame under `lights-off` from an empty calibration,
//! as a person does it: click on each colour in the image, make a region of the
//! samples for its label, and the same for the carpet as background; vision
//! then finds every robot in the frame.

mod common;

use calibrate::Session;

fn calibrate_by_clicking(session: &mut Session, label: &str, points: &[(f64, f64)], radius_px: f64, margin: u8) {
    assert!(!points.is_empty(), "nothing to click for {label}");
    session.set_active_label_by_name(label).unwrap();
    session.clear_samples();
    for &(x, y) in points {
        session.sample(x, y, radius_px);
    }
    session.region_from_samples(margin).unwrap();
}

#[test]
fn a_lights_off_frame_calibrated_from_scratch_finds_every_robot() {
    let (mut session, preset, truth) = common::empty_session();
    let spots = common::spots(&preset, &truth);
    let expected = common::robots_in_view(&preset, &truth);
    assert!(expected.len() >= 4, "the frame shows {} robots", expected.len());
    assert!(session.preview().detections.as_ref().unwrap().robots.is_empty(), "nothing drawn finds nothing");

    calibrate_by_clicking(&mut session, "blue", &spots.blue, 2.0, 1);
    calibrate_by_clicking(&mut session, "pink", &spots.pink, 1.5, 1);
    calibrate_by_clicking(&mut session, "green", &spots.green, 1.5, 1);
    calibrate_by_clicking(&mut session, "orange", &spots.orange, 1.0, 1);
    let preview = session.preview();
    let found = &preview.detections.as_ref().unwrap().robots;
    eprintln!("found {:?}", found.iter().map(|r| (r.team, r.robot_id)).collect::<Vec<_>>());
    for (team, id, x_mm, y_mm) in &expected {
        let hit = found.iter().find(|r| r.team == *team && r.robot_id == *id);
        let Some(r) = hit else { panic!("robot {team:?} {id} at ({x_mm:.0}, {y_mm:.0}) not found; found {found:?}") };
        assert!((r.x_mm - x_mm).hypot(r.y_mm - y_mm) < 30.0, "{team:?} {id} at ({:.0}, {:.0})", r.x_mm, r.y_mm);
    }
    assert_eq!(found.len(), expected.len(), "no false robots: {found:?}");
    assert_eq!(preview.detections.as_ref().unwrap().balls.len(), 1, "the ball");
}

/// Regression: clicks a pixel or so off a marker's centre took in carpet and
/// robot-top pixels at its rim, and the region made of them covered half the
/// hue circle, so the carpet came out orange and no robot was found.
#[test]
fn clicks_a_pixel_off_the_marker_centres_still_calibrate() {
    let (mut session, preset, truth) = common::empty_session();
    let spots = common::spots(&preset, &truth);
    let expected = common::robots_in_view(&preset, &truth);
    let off = |v: &[(f64, f64)]| -> Vec<(f64, f64)> {
        v.iter()
            .enumerate()
            .map(|(i, p)| if i % 2 == 0 { (p.0 + 1.2, p.1 - 0.8) } else { (p.0 - 0.9, p.1 + 1.1) })
            .collect()
    };
    calibrate_by_clicking(&mut session, "blue", &off(&spots.blue), 1.5, 1);
    calibrate_by_clicking(&mut session, "pink", &off(&spots.pink), 1.5, 1);
    calibrate_by_clicking(&mut session, "green", &off(&spots.green), 1.5, 1);
    calibrate_by_clicking(&mut session, "orange", &off(&spots.orange), 1.5, 1);
    for r in &session.calibration().regions {
        let hue_span = (i32::from(r.hue[1]) - i32::from(r.hue[0])).rem_euclid(64);
        assert!(hue_span <= 12, "{r:?} spans {hue_span} hue bins");
    }
    let found = &session.preview().detections.as_ref().unwrap().robots;
    assert_eq!(found.len(), expected.len(), "{found:?}");
}
