//! Kinematics, IK and trajectories against hand computations and their own promises.

use invigorate_motion::kinematics::{top_down, ArmConfig};
use invigorate_motion::motions::{POS_TOL, ROT_TOL};
use invigorate_motion::trajectory::check_limits;
use invigorate_motion::{default_planner, FetchConfig, GraspTarget, MotionError};
use invigorate_msg::ControllerCommand;
use nalgebra::{Matrix3, Vector3};
use rand::{Rng, SeedableRng};

/// An independent FK with plain rotation matrices, written from the URDF table (every rpy 0).
fn hand_fk(torso: f64, q: &ArmConfig) -> (Vector3<f64>, Matrix3<f64>) {
    let rot = |axis: char, a: f64| {
        let (c, s) = (a.cos(), a.sin());
        match axis {
            'x' => Matrix3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c),
            'y' => Matrix3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c),
            _ => Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0),
        }
    };
    let chain = [
        ([0.119525, 0.0, 0.34858], 'z'),
        ([0.117, 0.0, 0.06], 'y'),
        ([0.219, 0.0, 0.0], 'x'),
        ([0.133, 0.0, 0.0], 'y'),
        ([0.197, 0.0, 0.0], 'x'),
        ([0.1245, 0.0, 0.0], 'y'),
        ([0.1385, 0.0, 0.0], 'x'),
    ];
    let mut p = Vector3::new(-0.086875, 0.0, 0.37743 + torso);
    let mut r = Matrix3::identity();
    for (i, (o, axis)) in chain.iter().enumerate() {
        p += r * Vector3::new(o[0], o[1], o[2]);
        r *= rot(*axis, q[i]);
    }
    p += r * Vector3::new(0.16645, 0.0, 0.0);
    (p, r)
}

#[test]
fn forward_kinematics_of_the_zero_pose() {
    let p = default_planner();
    let f = p.kin.forward(0.1, &[0.0; 7]);
    // Every link offset along x, the two z offsets stacked on the torso.
    let x = -0.086875 + 0.119525 + 0.117 + 0.219 + 0.133 + 0.197 + 0.1245 + 0.1385 + 0.16645;
    let z = 0.37743 + 0.1 + 0.34858 + 0.06;
    assert!(
        (f.translation.vector - Vector3::new(x, 0.0, z)).norm() < 1e-12,
        "{f}"
    );
    assert!(f.rotation.angle() < 1e-12);
}

#[test]
fn forward_kinematics_of_the_tuck_pose_matches_the_hand_chain() {
    let p = default_planner();
    let tuck = p.kin.cfg.poses.tuck;
    let torso = p.kin.cfg.poses.tuck_torso;
    let f = p.kin.forward(torso, &tuck);
    let (hp, hr) = hand_fk(torso, &tuck);
    assert!((f.translation.vector - hp).norm() < 1e-12);
    assert!((f.rotation.to_rotation_matrix().matrix() - hr).norm() < 1e-12);
    // Tucked: the gripper sits close to the body, inside the base footprint's reach.
    assert!(hp.x.abs() < 0.35 && hp.y.abs() < 0.35, "{hp}");
}

#[test]
fn jacobian_matches_finite_differences() {
    let p = default_planner();
    let q = [0.3, -0.2, 0.5, 1.1, -0.4, 0.9, 0.2];
    let j = p.kin.jacobian(0.2, &q);
    let h = 1e-6;
    let f0 = p.kin.forward(0.2, &q);
    for k in 0..7 {
        let mut qk = q;
        qk[k] += h;
        let f1 = p.kin.forward(0.2, &qk);
        let dv = (f1.translation.vector - f0.translation.vector) / h;
        let dw = (f1.rotation * f0.rotation.inverse()).scaled_axis() / h;
        for r in 0..3 {
            assert!((j[(r, k)] - dv[r]).abs() < 1e-5, "v {r},{k}");
            assert!((j[(r + 3, k)] - dw[r]).abs() < 1e-5, "w {r},{k}");
        }
    }
}

#[test]
fn ik_round_trips_1000_reachable_table_poses() {
    let p = default_planner();
    let torso = p.kin.cfg.poses.work_torso;
    let seeds = [p.kin.cfg.poses.ready, p.kin.cfg.poses.tuck];
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(42);
    let (mut tested, mut worst_p, mut worst_r) = (0, 0.0f64, 0.0f64);
    while tested < 1000 {
        let pose = p
            .kin
            .random_table_pose(torso, &mut |lo, hi| rng.gen_range(lo..hi));
        tested += 1;
        let sol = p
            .kin
            .inverse(&pose, torso, &seeds, POS_TOL, ROT_TOL)
            .unwrap_or_else(|e| panic!("pose {tested}: {e}"));
        let back = p.kin.forward(torso, &sol.q);
        let e = invigorate_motion::kinematics::pose_error(&back, &pose);
        assert!(p.kin.within_limits(&sol.q));
        worst_p = worst_p.max(e.fixed_rows::<3>(0).norm());
        worst_r = worst_r.max(e.fixed_rows::<3>(3).norm());
    }
    assert!(
        worst_p <= 1e-3 && worst_r <= 1e-2,
        "worst {worst_p} m, {worst_r} rad"
    );
}

#[test]
fn unreachable_poses_are_reported() {
    let p = default_planner();
    let far = top_down([2.0, 0.0, 0.8], 0.0);
    match p
        .kin
        .inverse(&far, 0.3, &[p.kin.cfg.poses.ready], POS_TOL, ROT_TOL)
    {
        Err(MotionError::Unreachable { position_error, .. }) => assert!(position_error > 0.5),
        other => panic!("expected unreachable, got {other:?}"),
    }
    let e = p
        .grasp(
            &p.kin.cfg.poses.tuck,
            0.3,
            &GraspTarget {
                position: [1.6, 0.9, 0.8],
                yaw: 0.0,
                width: 0.05,
            },
        )
        .unwrap_err();
    assert!(matches!(e, MotionError::Unreachable { .. }), "{e}");
    let nan = top_down([f64::NAN, 0.0, 0.8], 0.0);
    assert!(matches!(
        p.kin
            .inverse(&nan, 0.3, &[p.kin.cfg.poses.ready], POS_TOL, ROT_TOL),
        Err(MotionError::InvalidTarget(_))
    ));
}

#[test]
fn grasp_motion_is_within_limits_and_lasts_what_ruckig_says() {
    let p = default_planner();
    let torso = p.kin.cfg.poses.work_torso;
    let target = GraspTarget {
        position: [0.75, 0.1, 0.80],
        yaw: 0.4,
        width: 0.06,
    };
    let plan = p.grasp(&p.kin.cfg.poses.tuck, torso, &target).unwrap();
    assert!(
        matches!(plan.commands[0], ControllerCommand::Gripper { position, .. } if position == 0.1)
    );
    assert!(
        matches!(plan.commands[2], ControllerCommand::Gripper { position, .. } if position == 0.0)
    );
    let lim = p.arm_limits();
    for a in &plan.arm {
        check_limits(lim, &a.trajectory).unwrap();
        let pts = &a.trajectory.points;
        // Duration equals ruckig's own report, and the samples run at the controller rate.
        assert!((pts.last().unwrap().time_from_start - a.duration()).abs() < 1e-12);
        for w in pts.windows(2) {
            let dt = w[1].time_from_start - w[0].time_from_start;
            assert!(dt > 0.0 && dt <= 0.01 + 1e-12);
        }
        for pt in pts {
            for j in 0..7 {
                assert!(pt.velocities[j].abs() <= lim.velocity[j] * (1.0 + 1e-6));
                assert!(pt.accelerations[j].abs() <= lim.acceleration[j] * (1.0 + 1e-6));
            }
        }
        let end = pts.last().unwrap();
        assert!(end.velocities.iter().all(|v| v.abs() < 1e-9));
    }
    // The grasp configuration puts the gripper at the grasp point, fingers pointing down (straight, or
    // leaning in, at least 30 degrees below horizontal).
    let g = p.kin.forward(torso, &plan.waypoints[1]);
    assert!((g.translation.vector - Vector3::new(0.75, 0.1, 0.80)).norm() < 1e-3);
    let fingers = g.rotation * Vector3::x();
    assert!(
        fingers.z < -(30.0f64).to_radians().sin() + 1e-2,
        "{fingers}"
    );
    // The descent stays on the approach line through the grasp point (phase-synchronised segments).
    let approach = &plan.arm[0];
    let start =
        ((approach.segment_durations[0] + approach.segment_durations[1]) / 0.01) as usize + 1;
    let goal = g.translation.vector;
    for pt in &approach.trajectory.points[start..] {
        let q: ArmConfig = std::array::from_fn(|i| pt.positions[i]);
        let t = p.kin.forward(torso, &q).translation.vector;
        let along = (t - goal).dot(&fingers);
        let off = ((t - goal) - fingers * along).norm();
        assert!(
            off < 0.01,
            "descent leaves the line by {off} m at {} s",
            pt.time_from_start
        );
    }
}

#[test]
fn the_gripper_never_goes_below_the_table() {
    let p = default_planner();
    let torso = p.kin.cfg.poses.work_torso;
    let floor = p.kin.cfg.grasp.table_height + p.kin.cfg.grasp.table_clearance;
    // A flat object lying on the table: the grasp height is raised to the clearance.
    let plan = p
        .grasp(
            &p.kin.cfg.poses.tuck,
            torso,
            &GraspTarget {
                position: [0.7, -0.1, 0.70],
                yaw: 0.0,
                width: 0.02,
            },
        )
        .unwrap();
    for a in &plan.arm {
        for pt in &a.trajectory.points {
            let q: ArmConfig = std::array::from_fn(|i| pt.positions[i]);
            let t = p.kin.forward(torso, &q).translation;
            assert!(t.x < p.kin.cfg.grasp.table_front || t.z >= floor - 1e-6);
        }
    }
    let wide = p.grasp(
        &p.kin.cfg.poses.tuck,
        torso,
        &GraspTarget {
            position: [0.7, 0.0, 0.8],
            yaw: 0.0,
            width: 0.2,
        },
    );
    assert!(matches!(wide, Err(MotionError::InvalidTarget(_))));
}

#[test]
fn pointing_and_looking() {
    let p = default_planner();
    let torso = p.kin.cfg.poses.work_torso;
    let obj = [0.8, -0.2, 0.76];
    let plan = p.point_at(&p.kin.cfg.poses.ready, torso, obj).unwrap();
    let g = p.kin.forward(torso, plan.waypoints.last().unwrap());
    let fingers = g.rotation * Vector3::x();
    let to_obj = Vector3::from(obj) - g.translation.vector;
    assert!(
        (to_obj.norm() - 0.2).abs() < 2e-3 && (to_obj.normalize() - fingers).norm() < 2e-2,
        "{g}"
    );
    let (traj, [pan, tilt]) = p.look_at([0.0, 0.0], torso, obj).unwrap();
    assert!(pan < 0.0 && tilt > 0.3, "right and down: {pan} {tilt}");
    assert_eq!(
        traj.trajectory.joint_names,
        vec!["head_pan_joint", "head_tilt_joint"]
    );
    let (cam, axis) = p.kin.camera(torso, pan, tilt);
    let to = (Vector3::from(obj) - cam).normalize();
    assert!(
        to.dot(&axis) > (3.0f64).to_radians().cos(),
        "camera axis misses the point"
    );
    // The optical frame: its z axis is the camera's axis, its origin the camera; a point 0.5 m
    // ahead on the optical axis maps to base coordinates along that axis; image right (x) is the
    // robot's right (-y in base) when the head is not panned.
    let opt = p.kin.camera_optical_pose(torso, pan, tilt);
    assert!((opt.translation.vector - cam).norm() < 1e-12);
    assert!((opt.rotation * Vector3::z() - axis).norm() < 1e-12);
    let ahead = opt * nalgebra::Point3::new(0.0, 0.0, 0.5);
    assert!((ahead.coords - (cam + axis * 0.5)).norm() < 1e-12);
    let straight = p.kin.camera_optical_pose(torso, 0.0, 0.0);
    assert!((straight.rotation * Vector3::x() - Vector3::new(0.0, -1.0, 0.0)).norm() < 1e-12);
    assert!((straight.rotation * Vector3::y() - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-12);
    assert!(matches!(
        p.kin.look_at(torso, [-1.0, 0.0, 0.8]),
        Err(MotionError::OutOfLimits(_))
    ));
}

#[test]
fn the_tucked_arm_points_at_the_table_without_sweeping_through_it() {
    // From the tuck pose (the episode's first) the straight-down pointing pose's direct way to
    // these points sweeps the gripper through the table (z 0.34-0.72 m, the table at 0.72): the
    // planner used to give up there; it tries the other approach angles and a way down from
    // above, as a grasp comes.
    let p = default_planner();
    let poses = &p.kin.cfg.poses;
    let torso = poses.work_torso;
    // The table in front of the robot, every 10 cm (x 0.6-1.0 m, y -0.3-0.3 m), objects 3 cm tall:
    // 8 of these 35 before, 33 now (the far left corner, x 1.0 m and y 0.2-0.3 m, stays out).
    let table = (0..5).flat_map(|i| {
        (0..7).map(move |j| [0.6 + 0.1 * f64::from(i), -0.3 + 0.1 * f64::from(j), 0.75])
    });
    let mut pointed = 0;
    for obj in table {
        let Ok(plan) = p.point_at(&poses.tuck, torso, obj) else {
            assert!(obj[0] > 0.95 && obj[1] > 0.15, "{obj:?}");
            continue;
        };
        pointed += 1;
        let t = &plan.arm[0].trajectory;
        let first = &t.points[0].positions;
        assert!(first
            .iter()
            .zip(&poses.tuck)
            .all(|(a, b)| (a - b).abs() < 1e-9));
        // Every 10 ms of the way the fingers stay above the table top wherever they are over it.
        for pt in &t.points {
            let q: [f64; 7] = pt.positions.clone().try_into().unwrap();
            let g = p.kin.forward(torso, &q).translation.vector;
            let over = g.x > p.kin.cfg.grasp.table_front;
            assert!(
                !over || g.z > p.kin.cfg.grasp.table_height,
                "{obj:?}: {g:?}"
            );
        }
        let g = p.kin.forward(torso, plan.waypoints.last().unwrap());
        let to_obj = Vector3::from(obj) - g.translation.vector;
        assert!((to_obj.norm() - 0.2).abs() < 2e-3, "{obj:?}: {g}");
        assert!((to_obj.normalize() - g.rotation * Vector3::x()).norm() < 2e-2);
    }
    assert_eq!(pointed, 33);
}

#[test]
fn a_broken_config_is_named() {
    let text = invigorate_motion::FETCH_TOML;
    let truncated = &text[..text.len() / 2];
    let e = FetchConfig::from_toml(truncated).unwrap_err();
    assert!(e.to_string().starts_with("fetch config:"), "{e}");
}
