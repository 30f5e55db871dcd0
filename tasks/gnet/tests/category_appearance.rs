//! Q-Net's category head reading the crop encoder's appearance: where the appearance tells the
//! kinds apart and the rest of the box does not, the head trained with it names the kind of boxes
//! it never saw and the head without it cannot; the settings travel with the weights; a box whose
//! appearance is missing or mis-sized is an error naming its photo.

use invigorate_gnet::category::Category;
use invigorate_gnet::data::{Object, Scene};
use invigorate_vision::efficientnet::CropSettings;
use rand::{Rng, SeedableRng};

const KINDS: [&str; 3] = ["cup", "knife", "remote"];

fn settings() -> CropSettings {
    CropSettings {
        margins: vec![0.0],
        side: 224,
    }
}

/// `photos` scenes of three objects each; the kind shows only in its appearance (a noisy one-hot
/// pattern spread over the encoder's 1280 values), the colours are noise.
fn scenes(photos: usize, seed: u64) -> Vec<Scene> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    (0..photos)
        .map(|p| {
            let objects = (0..3)
                .map(|i| {
                    let k = (p + i) % KINDS.len();
                    let x = 100.0 + 150.0 * i as f64;
                    let colour: [f32; 11] = std::array::from_fn(|_| rng.gen_range(0.0..0.2));
                    let mut o = Object::boxed(KINDS[k], [x, 100.0, x + 100.0, 200.0], colour);
                    o.feat.appearance = (0..1280)
                        .map(|d| {
                            let on = d % KINDS.len() == k && d < 300;
                            f32::from(on) * 0.8 + rng.gen_range(0.0..0.6)
                        })
                        .collect();
                    o
                })
                .collect();
            let mut s = Scene::labelled(objects, &[]);
            s.name = format!("t/{p}.jpeg");
            s
        })
        .collect()
}

#[test]
fn the_head_with_appearance_names_unseen_boxes_by_it() {
    let train = scenes(8, 1);
    let test = scenes(3, 2);
    let refs: Vec<&Scene> = train.iter().collect();
    let with = Category::train_with(&refs, Some(&settings()), true).unwrap();
    assert_eq!(with.appearance, Some(settings()));
    let without = Category::train(&refs).unwrap();
    let (mut right_with, mut right_without, mut n) = (0, 0, 0);
    for o in test.iter().flat_map(|s| &s.objects) {
        n += 1;
        right_with += usize::from(with.ranked(&o.feat)[0].0 == o.class);
        right_without += usize::from(without.ranked(&o.feat)[0].0 == o.class);
    }
    assert_eq!(n, 9);
    assert_eq!(
        right_with, 9,
        "with its appearance the head names every box"
    );
    assert!(
        right_without <= 4,
        "without it the boxes look alike: {right_without} of 9"
    );
    // The probabilities sum to one and the likeliest class is sure of itself.
    let p = with.probabilities(&test[0].objects[0].feat);
    assert!((p.iter().sum::<f32>() - 1.0).abs() < 1e-4);
    assert!(p.iter().cloned().fold(0.0, f32::max) > 0.6, "{p:?}");
    // A box without its appearance gets the training mean: no kind stands out.
    let mut bare = test[0].objects[0].feat.clone();
    bare.appearance.clear();
    let p = with.probabilities(&bare);
    assert!(p.iter().cloned().fold(0.0, f32::max) < 0.6, "{p:?}");
}

#[test]
fn a_box_without_the_appearance_the_settings_give_is_an_error_naming_the_photo() {
    let mut train = scenes(4, 3);
    train[2].objects[1].feat.appearance.truncate(100);
    let refs: Vec<&Scene> = train.iter().collect();
    let e = Category::train_with(&refs, Some(&settings()), true)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("t/2.jpeg") && e.contains("100") && e.contains("1280"),
        "{e}"
    );
}

#[test]
fn crop_settings_parse_and_bad_ones_are_named() {
    let s = CropSettings::parse("0, 0.3@160").unwrap();
    assert_eq!(s.margins, vec![0.0, 0.3]);
    assert_eq!((s.side, s.len()), (160, 2560));
    assert_eq!(CropSettings::parse("0.1").unwrap().side, 224);
    for (bad, says) in [
        ("x", "'x'"),
        ("-1", "'-1'"),
        ("0.1@16", "16"),
        ("0.1@big", "'big'"),
    ] {
        let e = CropSettings::parse(bad).unwrap_err();
        assert!(e.contains(says), "{bad}: {e}");
    }
}

/// The penalty is chosen over folds of the photos: a composed scene holding a photo's pixels never
/// trains the head that is judged on that photo. Here photo 1's first object is the only "plant";
/// a composed copy of it built from photo 1 cannot teach fold 1's head the plant, while the same
/// copy said to be built from photo 2 would (the leak the sources prevent).
#[test]
fn the_penalty_is_chosen_on_photos_the_heads_never_saw_composed_scenes_included() {
    let mut photos = scenes(8, 3);
    photos[1].objects[0].class = "plant".into();
    let copy = |from: usize| {
        let mut c = photos[1].clone();
        c.name = "composed/1".into();
        c.sources = vec![photos[from].name.clone()];
        c
    };
    let count = |composed: &Scene| {
        let all: Vec<&Scene> = photos.iter().chain([composed]).collect();
        let (c, right) = Category::choose_penalty(&all, Some(&settings()), true).unwrap();
        assert!(invigorate_gnet::category::PENALTIES.contains(&c));
        assert_eq!(right.len(), invigorate_gnet::category::PENALTIES.len());
        // Every photo's boxes are judged once per penalty, the composed scene's never.
        assert!(right.iter().all(|&r| r <= 8 * 3), "{right:?}");
        right
    };
    let (honest, leaked) = (count(&copy(1)), count(&copy(2)));
    for (h, l) in honest.iter().zip(&leaked) {
        assert!(l > h, "honest {honest:?}, leaked {leaked:?}");
    }
    // Fewer photos than folds: nothing to choose on.
    let few: Vec<&Scene> = photos.iter().take(3).collect();
    assert_eq!(
        Category::choose_penalty(&few, Some(&settings()), true).unwrap(),
        (1.0, vec![])
    );
}
