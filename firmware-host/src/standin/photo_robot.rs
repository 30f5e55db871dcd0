//! A Fetch stand-in for trying the real-camera pipeline without a robot: it streams one photo as the
//! head camera (sensor_msgs/Image) with a registered point cloud of a flat table under it, publishes
//! joint states, and accepts every arm, torso, head and gripper goal, on the same keys and in the same
//! encodings as the real robot behind zenoh-bridge-ros1. Questions are answered from a script.

use std::collections::VecDeque;
use std::time::Duration;

use image::RgbImage;
use invigorate_motion::Kinematics;
use invigorate_transport::ros1::{self, status, ActionOutcome, PointCloud};
use invigorate_transport::{keys, qos};

pub struct PhotoRobot {
    pub photo: RgbImage,
    pub kin: Kinematics,
    /// Replies to the robot's questions, in order, "no" once they run out; None: somebody else
    /// answers (a person at the terminal).
    pub replies: Option<VecDeque<String>>,
    /// What it says to the open question (`act::OPEN_QUESTION`); None: it leaves that one to
    /// somebody else (a test's person, the terminal).
    pub open_reply: Option<String>,
    /// Table surface seen in the photo (base frame): x from the far edge at the image top to the near
    /// edge at the bottom, y from left to right, everything at height z.
    pub table: TablePlane,
    pub camera: CameraTiming,
    /// How long each controller takes to answer a goal.
    pub result_delay: Duration,
    /// The capture stamp of every frame sent, in order (what a test checks percepts against).
    pub frames_sent: std::sync::Arc<std::sync::Mutex<Vec<u64>>>,
    /// Objects a grasp takes off the photo (`bench --photos`): when the gripper closes over one, it
    /// is painted out of the image from then on. Empty: every grasp leaves the photo as it is.
    pub removable: Vec<Removable>,
    /// The boxes taken off so far, in order.
    pub removed: std::sync::Arc<std::sync::Mutex<Vec<[f64; 4]>>>,
    /// The image pixel below the gripper at every close, in order.
    pub closed_at: std::sync::Arc<std::sync::Mutex<Vec<[f64; 2]>>>,
    /// Where the arm is when it starts (tucked; a test leaves it where an episode ended).
    pub arm: invigorate_motion::kinematics::ArmConfig,
    /// Fault tests: the head controller aborts every goal (GOAL_TOLERANCE_VIOLATED).
    pub abort_head: bool,
    /// Its login where the appliance requires one (its user needs the bridge role, and the speech
    /// role for the scripted person's answers).
    pub login: invigorate_transport::ZenohAuth,
}

/// An object a grasp can take off the photo: its box (image pixels), and the boxes of what it lies
/// on (topmost first), which show where it covered them once it is gone.
#[derive(Clone, Debug, PartialEq)]
pub struct Removable {
    pub bbox: [f64; 4],
    pub keep: Vec<[f64; 4]>,
}

/// The pixel (x, y) lies in box b (image pixels, right and bottom edges out).
pub fn inside(b: &[f64; 4], x: f64, y: f64) -> bool {
    x >= b[0] && x < b[2] && y >= b[1] && y < b[3]
}

/// The per-channel median of the pixels of `photo` in `[x0, x1) x [y0, y1)` (clipped to the image)
/// that `counts` accepts; None where it accepts none.
fn median_colour(
    photo: &RgbImage,
    [x0, y0, x1, y1]: [i64; 4],
    counts: impl Fn(f64, f64) -> bool,
) -> Option<image::Rgb<u8>> {
    let (w, h) = (photo.width() as i64, photo.height() as i64);
    let mut ch: [Vec<u8>; 3] = Default::default();
    for y in y0.max(0)..y1.min(h) {
        for x in x0.max(0)..x1.min(w) {
            if counts(x as f64 + 0.5, y as f64 + 0.5) {
                let p = photo.get_pixel(x as u32, y as u32).0;
                (0..3).for_each(|k| ch[k].push(p[k]));
            }
        }
    }
    if ch[0].is_empty() {
        return None;
    }
    Some(image::Rgb(std::array::from_fn(|k| {
        let v = &mut ch[k];
        v.sort_unstable();
        v[v.len() / 2]
    })))
}

/// Paints `r.bbox` out of `photo`: where a box of `r.keep` holds the pixel, with the median colour
/// of what shows of that object outside `r.bbox` (the first such box: the topmost), elsewhere with
/// the median colour of a ring just outside `r.bbox` (the table around the object). A kept object
/// that shows nowhere outside `r.bbox` keeps its pixels (nothing tells what it looks like).
pub fn erase(photo: &mut RgbImage, r: &Removable) {
    let b = r.bbox;
    let px = |b: [f64; 4]| {
        [
            b[0] as i64,
            b[1] as i64,
            b[2].ceil() as i64,
            b[3].ceil() as i64,
        ]
    };
    let [x0, y0, x1, y1] = px(b);
    let ring = 6;
    let outside = |x, y| !inside(&b, x, y);
    let Some(table) = median_colour(photo, [x0 - ring, y0 - ring, x1 + ring, y1 + ring], outside)
    else {
        return;
    };
    let beneath: Vec<([f64; 4], Option<image::Rgb<u8>>)> = r
        .keep
        .iter()
        .map(|k| (*k, median_colour(photo, px(*k), outside)))
        .collect();
    let (w, h) = (photo.width() as i64, photo.height() as i64);
    for y in y0.max(0)..y1.min(h) {
        for x in x0.max(0)..x1.min(w) {
            let (cx, cy) = (x as f64 + 0.5, y as f64 + 0.5);
            let fill = match beneath.iter().find(|(k, _)| inside(k, cx, cy)) {
                Some((_, Some(c))) => *c,
                Some((_, None)) => continue,
                None => table,
            };
            photo.put_pixel(x as u32, y as u32, fill);
        }
    }
}

/// How the stand-in head camera streams.
#[derive(Clone, Copy, Debug)]
pub struct CameraTiming {
    /// One image and one cloud every `period`.
    pub period: Duration,
    /// Each frame was taken this long before it is sent (the driver's and the bridge's latency):
    /// its header stamp is the time of capture, as a real camera driver's is.
    pub age: Duration,
    /// The camera stops after this many frames (None: it never does).
    pub frames: Option<u64>,
}

impl Default for CameraTiming {
    fn default() -> Self {
        CameraTiming {
            period: Duration::from_millis(200),
            age: Duration::ZERO,
            frames: None,
        }
    }
}

#[derive(Clone, Copy, Debug)]
pub struct TablePlane {
    pub x_far: f64,
    pub x_near: f64,
    pub y_left: f64,
    pub y_right: f64,
    pub z: f64,
}

impl TablePlane {
    /// The image pixel a base-frame point on the table shows at (the inverse of `table_cloud`).
    pub fn pixel_of(&self, x: f64, y: f64, (w, h): (u32, u32)) -> (f64, f64) {
        let fu = (y - self.y_left) / (self.y_right - self.y_left);
        let fv = (x - self.x_far) / (self.x_near - self.x_far);
        (fu * w as f64, fv * h as f64)
    }
}

impl Default for TablePlane {
    fn default() -> Self {
        TablePlane {
            x_far: 0.95,
            x_near: 0.55,
            y_left: 0.35,
            y_right: -0.35,
            z: 0.75,
        }
    }
}

/// The cloud sent with a `w` x `h` photo: the table `t` at a quarter of the photo's resolution.
pub fn photo_cloud(t: &TablePlane, (w, h): (u32, u32)) -> PointCloud {
    table_cloud(t, w / 4, h / 4)
}

/// An organised cloud of `w` x `h` points in the base frame lying on `t`, registered to the photo.
pub fn table_cloud(t: &TablePlane, w: u32, h: u32) -> PointCloud {
    let mut points = Vec::with_capacity((w * h) as usize);
    for v in 0..h {
        for u in 0..w {
            let fu = (u as f64 + 0.5) / w as f64;
            let fv = (v as f64 + 0.5) / h as f64;
            points.push([
                (t.x_far + (t.x_near - t.x_far) * fv) as f32,
                (t.y_left + (t.y_right - t.y_left) * fu) as f32,
                t.z as f32,
            ]);
        }
    }
    PointCloud {
        stamp_ns: 0,
        frame_id: "base_link".into(),
        height: h,
        width: w,
        points,
    }
}

/// The photo as the head camera sends it (sensor_msgs/Image, rgb8) and a quarter-resolution table
/// cloud registered to it (PointCloud2 in the base frame, a 16th of the image's bytes).
pub fn camera_messages(photo: &RgbImage, table: &TablePlane) -> (Vec<u8>, Vec<u8>) {
    let (w, h) = (photo.width(), photo.height());
    let image = ros1::encode_image(&ros1::Image {
        seq: 0,
        stamp_ns: 0,
        frame_id: crate::appliance::real_perception::OPTICAL_FRAME.into(),
        height: h,
        width: w,
        encoding: "rgb8".into(),
        is_bigendian: 0,
        step: 3 * w,
        data: photo.as_raw().clone(),
    });
    (image, ros1::encode_point_cloud(&photo_cloud(table, (w, h))))
}

impl PhotoRobot {
    pub async fn run(
        mut self,
        session: zenoh::Session,
        namespace: String,
        mut stop: tokio::sync::watch::Receiver<bool>,
    ) -> anyhow::Result<()> {
        let crate::standin::sim_robot::RobotInputs {
            arm,
            gripper,
            head,
            torso: torso_goals,
            say,
        } = crate::standin::sim_robot::RobotInputs::subscribe(&session, &namespace).await?;
        let result_key =
            |a: keys::ActionTopics| keys::ros_key(a.result, &namespace, &a.result_topic());
        let put = |key: String, payload: Vec<u8>| {
            let s = session.clone();
            async move {
                s.put(key, payload)
                    .await
                    .map_err(|e| anyhow::anyhow!("{e}"))
            }
        };
        // A controller's result, `result_delay` after its goal; the camera and joint states go on
        // meanwhile, as on the robot.
        let delay = self.result_delay;
        let reply = |key, payload| super::reply_after(&session, key, payload, delay);
        let (mut image, mut cloud) = camera_messages(&self.photo, &self.table);
        let mut arm_q = self.arm;
        let mut torso = self.kin.cfg.poses.tuck_torso;
        let mut head_q = [0.0, 0.8];
        // The camera at 5 Hz by default (a photo's image and a cloud of a 16th of its bytes each),
        // joint states at 100 Hz.
        let mut ticker = tokio::time::interval(self.camera.period);
        ticker.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
        let mut joint_ticker = tokio::time::interval(Duration::from_millis(10));
        let mut sent = 0u64;
        // The robot's ROS time: epoch nanoseconds on its own (synchronised) clock.
        let ros_time = crate::runtime::Clock::wall();
        let ok = |goal| ActionOutcome {
            goal,
            status: status::SUCCEEDED,
            text: String::new(),
            error_code: 0,
        };
        loop {
            tokio::select! {
                _ = stop.changed() => break,
                _ = ticker.tick(), if self.camera.frames.is_none_or(|n| sent < n) => {
                    let ns = &namespace;
                    let taken = ros_time.now_ns().saturating_sub(self.camera.age.as_nanos() as u64);
                    ros1::set_header_stamp(&mut cloud, taken);
                    ros1::set_header_stamp(&mut image, taken);
                    qos::put_camera(&session, keys::ros_key(ros1::POINT_CLOUD2, ns, keys::HEAD_CAMERA_POINTS), cloud.clone()).await.map_err(|e| anyhow::anyhow!("{e}"))?;
                    qos::put_camera(&session, keys::ros_key(ros1::IMAGE, ns, keys::HEAD_CAMERA_IMAGE), image.clone()).await.map_err(|e| anyhow::anyhow!("{e}"))?;
                    sent += 1;
                    self.frames_sent.lock().expect("lock").push(taken);
                }
                _ = joint_ticker.tick() => {
                    let ns = &namespace;
                    let mut name = self.kin.joint_names();
                    name.extend([self.kin.cfg.torso.name.clone(), "head_pan_joint".into(), "head_tilt_joint".into()]);
                    let mut position = arm_q.to_vec();
                    position.extend([torso, head_q[0], head_q[1]]);
                    let js = ros1::JointState { stamp_ns: ros_time.now_ns(), velocity: vec![0.0; name.len()], name, position };
                    put(keys::ros_key(ros1::JOINT_STATE, ns, keys::JOINT_STATES), ros1::encode_joint_state(&js)).await?;
                }
                Ok(s) = arm.recv_async() => {
                    let Ok((goal, traj)) = ros1::decode_trajectory_goal(&s.payload().to_bytes()) else { continue };
                    if let Some(last) = traj.points.last() {
                        arm_q = std::array::from_fn(|i| last.positions[i]);
                    }
                    reply(result_key(keys::ARM), ros1::encode_trajectory_result(&ok(goal)));
                }
                Ok(s) = torso_goals.recv_async() => {
                    let Ok((goal, traj)) = ros1::decode_trajectory_goal(&s.payload().to_bytes()) else { continue };
                    if let Some(last) = traj.points.last().filter(|p| p.positions.len() == 1) {
                        torso = last.positions[0];
                    }
                    reply(result_key(keys::TORSO), ros1::encode_trajectory_result(&ok(goal)));
                }
                Ok(s) = head.recv_async() => {
                    let Ok((goal, traj)) = ros1::decode_trajectory_goal(&s.payload().to_bytes()) else { continue };
                    if let Some(last) = traj.points.last().filter(|p| p.positions.len() == 2) {
                        head_q = [last.positions[0], last.positions[1]];
                    }
                    let o = if self.abort_head {
                        ActionOutcome { goal, status: status::ABORTED, text: "goal tolerance violated".into(), error_code: -5 }
                    } else {
                        ok(goal)
                    };
                    reply(result_key(keys::HEAD), ros1::encode_trajectory_result(&o));
                }
                Ok(s) = gripper.recv_async() => {
                    let Ok((goal, position, _)) = ros1::decode_gripper_goal(&s.payload().to_bytes()) else { continue };
                    // Every close holds the photographed object, answered the Fetch's way.
                    let closing = position < 0.05;
                    if closing && self.take_off_the_photo(torso, &arm_q) {
                        (image, cloud) = camera_messages(&self.photo, &self.table);
                    }
                    let g = ros1::GripperState { position: if closing { 0.04 } else { position }, effort: 0.0, stalled: closing, reached_goal: !closing };
                    reply(result_key(keys::GRIPPER), ros1::encode_gripper_result(&ok(goal), &g));
                }
                Ok(s) = say.recv_async() => {
                    let Ok(text) = ros1::decode_string(&s.payload().to_bytes()) else { continue };
                    let reply = if text == crate::appliance::hand_over::OFFER && self.replies.is_some() {
                        // A scripted person takes what is held out to them.
                        "thank you".to_string()
                    } else if text == crate::appliance::act::OPEN_QUESTION {
                        let Some(r) = self.open_reply.clone() else { continue };
                        r
                    } else {
                        let Some(replies) = self.replies.as_mut().filter(|_| text.starts_with("Do you mean")) else {
                            continue;
                        };
                        replies.pop_front().unwrap_or_else(|| "no".into())
                    };
                    qos::put_control(&session, keys::ros_key(ros1::STRING, &namespace, keys::ANSWER), ros1::encode_string(&reply)).await.map_err(|e| anyhow::anyhow!("{e}"))?;
                }
            }
        }
        Ok(())
    }
}

impl PhotoRobot {
    /// The removable object under the closing gripper (the smallest box holding the point below
    /// it) leaves the photo; whether one did.
    fn take_off_the_photo(
        &mut self,
        torso: f64,
        arm_q: &invigorate_motion::kinematics::ArmConfig,
    ) -> bool {
        let p = self.kin.forward(torso, arm_q).translation.vector;
        let (u, v) = self
            .table
            .pixel_of(p.x, p.y, (self.photo.width(), self.photo.height()));
        self.closed_at.lock().expect("lock").push([u, v]);
        let area = |b: &[f64; 4]| (b[2] - b[0]) * (b[3] - b[1]);
        let Some(k) = (0..self.removable.len())
            .filter(|&k| inside(&self.removable[k].bbox, u, v))
            .min_by(|a, b| {
                area(&self.removable[*a].bbox).total_cmp(&area(&self.removable[*b].bbox))
            })
        else {
            return false;
        };
        let r = self.removable.remove(k);
        erase(&mut self.photo, &r);
        self.removed.lock().expect("lock").push(r.bbox);
        true
    }
}

/// The photo stand-in robot, connecting to the appliance on loopback `port`; it replies to questions
/// with `replies` in order, then "no" (None: it leaves the answers to somebody else).
pub async fn spawn_photo_robot(
    photo: image::RgbImage,
    port: u16,
    namespace: String,
    replies: Option<Vec<String>>,
) -> anyhow::Result<(
    zenoh::Session,
    tokio::sync::watch::Sender<bool>,
    tokio::task::JoinHandle<anyhow::Result<()>>,
)> {
    PhotoRobot::new(photo, replies).spawn(port, namespace).await
}

impl PhotoRobot {
    /// The stand-in for `photo` with the default table, camera (5 Hz) and prompt controllers.
    pub fn new(photo: image::RgbImage, replies: Option<Vec<String>>) -> Self {
        let kin = invigorate_motion::default_planner().kin;
        PhotoRobot {
            photo,
            arm: kin.cfg.poses.tuck,
            kin,
            replies: replies.map(Into::into),
            open_reply: None,
            table: TablePlane::default(),
            camera: CameraTiming::default(),
            result_delay: Duration::ZERO,
            frames_sent: Default::default(),
            removable: vec![],
            removed: Default::default(),
            closed_at: Default::default(),
            abort_head: false,
            login: Default::default(),
        }
    }

    /// Runs it on a session connecting to the appliance on loopback `port`.
    pub async fn spawn(
        self,
        port: u16,
        namespace: String,
    ) -> anyhow::Result<(
        zenoh::Session,
        tokio::sync::watch::Sender<bool>,
        tokio::task::JoinHandle<anyhow::Result<()>>,
    )> {
        let endpoint = format!("tcp/127.0.0.1:{port}");
        let session =
            invigorate_transport::ZenohSettings::peer_connecting_as(&endpoint, self.login.clone())
                .open()
                .await?;
        let (stop_tx, stop_rx) = tokio::sync::watch::channel(false);
        let task = tokio::spawn(self.run(session.clone(), namespace, stop_rx));
        Ok((session, stop_tx, task))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_point_of_the_table_cloud_maps_back_to_its_pixel() {
        let t = TablePlane::default();
        let (w, h) = (64, 48);
        let c = table_cloud(&t, w, h);
        for (u, v) in [(0u32, 0u32), (10, 7), (63, 47)] {
            let p = c.points[(v * w + u) as usize];
            let (x, y) = t.pixel_of(p[0] as f64, p[1] as f64, (w, h));
            assert!((x - (u as f64 + 0.5)).abs() < 1e-3 && (y - (v as f64 + 0.5)).abs() < 1e-3);
        }
    }

    #[test]
    fn an_erased_object_takes_the_table_s_colour_and_what_it_lay_on_shows() {
        // A grey table; a red knife [20, 20, 70, 40) lying across a blue box [30, 10, 50, 60).
        let mut img = RgbImage::from_pixel(100, 80, image::Rgb([120, 120, 120]));
        let paint = |img: &mut RgbImage, [x0, y0, x1, y1]: [u32; 4], c: [u8; 3]| {
            for y in y0..y1 {
                for x in x0..x1 {
                    img.put_pixel(x, y, image::Rgb(c));
                }
            }
        };
        paint(&mut img, [30, 10, 50, 60], [0, 0, 200]);
        paint(&mut img, [20, 20, 70, 40], [200, 0, 0]);
        let r = Removable {
            bbox: [20.0, 20.0, 70.0, 40.0],
            keep: vec![[30.0, 10.0, 50.0, 60.0]],
        };
        let mut erased = img.clone();
        erase(&mut erased, &r);
        // Beside the box the table shows, over it the box's own colour; nothing red is left.
        assert_eq!(erased.get_pixel(25, 25).0, [120, 120, 120]);
        assert_eq!(erased.get_pixel(69, 39).0, [120, 120, 120]);
        assert_eq!(erased.get_pixel(40, 30).0, [0, 0, 200]);
        assert_eq!(erased.pixels().filter(|p| p.0 == [200, 0, 0]).count(), 0);
        // Outside the knife's box nothing changed.
        for (x, y) in [(19, 19), (40, 12), (40, 55), (70, 40)] {
            assert_eq!(erased.get_pixel(x, y), img.get_pixel(x, y), "({x}, {y})");
        }
        // A box wholly under the knife shows nowhere: its pixels are left as they were.
        let hidden = Removable {
            bbox: [20.0, 20.0, 70.0, 40.0],
            keep: vec![[30.0, 25.0, 40.0, 35.0]],
        };
        let mut erased = img.clone();
        erase(&mut erased, &hidden);
        assert_eq!(erased.get_pixel(35, 30).0, [200, 0, 0]);
        assert_eq!(erased.get_pixel(25, 25).0, [120, 120, 120]);
    }
}
