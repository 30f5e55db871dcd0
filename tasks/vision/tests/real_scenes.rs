//! The detector on the labelled real photos (../shared/data/real-scenes) with NanoDet's recipe: the
//! figures of shared/design/nanodet/DETECTOR-EVALUATION.md ("letterbox-aa / bgr_ms / gfl"), colour
//! names against the grounding expressions, re-scoring, and the object pool across frames.

mod common;

use invigorate_vision::eval::{self, ImageResult};
use invigorate_vision::nanodet::{preprocess, rescore, Detector};
use invigorate_vision::{pool, ObjectPool, Proposal};

fn detector() -> Detector {
    let mut d = Detector::load(&common::weights()).unwrap();
    d.cfg.decode.max_proposals = 100;
    d
}

#[test]
#[cfg_attr(
    not(real_scenes),
    ignore = "the real-scene group: no ../shared/data/real-scenes beside the repository, INVIGORATE_SHARED unset"
)]
fn recall_ap_and_false_positives_reach_the_evaluations_figures() {
    let scenes = common::real_scenes();
    let data = eval::load_dataset(&scenes).unwrap();
    assert_eq!(data.len(), 20);
    let report = |trim_border: bool| {
        let mut det = detector();
        det.cfg.trim_border = trim_border;
        let results: Vec<ImageResult> = data
            .iter()
            .map(|d| {
                let f = det
                    .detect(&preprocess::read_image(&d.path).unwrap())
                    .unwrap();
                ImageResult {
                    proposals: f.proposals,
                    detections: f.detections,
                }
            })
            .collect();
        eval::evaluate(&data, &results)
    };
    let at = |r: &eval::Report, k: usize| r.recall_at.iter().find(|x| x.0 == k).unwrap().1;
    let show = |name: &str, r: &eval::Report| {
        println!(
            "{name}: R@10 {:.3} R@20 {:.3} R@100 {:.3} agnAP {:.3} classR {:.3} mAP50 {:.3} FP {:.2}",
            at(r, 10),
            at(r, 20),
            at(r, 100),
            r.agnostic_ap50,
            r.class_recall,
            r.map50,
            r.fp_per_image_03
        )
    };
    // The square input, as the reference evaluation ran it.
    let r = report(false);
    show("square", &r);
    assert_eq!((r.objects, r.coco_objects), (107, 61));
    // The evaluation's figures (Pillow decoding): 75 / 85 / 89 %, agn AP50 50.5, class R 69 %, mAP50 41.0,
    // FP 3.10. This decoder (jpeg-decoder) differs by up to 3 levels per pixel; with Pillow's pixels the
    // same pipeline gives 41.0 (BENCHMARKS.md), here 40.5: a 0.5 margin is allowed on mAP50 only.
    assert!(at(&r, 10) >= 80.0 / 107.0 - 1e-9, "R@10 {}", at(&r, 10));
    assert!(at(&r, 20) >= 0.85 - 1e-9, "R@20 {}", at(&r, 20));
    assert!(at(&r, 100) >= 0.88, "R@100 {}", at(&r, 100));
    assert!(r.agnostic_ap50 >= 0.50, "agn AP50 {}", r.agnostic_ap50);
    assert!(
        r.class_recall >= 42.0 / 61.0 - 1e-9,
        "class recall {}",
        r.class_recall
    );
    assert!(r.map50 >= 0.40, "mAP50 {}", r.map50);
    assert!(r.fp_per_image_03 <= 3.15, "FP/img {}", r.fp_per_image_03);
    // The appliance's input (black border trimmed): the network sees less black above and below the
    // photo, which moves some scores; the 20 proposals the appliance keeps find as many objects, and
    // the rest stays within an object (3 points of AP) of the square's.
    let t = report(true);
    show("trimmed", &t);
    assert!(at(&t, 20) >= at(&r, 20) - 1e-9, "R@20 {}", at(&t, 20));
    assert!(
        at(&t, 10) >= at(&r, 10) - 1.0 / 107.0 - 1e-9,
        "R@10 {}",
        at(&t, 10)
    );
    assert!(
        at(&t, 100) >= at(&r, 100) - 1.0 / 107.0 - 1e-9,
        "R@100 {}",
        at(&t, 100)
    );
    assert!(
        t.agnostic_ap50 >= r.agnostic_ap50 - 0.03,
        "agn AP50 {}",
        t.agnostic_ap50
    );
    assert!(
        t.class_recall >= r.class_recall - 1e-9,
        "class recall {}",
        t.class_recall
    );
    assert!(t.map50 >= r.map50 - 0.03, "mAP50 {}", t.map50);
    assert!(
        t.fp_per_image_03 <= r.fp_per_image_03 + 0.1,
        "FP/img {}",
        t.fp_per_image_03
    );
}

#[test]
#[cfg_attr(
    not(real_scenes),
    ignore = "the real-scene group: no ../shared/data/real-scenes beside the repository, INVIGORATE_SHARED unset"
)]
fn colour_names_match_most_colour_words() {
    let scenes = common::real_scenes();
    let c = eval::colour_accuracy(&scenes).unwrap().unwrap();
    let (n, top1, top2) = (c.expressions, c.first, c.first_two);
    println!("colour: {top1}/{n} first, {top2}/{n} first two");
    assert_eq!(n, 15);
    assert!(top1 >= 11 && top2 >= 12, "{top1} {top2} of {n}");
}

#[test]
#[cfg_attr(
    not(real_scenes),
    ignore = "the real-scene group: no ../shared/data/real-scenes beside the repository, INVIGORATE_SHARED unset"
)]
fn rescoring_and_the_pool_keep_ids_across_frames() {
    let scenes = common::real_scenes();
    let det = detector();
    let img = preprocess::read_image(&scenes.join("nus_single/images/1.jpeg")).unwrap();
    let f = det.detect(&img).unwrap();
    let top: Vec<Proposal> = f
        .proposals
        .iter()
        .take(8)
        .map(|p| Proposal {
            bbox: p.bbox,
            scores: p.class_scores.iter().map(|&v| v as f64).collect(),
        })
        .collect();
    // A box's re-scored class vector from the same frame is its own cell's (IoU 1 with itself).
    let boxes: Vec<[f64; 4]> = top.iter().map(|p| p.bbox).collect();
    let again = rescore(&f, &boxes);
    for (p, r) in top.iter().zip(&again) {
        let r: Vec<f64> = r.iter().map(|&v| v as f64).collect();
        assert!(
            pool::cosine(&p.scores, &r) > 0.95,
            "cos {}",
            pool::cosine(&p.scores, &r)
        );
    }
    let mut pool = ObjectPool::new(Default::default());
    let ids = pool.update(&top, None).unwrap();
    // Next frame: the same photo shifted by 6 px (a small head motion); every object keeps its id.
    let shifted = image::imageops::crop_imm(&img, 6, 0, img.width() - 6, img.height()).to_image();
    let f2 = det.detect(&shifted).unwrap();
    let tracked: Vec<[f64; 4]> = pool
        .tracks
        .iter()
        .map(|t| [t.bbox[0] - 6.0, t.bbox[1], t.bbox[2] - 6.0, t.bbox[3]])
        .collect();
    let resc: Vec<Vec<f64>> = rescore(&f2, &tracked)
        .into_iter()
        .map(|v| v.into_iter().map(|x| x as f64).collect())
        .collect();
    let props2: Vec<Proposal> = f2
        .proposals
        .iter()
        .take(8)
        .map(|p| Proposal {
            bbox: [p.bbox[0] + 6.0, p.bbox[1], p.bbox[2] + 6.0, p.bbox[3]],
            scores: p.class_scores.iter().map(|&v| v as f64).collect(),
        })
        .collect();
    let ids2 = pool.update(&props2, Some(&resc)).unwrap();
    let kept = ids2.iter().filter(|i| ids.contains(i)).count();
    assert!(kept >= 6, "only {kept} of 8 ids kept: {ids:?} -> {ids2:?}");
}
