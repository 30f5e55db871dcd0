//! `invigorate ground`: the lexical grounder (the G-Net stand-in) on the real scenes' referring
//! expressions (`invigorate::ground_eval`), and the camera backend's observation model from it.

use std::path::PathBuf;

use anyhow::Context;
use invigorate::ground_eval::evaluate;
use invigorate_vision::nanodet::Detector;

#[derive(clap::Subcommand)]
pub enum GroundCmd {
    /// G-Net on the people's expressions (grounding.json) and its objectness on every photo:
    /// leave-one-photo-out on the training photos, or the shipped weights as they are (--weights-as-is)
    /// on photos outside the training set.
    Eval(GnetEvalArgs),
    /// Time per frame of the candidates (features + objectness) and G-Net's scores over them, after the
    /// detector, on every photo's 20 proposals; the lexical stand-in on the same proposals beside it.
    Speed {
        #[command(flatten)]
        eval: GnetEvalArgs,
        #[arg(long, default_value = "weights/gnet.safetensors")]
        gnet: PathBuf,
        #[arg(long, default_value_t = 20)]
        repeats: usize,
    },
    /// Q-Net's captions of every labelled object, critiqued by G-Net (leave-one-photo-out, or
    /// --weights-as-is), resolved by an independent listener (the lexical grounder on the labelled
    /// boxes, true relations) against the plain captions without the critic; CIDEr-D against what
    /// people said about the same objects.
    Captions(GnetEvalArgs),
    /// Top-1 accuracy of the lexical grounder (the stand-in G-Net replaced) on the same expressions.
    EvalLexical(EvalArgs),
    /// Observation-model samples for the camera backend: G-Net's leave-one-photo-out (score, truth)
    /// pairs on the real scenes' proposals (the people's expressions and those generated from the
    /// labels), with the built-in relation samples.
    FitModel {
        #[command(flatten)]
        eval: GnetEvalArgs,
        #[arg(long, default_value = "config/observation-model-camera.json")]
        out: PathBuf,
    },
}

#[derive(clap::Args)]
pub struct EvalArgs {
    #[arg(long, default_value = "weights/nanodet-coco.safetensors")]
    weights: PathBuf,
    #[arg(long, default_value = "../shared/data/real-scenes")]
    data: PathBuf,
}

#[derive(clap::Args)]
pub struct GnetEvalArgs {
    #[arg(long, default_value = "weights/nanodet-coco.safetensors")]
    detector: PathBuf,
    #[arg(long, default_value = "weights/glove-6b-50d-top.safetensors")]
    words: PathBuf,
    #[arg(long, default_value = "../shared/data/real-scenes")]
    data: PathBuf,
    /// Evaluate these trained weights as they are (no retraining): for photos outside their training set.
    #[arg(long)]
    weights_as_is: Option<PathBuf>,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// G-Net members trained from seeds `seed`, `seed + 1`, ... and averaged.
    #[arg(long, default_value_t = invigorate_gnet::TrainConfig::default().members)]
    members: usize,
    /// Also write the figures and every expression's outcome as JSON.
    #[arg(long)]
    json: Option<PathBuf>,
    /// Also write the observation-model samples of the same run (what `fit-model` writes).
    #[arg(long)]
    observation_model: Option<PathBuf>,
    /// Leave-one-photo-out on fewer training photos, for a learning curve: each photo is tested by
    /// networks trained on this many of the others (with their mirror images), drawn by `--draw`.
    #[arg(long)]
    train_photos: Option<usize>,
    /// Which draw of `--train-photos` photos.
    #[arg(long, default_value_t = 1)]
    draw: u64,
    #[command(flatten)]
    crops: super::CropArgs,
}

fn write_observation_model(
    eval: &GnetEvalArgs,
    how: &str,
    exprs: &[invigorate_gnet::eval::ExpressionResult],
    out: &std::path::Path,
) -> anyhow::Result<()> {
    let (pos, neg) = invigorate_gnet::eval::observation_samples(exprs);
    let said = exprs.iter().filter(|e| !e.generated).count();
    let (asked, resolved) = invigorate_gnet::eval::open_question_counts(exprs);
    // `relate eval --observation-model` measured the relation samples: an existing file keeps them.
    let existing = std::fs::read_to_string(out)
        .ok()
        .and_then(|t| serde_json::from_str::<invigorate_planner::ObservationSamples>(&t).ok())
        .filter(|s| s.source.contains("Relation samples: measured"));
    let mut source = format!(
                "measured: `invigorate ground fit-model` ran G-Net ({how}) on the objectness-kept proposals \
                 of every photo under {} for {said} people's and {} generated expressions; positive = scores \
                 of proposals covering the meant object (IoU >= 0.5), negative = proposals with IoU < 0.3 \
                 to it. Open question: of the {asked} people's expressions, {resolved} single out the object \
                 (the best-scored proposal covers it) with the second description generated from the labels \
                 (the shortest that singles it out, other than what was said) folded in.",
                eval.data.display(),
                exprs.len() - said,
            );
    let relation = match &existing {
        Some(e) => {
            let part = e.source.split("Relation samples:").nth(1).unwrap_or("");
            source = format!("{source} Relation samples:{part}");
            Some([
                e.relation.parent.clone(),
                e.relation.child.clone(),
                e.relation.none.clone(),
            ])
        }
        None => {
            source.push_str(
                " Relation samples: the built-in config/observation-model.json's (simulated; \
                 `invigorate relate eval --observation-model` replaces them with R-Net's).",
            );
            None
        }
    };
    let open = (asked > 0).then_some((asked, resolved));
    let s = invigorate::defaults::camera_observation_samples(pos, neg, open, relation, source)?;
    std::fs::write(out, serde_json::to_string(&s)? + "\n")
        .with_context(|| format!("writing {}", out.display()))?;
    eprintln!(
        "wrote {}: {} positive and {} negative grounding samples",
        out.display(),
        s.grounding.positive.len(),
        s.grounding.negative.len()
    );
    Ok(())
}

fn speed(a: GnetEvalArgs, gnet: PathBuf, repeats: usize) -> anyhow::Result<()> {
    use invigorate_language::{Candidate, LexicalGrounder};
    use invigorate_vision::nanodet::labels::COCO;
    let detector = Detector::load(&a.detector)?;
    let g = invigorate::boot::with_encoder_if_needed(invigorate_gnet::Grounding::new(
        invigorate_gnet::GNet::load(&gnet)?,
        invigorate_gnet::WordVectors::load(&a.words)?,
    ))?;
    let lexical = LexicalGrounder::new(&COCO);
    let images = invigorate_vision::eval::load_dataset(&a.data)?;
    let said = "the red box under the knife";
    let e = g.parse(said)?;
    let e_lex = invigorate_language::Expression::parse(said)?;
    let (mut ground, mut qnet, mut both, mut stand_in) = (vec![], vec![], vec![], vec![]);
    let (mut kept_n, mut considered) = (vec![], vec![]);
    for li in &images {
        let img = invigorate_vision::nanodet::preprocess::read_image(&li.path)?;
        let frame = detector.detect(&img)?;
        for _ in 0..repeats {
            let t = std::time::Instant::now();
            let seen = g.see(&frame, &img)?;
            let kept: Vec<[f64; 4]> = g
                .candidates(&frame, &seen)
                .iter()
                .map(|&i| frame.proposals[i].bbox)
                .collect();
            // Every candidate encoded, as on a frame where all the tracks are new.
            let mut feats = g.features(&frame, &img, &seen, &kept)?;
            g.encode_missing(&img, &mut feats)?;
            let s = g.scores(&e, &feats, seen.image)?;
            let t1 = std::time::Instant::now();
            let c = g.captions(&feats, seen.image)?;
            let t2 = std::time::Instant::now();
            ground.push((t1 - t).as_secs_f64() * 1e3);
            qnet.push((t2 - t1).as_secs_f64() * 1e3);
            both.push((t2 - t).as_secs_f64() * 1e3);
            kept_n.push(s.len());
            considered.push(c.iter().map(|c| c.considered).sum::<usize>());
            let t = std::time::Instant::now();
            let cands: Vec<Candidate> = frame
                .proposals
                .iter()
                .enumerate()
                .map(|(i, p)| Candidate {
                    id: i as u32 + 1,
                    bbox: p.bbox,
                    class_scores: p.class_scores.iter().map(|&v| f64::from(v)).collect(),
                    colours: p.colours.iter().map(|c| c.name.clone()).collect(),
                })
                .collect();
            std::hint::black_box(lexical.ground(&e_lex, &cands, &[]));
            stand_in.push(t.elapsed().as_secs_f64() * 1e3);
        }
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let mean = |v: &[usize]| v.iter().sum::<usize>() as f64 / v.len().max(1) as f64;
    let (mean_kept, mean_considered) = (mean(&kept_n), mean(&considered));
    println!(
        "\"{said}\" on {} photos x {repeats}, after the detector (its proposals as input):\n",
        images.len()
    );
    println!("| | median ms per frame |\n|---|---:|");
    println!(
        "| G-Net: features of the proposals + objectness + scores over the kept ({mean_kept:.1} on average) | {:.2} |",
        median(&mut ground)
    );
    println!(
        "| Q-Net: captions of the kept + critic ({mean_considered:.1} captions grounded per frame) | {:.2} |",
        median(&mut qnet)
    );
    println!(
        "| both, candidates to critiqued captions | {:.2} |",
        median(&mut both)
    );
    println!(
        "| lexical stand-in over the proposals (same process) | {:.3} |",
        median(&mut stand_in)
    );
    Ok(())
}

type GnetResults = (
    String,
    Vec<invigorate_gnet::eval::ExpressionResult>,
    Vec<invigorate_gnet::eval::CandidateResult>,
);

/// `test` on every photo under `--data`: the `--weights-as-is` weights as they are, or
/// leave-one-photo-out (mirror images augment the training photos then); and how it was run.
fn per_photo<T>(
    a: &GnetEvalArgs,
    mut test: impl FnMut(
        &invigorate_gnet::GNet,
        &invigorate_gnet::data::Scene,
        &invigorate_gnet::WordVectors,
    ) -> Result<T, invigorate_gnet::GnetError>,
) -> anyhow::Result<(String, Vec<T>)> {
    let detector = Detector::load(&a.detector)?;
    let words = invigorate_gnet::WordVectors::load(&a.words)?;
    let as_is = a
        .weights_as_is
        .as_deref()
        .map(invigorate_gnet::GNet::load)
        .transpose()?;
    a.crops
        .compose
        .refuse_with_weights_as_is(a.weights_as_is.is_some())?;
    let scenes = a.crops.load(
        &detector,
        &a.data,
        a.weights_as_is.is_none(),
        as_is.as_ref().and_then(|n| n.config.crops.as_ref()),
    )?;
    let cfg = a.crops.config(invigorate_gnet::TrainConfig {
        seed: a.seed,
        members: a.members,
        ..Default::default()
    });
    let sub = super::train_photos_arg(a.train_photos, a.draw, a.weights_as_is.is_some())?;
    let results = invigorate_gnet::eval::per_photo(
        &scenes,
        &words,
        &cfg,
        as_is.as_ref(),
        sub,
        |p| eprintln!("  left out {p}"),
        |net, s| test(net, s, &words),
    )?;
    let how = match &a.weights_as_is {
        Some(w) => format!(
            "weights {} as they are{}",
            w.display(),
            invigorate::boot::in_sample_note(w, &a.data)
        ),
        None => format!(
            "leave-one-photo-out (retrained without each photo){}",
            super::train_photos_said(a.train_photos, a.draw)
        ),
    };
    Ok((how, results))
}

fn gnet_results(a: &GnetEvalArgs) -> anyhow::Result<GnetResults> {
    use invigorate_gnet::eval;
    let (how, per) = per_photo(a, |net, s, words| {
        Ok((
            eval::expression_results(net, s, words, true)?,
            eval::candidate_result(net, s),
        ))
    })?;
    let (mut exprs, mut cands) = (vec![], vec![]);
    for (e, c) in per {
        exprs.extend(e);
        cands.push(c);
    }
    Ok((how, exprs, cands))
}

fn gnet_eval(a: GnetEvalArgs) -> anyhow::Result<()> {
    use invigorate_gnet::eval::{self, summarise};
    let t0 = std::time::Instant::now();
    let (how, exprs, cands) = gnet_results(&a)?;
    let said: Vec<&eval::ExpressionResult> = exprs.iter().filter(|e| !e.generated).collect();
    println!("G-Net on {}: {how}\n", a.data.display());
    println!("| photo | expression | labelled boxes: top-1 | proposals: one covers it | top-1 | candidates | unknown words |");
    println!("|---|---|---|---|---|---:|---|");
    let yn = |b: bool| if b { "yes" } else { "no" };
    for e in &said {
        println!(
            "| {} | {} | {} | {} | {} | {} | {} |",
            e.photo,
            e.expression,
            yn(e.labels_top1),
            yn(e.proposals_reachable),
            yn(e.proposals_top1),
            e.candidates,
            e.unknown_words.join(" ")
        );
    }
    let all: Vec<&eval::ExpressionResult> = said.clone();
    let coco: Vec<&eval::ExpressionResult> = said.iter().copied().filter(|e| e.coco_noun).collect();
    let other: Vec<&eval::ExpressionResult> =
        said.iter().copied().filter(|e| !e.coco_noun).collect();
    println!("\n| candidates | nouns | expressions | top-1 | mean accuracy (t = 0.1..0.9) | L1 | all-zero: mean acc / L1 |");
    println!("|---|---|---:|---:|---:|---:|---|");
    let mut json = serde_json::Map::new();
    for (cands_name, on_props) in [("labelled boxes", false), ("proposals", true)] {
        for (nouns, set) in [("all", &all), ("COCO", &coco), ("non-COCO", &other)] {
            let s = summarise(set, on_props);
            // The paper's metrics need a score for every labelled box: labelled candidates only.
            let metrics = if on_props {
                "- | - | -".to_string()
            } else {
                format!(
                    "{:.3} | {:.3} | {:.3} / {:.3}",
                    s.mean_accuracy, s.l1, s.mean_accuracy_all_zero, s.l1_all_zero
                )
            };
            println!(
                "| {cands_name} | {nouns} | {} | {} ({:.1}%) | {metrics} |",
                s.expressions,
                s.top1,
                100.0 * s.top1_rate
            );
            let key = format!(
                "{}{}",
                if on_props { "proposals" } else { "labels" },
                match nouns {
                    "all" => "",
                    "COCO" => "_coco",
                    _ => "_non_coco",
                }
            );
            json.insert(key, serde_json::to_value(&s)?);
        }
    }
    let labelled: usize = cands.iter().map(|c| c.labelled).sum();
    let recalled: usize = cands.iter().map(|c| c.recalled).sum();
    let reach: usize = cands.iter().map(|c| c.recalled_by_any_proposal).sum();
    let kept: usize = cands.iter().map(|c| c.candidates).sum();
    let props: usize = cands.iter().map(|c| c.proposals).sum();
    let photos = cands.len().max(1) as f64;
    println!(
        "\nobjectness on {} photos: recall of labelled objects {recalled}/{labelled} ({:.1}%; any proposal {reach}, {:.1}%), \
         candidates per photo {:.2} (labelled {:.2}, proposals {:.2}); {:.0} s",
        cands.len(),
        100.0 * recalled as f64 / labelled.max(1) as f64,
        100.0 * reach as f64 / labelled.max(1) as f64,
        kept as f64 / photos,
        labelled as f64 / photos,
        props as f64 / photos,
        t0.elapsed().as_secs_f64()
    );
    // The episodes whose target must be cleared first: which the candidates leave winnable at all.
    let blocked: Vec<&eval::ExpressionResult> = exprs
        .iter()
        .filter(|e| !e.generated && !e.on_target.is_empty())
        .collect();
    let clearable = blocked.iter().filter(|e| e.clearable).count();
    println!(
        "people's expressions whose target has something on it (obr.json): {}; the kept candidates cover \
         the target and everything on it in {clearable} (the rest no planner can clear)",
        blocked.len()
    );
    json.insert(
        "blocked_targets".into(),
        serde_json::json!({"expressions": blocked.len(), "clearable": clearable}),
    );
    // What settings are chosen on: the expressions generated from the labels, never the people's.
    let made: Vec<&eval::ExpressionResult> = exprs.iter().filter(|e| e.generated).collect();
    let (made_labels, made_props) = (summarise(&made, false), summarise(&made, true));
    println!(
        "expressions generated from the labels (the development figure settings are chosen on, not the \
         people's): labelled boxes top-1 {}/{} ({:.1}%), proposals top-1 {}/{} ({:.1}%)",
        made_labels.top1,
        made_labels.expressions,
        100.0 * made_labels.top1_rate,
        made_props.top1,
        made_props.expressions,
        100.0 * made_props.top1_rate
    );
    // The same figure by what the expression says beyond the kind: which module falls short.
    let mut by_form = serde_json::Map::new();
    let mut forms: Vec<_> = made.iter().filter_map(|e| e.form).collect();
    forms.sort();
    forms.dedup();
    for form in forms {
        let these: Vec<&eval::ExpressionResult> = made
            .iter()
            .copied()
            .filter(|e| e.form == Some(form))
            .collect();
        let (l, p) = (summarise(&these, false), summarise(&these, true));
        let reachable = these.iter().filter(|e| e.proposals_reachable).count();
        let other_kind = these
            .iter()
            .filter(|e| !e.labels_top1 && !e.labels_top1_kind)
            .count();
        println!(
            "  {form:?}: labelled boxes {}/{} ({other_kind} of the misses another kind), proposals {}/{} (a kept proposal covers the object in {reachable})",
            l.top1, l.expressions, p.top1, p.expressions
        );
        by_form.insert(
            serde_json::to_value(form)?
                .as_str()
                .unwrap_or_default()
                .to_string(),
            serde_json::json!({"labels": l, "proposals": p, "reachable": reachable, "labels_misses_another_kind": other_kind}),
        );
    }
    json.insert(
        "generated".into(),
        serde_json::json!({"labels": made_labels, "proposals": made_props, "by_form": by_form, "outcomes": made}),
    );
    let (asked, resolved) = eval::open_question_counts(&exprs);
    let missed: Vec<_> = said.iter().filter(|e| !e.proposals_top1).collect();
    let put_right = missed
        .iter()
        .filter(|e| e.second_top1 == Some(true))
        .count();
    println!(
        "open question (the second description from the labels folded into the request): proposals top-1 \
         {resolved}/{asked} ({:.1}%) with it; of the {} the request alone missed, {put_right} put right",
        100.0 * resolved as f64 / asked.max(1) as f64,
        missed.len(),
    );
    // The same two ways on the generated expressions (the development figure), and heard apart.
    for (who, gen) in [("people's", false), ("generated", true)] {
        let these: Vec<_> = exprs
            .iter()
            .filter(|e| e.generated == gen && e.second_top1.is_some())
            .collect();
        let n =
            |f: &dyn Fn(&&eval::ExpressionResult) -> bool| these.iter().filter(|e| f(e)).count();
        println!(
            "open question, {who}: {} asked; alone {}, folded {}, heard apart {}",
            these.len(),
            n(&|e| e.proposals_top1),
            n(&|e| e.second_top1 == Some(true)),
            n(&|e| e.second_product_top1 == Some(true))
        );
    }
    json.insert(
        "open_question".into(),
        serde_json::json!({"asked": asked, "resolved": resolved, "missed_alone": missed.len(), "put_right": put_right}),
    );
    if let Some(out) = &a.observation_model {
        write_observation_model(&a, &how, &exprs, out)?;
    }
    if let Some(path) = &a.json {
        let s = summarise(&all, true);
        json.insert("expressions".into(), said.len().into());
        json.insert("top1".into(), s.top1.into());
        json.insert("top1_rate".into(), s.top1_rate.into());
        let l = summarise(&all, false);
        json.insert("mean_accuracy".into(), l.mean_accuracy.into());
        json.insert("l1".into(), l.l1.into());
        json.insert("how".into(), how.into());
        json.insert("objectness".into(), serde_json::json!({
            "photos": cands.len(), "labelled": labelled, "recalled": recalled, "recall": recalled as f64 / labelled.max(1) as f64,
            "candidates_per_photo": kept as f64 / photos, "per_photo": cands,
        }));
        json.insert("outcomes".into(), serde_json::to_value(&said)?);
        let (pos, neg) = invigorate_gnet::eval::observation_samples(&exprs);
        json.insert(
            "observation_samples".into(),
            serde_json::json!({"positive": pos.len(), "negative": neg.len()}),
        );
        std::fs::write(path, serde_json::to_string_pretty(&json)? + "\n")
            .with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}

fn caption_eval(a: GnetEvalArgs) -> anyhow::Result<()> {
    use invigorate_gnet::caption_eval::{caption_results, summarise_captions, CaptionResult};
    let t0 = std::time::Instant::now();
    let (how, per) = per_photo(&a, |net, s, words| caption_results(net, words, s))?;
    let results: Vec<CaptionResult> = per.into_iter().flatten().collect();
    let sum = summarise_captions(&results)?;
    println!("Q-Net captions on {}: {how}\n", a.data.display());
    println!("| photo | object | class | critiqued | resolved | plain | resolved | people said |");
    println!("|---|---:|---|---|---|---|---|---|");
    let yn = |b: bool| if b { "yes" } else { "no" };
    for r in &results {
        println!(
            "| {} | {} | {} | {} | {} | {} | {} | {} |",
            r.photo,
            r.object,
            r.class,
            r.critiqued,
            yn(r.critiqued_resolved),
            r.plain,
            yn(r.plain_resolved),
            r.human.join("; ")
        );
    }
    println!(
        "\n| captions | resolved by the listener | CIDEr-D vs people ({} objects) |",
        sum.cider_objects
    );
    println!("|---|---:|---:|");
    println!(
        "| critiqued (Q-Net + critic) | {}/{} ({:.1}%) | {:.3} |",
        sum.critiqued_resolved,
        sum.objects,
        100.0 * sum.critiqued_resolved_rate,
        sum.cider_d_critiqued
    );
    println!(
        "| plain (colour + best noun, no critic) | {}/{} ({:.1}%) | {:.3} |",
        sum.plain_resolved,
        sum.objects,
        100.0 * sum.plain_resolved_rate,
        sum.cider_d_plain
    );
    println!("\n{:.0} s", t0.elapsed().as_secs_f64());
    if let Some(path) = &a.json {
        let json = serde_json::json!({"how": how, "summary": sum, "captions": results});
        std::fs::write(path, serde_json::to_string_pretty(&json)? + "\n")
            .with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}

pub fn run(cmd: GroundCmd) -> anyhow::Result<()> {
    match cmd {
        GroundCmd::Captions(a) => caption_eval(a),
        GroundCmd::FitModel { eval, out } => {
            let (how, exprs, _) = gnet_results(&eval)?;
            write_observation_model(&eval, &how, &exprs, &out)
        }
        GroundCmd::Eval(a) => gnet_eval(a),
        GroundCmd::Speed {
            eval,
            gnet,
            repeats,
        } => speed(eval, gnet, repeats),
        GroundCmd::EvalLexical(a) => {
            let detector = Detector::load(&a.weights)?;
            let results = evaluate(&detector, &a.data)?;
            println!("| image | expression | proposal covers it | top-1 right | its score | best other |");
            println!("|---|---|---|---|---:|---:|");
            for r in &results {
                println!(
                    "| {} | {} | {} | {} | {:.3} | {:.3} |{}",
                    r.image,
                    r.expr,
                    if r.reachable { "yes" } else { "no" },
                    if r.correct { "yes" } else { "no" },
                    r.target_score,
                    r.best_other,
                    r.error.as_ref().map_or(String::new(), |e| format!(" {e}"))
                );
            }
            let n = results.len();
            let reach = results.iter().filter(|r| r.reachable).count();
            let right = results.iter().filter(|r| r.correct).count();
            println!(
                "\n{n} expressions: top-1 right {right} ({:.1}%); a proposal covers the object in {reach} \
                 ({:.1}%); right when reachable {:.1}%",
                100.0 * right as f64 / n.max(1) as f64,
                100.0 * reach as f64 / n.max(1) as f64,
                100.0 * right as f64 / reach.max(1) as f64
            );
            Ok(())
        }
    }
}
