//! A stand-in for R-Net on real images until the relation network lands: blocking relations from
//! the point cloud. Two objects whose image boxes overlap are stacked, the higher on the lower, when
//! their points stand at clearly different heights and the points where the boxes overlap stand at
//! the higher one's height: what the camera sees there is the object on top. A tall object standing
//! behind a low one fails the second test (the low one hides the overlap) and counts as unrelated.
//! Overlapping boxes at the same height are side by side; boxes apart are unrelated. Scores are the
//! same `[parent, child, none]` vectors R-Net will emit, with fixed confidences (this rule knows
//! nothing of how sure it should be).

use invigorate_msg::{ObjectId, RelationScore};

/// Heights (metres, base frame) closer than this are "the same level".
pub const SAME_LEVEL_M: f64 = 0.015;

const STACKED: [f64; 3] = [0.75, 0.10, 0.15];
const UNKNOWN: [f64; 3] = [0.15, 0.15, 0.70];
const APART: [f64; 3] = [0.03, 0.03, 0.94];

/// The overlap of two image boxes, if they overlap.
pub fn intersection(a: &[f64; 4], b: &[f64; 4]) -> Option<[f64; 4]> {
    let r = [
        a[0].max(b[0]),
        a[1].max(b[1]),
        a[2].min(b[2]),
        a[3].min(b[3]),
    ];
    (r[2] > r[0] && r[3] > r[1]).then_some(r)
}

/// Relation scores for every pair `(i < j)` of `ids`, from their boxes, the median height of the
/// points inside each box (None: no valid points), and `overlap_height`: the median height of the
/// points inside a box (used for the boxes' intersections).
pub fn stacked_relations(
    ids: &[ObjectId],
    boxes: &[[f64; 4]],
    heights: &[Option<f64>],
    overlap_height: &dyn Fn([f64; 4]) -> Option<f64>,
) -> Vec<RelationScore> {
    let mut out = vec![];
    for i in 0..ids.len() {
        for j in i + 1..ids.len() {
            let Some(overlap) = intersection(&boxes[i], &boxes[j]) else {
                out.push(RelationScore {
                    a: ids[i],
                    b: ids[j],
                    scores: APART,
                });
                continue;
            };
            // The overlap shows the upper object: its height is the higher one's, not the lower's.
            let shows = |upper: f64, lower: f64| {
                overlap_height(overlap).is_some_and(|h| (h - upper).abs() < (h - lower).abs())
            };
            let scores = match (heights[i], heights[j]) {
                (Some(a), Some(b)) if b - a > SAME_LEVEL_M && shows(b, a) => STACKED, // i under j
                (Some(a), Some(b)) if a - b > SAME_LEVEL_M && shows(a, b) => {
                    [STACKED[1], STACKED[0], STACKED[2]] // i on j
                }
                (Some(_), Some(_)) => [0.05, 0.05, 0.90],
                _ => UNKNOWN,
            };
            out.push(RelationScore {
                a: ids[i],
                b: ids[j],
                scores,
            });
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stacks_side_by_side_and_apart() {
        let boxes = [
            [0.0, 0.0, 100.0, 100.0],
            [50.0, 50.0, 150.0, 150.0],
            [300.0, 0.0, 400.0, 100.0],
            [60.0, 0.0, 120.0, 60.0],
        ];
        let h = [Some(0.78), Some(0.83), Some(0.80), Some(0.785)];
        // The overlaps show the higher object.
        let top = |b: [f64; 4]| Some(if b[1] >= 50.0 { 0.83 } else { 0.785 });
        let r = stacked_relations(&[1, 2, 3, 4], &boxes, &h, &top);
        let of = |a, b| r.iter().find(|s| (s.a, s.b) == (a, b)).unwrap().scores;
        assert_eq!(of(1, 2), [0.75, 0.10, 0.15]); // 2 stands 5 cm higher on 1
        assert_eq!(of(2, 4), [0.10, 0.75, 0.15]); // 2 on 4
        assert_eq!(of(1, 4), [0.05, 0.05, 0.90]); // 5 mm apart in height: side by side
        assert_eq!(of(1, 3), APART);
        let r = stacked_relations(&[1, 2], &boxes[..2], &[None, Some(0.8)], &top);
        assert_eq!(r[0].scores, UNKNOWN);
        assert_eq!(r.len(), 1);
    }

    #[test]
    fn a_tall_object_behind_a_low_one_is_not_on_it() {
        // A bottle (median 0.85) stands behind a cup (0.76); their boxes overlap, but the overlap shows
        // the cup in front (0.77), not the bottle.
        let boxes = [[100.0, 100.0, 160.0, 160.0], [110.0, 20.0, 150.0, 130.0]];
        let r = stacked_relations(&[1, 2], &boxes, &[Some(0.76), Some(0.85)], &|_| Some(0.77));
        assert_eq!(r[0].scores, [0.05, 0.05, 0.90]);
        // The same boxes with the overlap at the bottle's height: the bottle lies on the cup.
        let r = stacked_relations(&[1, 2], &boxes, &[Some(0.76), Some(0.85)], &|_| Some(0.84));
        assert_eq!(r[0].scores, STACKED);
        // No points in the overlap: no evidence of stacking.
        let r = stacked_relations(&[1, 2], &boxes, &[Some(0.76), Some(0.85)], &|_| None);
        assert_eq!(r[0].scores, [0.05, 0.05, 0.90]);
        assert_eq!(
            intersection(&boxes[0], &boxes[1]),
            Some([110.0, 100.0, 150.0, 130.0])
        );
        assert_eq!(intersection(&boxes[0], &[0.0, 0.0, 50.0, 50.0]), None);
    }
}
