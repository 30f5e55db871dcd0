//! A stand-in for R-Net on real images until the relation network lands: blocking relations from
//! the point cloud. Two objects whose image boxes overlap and whose points stand at clearly different
//! heights are taken as stacked, the higher on the lower; overlapping boxes at the same height are
//! side by side; boxes apart are unrelated. Scores are the same `[parent, child, none]` vectors R-Net
//! will emit, with fixed confidences (this rule knows nothing of how sure it should be).

use invigorate_msg::{ObjectId, RelationScore};

use crate::pool::iou;

/// Heights (metres, base frame) closer than this are "the same level".
pub const SAME_LEVEL_M: f64 = 0.015;

const STACKED: [f64; 3] = [0.75, 0.10, 0.15];
const UNKNOWN: [f64; 3] = [0.15, 0.15, 0.70];
const APART: [f64; 3] = [0.03, 0.03, 0.94];

/// Relation scores for every pair `(i < j)` of `ids`, from their boxes and the median height of the
/// points inside each box (None: no valid points).
pub fn stacked_relations(
    ids: &[ObjectId],
    boxes: &[[f64; 4]],
    heights: &[Option<f64>],
) -> Vec<RelationScore> {
    let mut out = vec![];
    for i in 0..ids.len() {
        for j in i + 1..ids.len() {
            let overlap = iou(&boxes[i], &boxes[j]) > 0.0;
            let scores = match (overlap, heights[i], heights[j]) {
                (false, _, _) => APART,
                (true, Some(a), Some(b)) if b - a > SAME_LEVEL_M => STACKED, // i under j
                (true, Some(a), Some(b)) if a - b > SAME_LEVEL_M => {
                    [STACKED[1], STACKED[0], STACKED[2]] // i on j
                }
                (true, Some(_), Some(_)) => [0.05, 0.05, 0.90],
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
        let r = stacked_relations(&[1, 2, 3, 4], &boxes, &h);
        let of = |a, b| r.iter().find(|s| (s.a, s.b) == (a, b)).unwrap().scores;
        assert_eq!(of(1, 2), [0.75, 0.10, 0.15]); // 2 stands 5 cm higher on 1
        assert_eq!(of(2, 4), [0.10, 0.75, 0.15]); // 2 on 4
        assert_eq!(of(1, 4), [0.05, 0.05, 0.90]); // 5 mm apart in height: side by side
        assert_eq!(of(1, 3), APART);
        let r = stacked_relations(&[1, 2], &boxes[..2], &[None, Some(0.8)]);
        assert_eq!(r[0].scores, UNKNOWN);
        assert_eq!(r.len(), 1);
    }
}
