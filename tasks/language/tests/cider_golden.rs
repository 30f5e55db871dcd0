//! CIDEr-D against the COCO caption evaluation's own implementation (pycocoevalcap 1.2's Cider) on
//! made-up referring expressions (golden file made by tools/golden/cider_golden.py).

use invigorate_language::cider::cider_d;

#[derive(serde::Deserialize)]
struct Item {
    candidate: String,
    references: Vec<String>,
}

#[derive(serde::Deserialize)]
struct Golden {
    items: Vec<Item>,
    scores: Vec<f64>,
    mean: f64,
}

#[test]
fn cider_d_matches_pycocoevalcap() {
    let g: Golden = serde_json::from_str(include_str!("golden/cider.json")).unwrap();
    let items: Vec<(String, Vec<String>)> = g
        .items
        .into_iter()
        .map(|i| (i.candidate, i.references))
        .collect();
    let (mean, scores) = cider_d(&items).unwrap();
    assert_eq!(scores.len(), g.scores.len());
    // Some items score 0, some above 1; a non-trivial spread is what makes the comparison worth it.
    assert!(g.scores.contains(&0.0) && g.scores.iter().any(|&s| s > 1.0));
    for (k, (a, b)) in scores.iter().zip(&g.scores).enumerate() {
        assert!((a - b).abs() < 1e-9, "item {k}: {a} vs pycocoevalcap {b}");
    }
    assert!((mean - g.mean).abs() < 1e-9);
}
