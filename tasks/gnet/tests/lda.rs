//! The shrunk LDA of the category head against scikit-learn's (tools/golden/lda_golden.py writes the
//! reference: its Ledoit-Wolf intensity and its `lsqr` LDA at that intensity, on a random set with
//! fewer rows per class than features).

use invigorate_gnet::lda;

#[derive(serde::Deserialize)]
struct Golden {
    x: Vec<Vec<f32>>,
    y: Vec<usize>,
    classes: usize,
    shrinkage: f64,
    coef: Vec<Vec<f64>>,
    intercept: Vec<f64>,
    proba: Vec<Vec<f64>>,
}

fn golden() -> Golden {
    let text = include_str!("data/lda_golden.json");
    serde_json::from_str(text).unwrap()
}

#[test]
fn the_fit_is_scikit_learns() {
    let g = golden();
    let fit = lda::fit(&g.x, &g.y, g.classes).unwrap();
    assert!(
        (fit.shrinkage - g.shrinkage).abs() < 1e-6,
        "shrinkage {} against {}",
        fit.shrinkage,
        g.shrinkage
    );
    let d = g.x[0].len();
    for k in 0..g.classes {
        for j in 0..d {
            let (ours, theirs) = (fit.w[j * g.classes + k] as f64, g.coef[k][j]);
            assert!(
                (ours - theirs).abs() < 1e-3 * (1.0 + theirs.abs()),
                "coefficient ({j}, {k}): {ours} against {theirs}"
            );
        }
        let (ours, theirs) = (fit.b[k] as f64, g.intercept[k]);
        assert!(
            (ours - theirs).abs() < 1e-3 * (1.0 + theirs.abs()),
            "intercept {k}: {ours} against {theirs}"
        );
    }
    for (x, want) in g.x.iter().zip(&g.proba) {
        let z: Vec<f32> = (0..g.classes)
            .map(|k| (0..d).map(|j| x[j] * fit.w[j * g.classes + k]).sum::<f32>() + fit.b[k])
            .collect();
        let p = invigorate_gnet::nn::softmax(&z);
        for (a, b) in p.iter().zip(want) {
            assert!((*a as f64 - b).abs() < 1e-3, "P {a} against {b}");
        }
    }
}

#[test]
fn bad_input_is_refused_by_name() {
    let e = lda::fit(&[], &[], 2).err().unwrap().to_string();
    assert!(e.contains("0 rows"), "{e}");
    let e = lda::fit(&[vec![1.0, 2.0], vec![1.0]], &[0, 1], 2)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("LDA"), "{e}");
    let e = lda::fit(&[vec![1.0, 2.0]], &[3], 2)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("class 3 of 2"), "{e}");
}

#[test]
fn classes_without_spread_are_an_error_not_a_nan() {
    // Every row its class's mean: no covariance to shrink, nothing to solve.
    let x = vec![
        vec![0.0, 1.0],
        vec![0.0, 1.0],
        vec![2.0, 0.0],
        vec![2.0, 0.0],
    ];
    let e = lda::fit(&x, &[0, 0, 1, 1], 2).err().unwrap().to_string();
    assert!(e.contains("not positive definite"), "{e}");
}
