//! Properties of every ROS 1 decoder, bounded to run in the normal test run: no input panics,
//! however damaged; no decoder allocates more than a small multiple of its input (a length field
//! claiming gigabytes is refused, not allocated); and valid messages round trip exactly.
//! The allocation bound is measured with a counting global allocator in this test binary (the peak
//! of the bytes a decoder holds).

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use invigorate_transport::ros1;
use proptest::prelude::*;

/// Tracks the bytes live, and their peak, of the thread that set `COUNTING` (other test threads
/// allocate meanwhile and are not counted); one decoder at a time (`LOCK`).
struct Counting;

thread_local! {
    static COUNTING: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

fn counting() -> bool {
    COUNTING.try_with(|c| c.get()).unwrap_or(false)
}

static LIVE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);
static LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn grew(by: usize) {
    let now = LIVE.fetch_add(by, Ordering::SeqCst) + by;
    PEAK.fetch_max(now, Ordering::SeqCst);
}

fn shrank(by: usize) {
    // Frees of what was allocated before counting began would go below zero: floor at zero.
    let _ = LIVE.fetch_update(Ordering::SeqCst, Ordering::SeqCst, |v| {
        Some(v.saturating_sub(by))
    });
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        if counting() {
            grew(l.size());
        }
        System.alloc(l)
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        if counting() {
            shrank(l.size());
        }
        System.dealloc(p, l)
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, new: usize) -> *mut u8 {
        if counting() {
            // Old and new blocks both live while the contents move.
            grew(new);
            shrank(l.size());
        }
        System.realloc(p, l, new)
    }
}

#[global_allocator]
static ALLOC: Counting = Counting;

/// Every decoder, by name, on `b`: Ok or a decode error, never a panic. Returns the peak of the
/// bytes it held allocated.
fn decode_all(b: &[u8]) -> Vec<(&'static str, usize)> {
    let _one_at_a_time = LOCK.lock().unwrap_or_else(|e| e.into_inner());
    let mut out = vec![];
    macro_rules! each {
        ($($name:literal => $f:expr),* $(,)?) => {$(
            LIVE.store(0, Ordering::SeqCst);
            PEAK.store(0, Ordering::SeqCst);
            COUNTING.with(|c| c.set(true));
            let r = std::panic::catch_unwind(|| { let _ = $f(b); });
            COUNTING.with(|c| c.set(false));
            assert!(r.is_ok(), "{} panicked on {} bytes: {:02x?}", $name, b.len(), &b[..b.len().min(64)]);
            out.push(($name, PEAK.load(Ordering::SeqCst)));
        )*};
    }
    each!(
        "goal_id" => ros1::decode_goal_id,
        "trajectory_goal" => ros1::decode_trajectory_goal,
        "trajectory_result" => ros1::decode_trajectory_result,
        "gripper_goal" => ros1::decode_gripper_goal,
        "gripper_result" => ros1::decode_gripper_result,
        "string" => ros1::decode_string,
        "joint_state" => ros1::decode_joint_state,
        "image" => ros1::decode_image,
        "point_cloud" => ros1::decode_point_cloud,
        "header_stamp" => |b| ros1::header_stamp("test", b),
    );
    out
}

/// Peak allocation allowed for an input of `n` bytes: 16 times it plus a fixed 4 kB. The worst
/// honest case is a list of empty strings (4 input bytes each become a 24-byte `String`, in a `Vec`
/// that doubles as it grows); a cloud's points are at most 3 times their data.
fn budget(n: usize) -> usize {
    16 * n + 4096
}

fn check(b: &[u8]) {
    for (name, bytes) in decode_all(b) {
        assert!(
            bytes <= budget(b.len()),
            "{name} asked for {bytes} bytes on a {}-byte input",
            b.len()
        );
    }
}

/// Valid encodings of every message kind, as seeds to damage.
fn seeds() -> Vec<Vec<u8>> {
    let goal = ros1::GoalId {
        stamp_ns: 1_765_000_000_000_000_123,
        id: "invigorate-00-1".into(),
    };
    let traj = invigorate_msg::JointTrajectory {
        joint_names: vec!["a".into(), "b".into()],
        points: vec![invigorate_msg::TrajectoryPoint {
            positions: vec![0.1, 0.2],
            velocities: vec![0.0, 0.0],
            accelerations: vec![0.0, 0.0],
            time_from_start: 1.5,
        }],
    };
    let outcome = ros1::ActionOutcome {
        goal: goal.clone(),
        status: ros1::status::SUCCEEDED,
        text: "ok".into(),
        error_code: 0,
    };
    let g = ros1::GripperState {
        position: 0.04,
        effort: 60.0,
        stalled: true,
        reached_goal: false,
    };
    vec![
        ros1::encode_goal_id(&goal),
        ros1::encode_trajectory_goal(&goal, &traj),
        ros1::encode_trajectory_result(&outcome),
        ros1::encode_gripper_goal(&goal, 0.0, 60.0),
        ros1::encode_gripper_result(&outcome, &g),
        ros1::encode_string("yes"),
        ros1::encode_joint_state(&ros1::JointState {
            stamp_ns: 5,
            name: vec!["j".into()],
            position: vec![0.5],
            velocity: vec![0.0],
        }),
        ros1::encode_image(&ros1::Image {
            seq: 1,
            stamp_ns: 2,
            frame_id: "cam".into(),
            height: 2,
            width: 2,
            encoding: "rgb8".into(),
            is_bigendian: 0,
            step: 6,
            data: vec![7; 12],
        }),
        ros1::encode_point_cloud(&ros1::PointCloud {
            stamp_ns: 3,
            frame_id: "base_link".into(),
            height: 2,
            width: 2,
            points: vec![[1.0, 2.0, 3.0]; 4],
        }),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 512, ..ProptestConfig::default() })]

    #[test]
    fn arbitrary_bytes_never_panic_nor_overallocate(b in proptest::collection::vec(any::<u8>(), 0..600)) {
        check(&b);
    }

    /// A valid message with bytes overwritten (length fields included), cut short or extended.
    #[test]
    fn damaged_messages_never_panic_nor_overallocate(
        k in 0usize..9,
        edits in proptest::collection::vec((any::<usize>(), any::<u8>()), 0..8),
        cut in any::<usize>(),
        tail in proptest::collection::vec(any::<u8>(), 0..16),
    ) {
        let mut b = seeds()[k].clone();
        for (at, v) in edits {
            let n = b.len();
            b[at % n] = v;
        }
        b.truncate(cut % (b.len() + 1));
        b.extend(tail);
        check(&b);
    }

    /// Huge length claims in every 4-byte slot of a valid message are refused without allocating them.
    #[test]
    fn a_length_field_claiming_gigabytes_is_refused_not_allocated(k in 0usize..9, slot in any::<usize>(), n in 1u32 << 24..u32::MAX) {
        let mut b = seeds()[k].clone();
        let at = slot % (b.len() - 3);
        b[at..at + 4].copy_from_slice(&n.to_le_bytes());
        check(&b);
    }

    #[test]
    fn joint_states_and_strings_round_trip_exactly(
        stamp in any::<u64>(),
        names in proptest::collection::vec("[a-z_]{0,12}", 0..8),
        text in ".{0,40}",
    ) {
        let n = names.len();
        let js = ros1::JointState {
            // ROS time holds its seconds in a u32.
            stamp_ns: stamp % (u32::MAX as u64 * 1_000_000_000),
            name: names,
            position: (0..n).map(|i| i as f64 * 0.25 - 1.0).collect(),
            velocity: vec![0.0; n],
        };
        prop_assert_eq!(ros1::decode_joint_state(&ros1::encode_joint_state(&js)).unwrap(), js);
        prop_assert_eq!(ros1::decode_string(&ros1::encode_string(&text)).unwrap(), text);
    }
}

#[test]
fn every_seed_decodes_and_stays_within_the_budget() {
    for (k, s) in seeds().iter().enumerate() {
        let costs = decode_all(s);
        assert!(
            costs.iter().all(|(_, bytes)| *bytes <= budget(s.len())),
            "seed {k}: {costs:?}"
        );
    }
    // Each seed decodes, by its own type's decoder, to what was encoded (spot values).
    let s = seeds();
    assert_eq!(ros1::decode_goal_id(&s[0]).unwrap().id, "invigorate-00-1");
    let (g, t) = ros1::decode_trajectory_goal(&s[1]).unwrap();
    assert_eq!(
        (g.id.as_str(), t.points[0].time_from_start),
        ("invigorate-00-1", 1.5)
    );
    assert_eq!(ros1::decode_trajectory_result(&s[2]).unwrap().text, "ok");
    assert_eq!(ros1::decode_gripper_goal(&s[3]).unwrap().2, 60.0);
    assert!(ros1::decode_gripper_result(&s[4]).unwrap().1.stalled);
    assert_eq!(ros1::decode_string(&s[5]).unwrap(), "yes");
    assert_eq!(ros1::decode_joint_state(&s[6]).unwrap().position, [0.5]);
    assert_eq!(ros1::decode_image(&s[7]).unwrap().data, [7; 12]);
    assert_eq!(
        ros1::decode_point_cloud(&s[8]).unwrap().points,
        [[1.0, 2.0, 3.0]; 4]
    );
    assert_eq!(ros1::header_stamp("test", &s[7]), Ok(2));
    // The counter counts: decoding the image seed copies its 12 data bytes and more.
    let image = &seeds()[7];
    let (_, bytes) = decode_all(image)
        .into_iter()
        .find(|(n, _)| *n == "image")
        .unwrap();
    assert!(bytes >= 12, "{bytes}");
}
