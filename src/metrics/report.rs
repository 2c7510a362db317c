//! metrics.json (CONTRACTS.md "metrics.json"): the typed file that `uvu eval` writes and
//! `uvu eval --check` reads, its table, and the regression check.
//!
//! Every metric is an `Option`: null in the file where it could not be computed (with a
//! `note` saying why), so a misspelt key is a compile error, never a silent null.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

/// metrics.json.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MetricsFile {
    pub models: Vec<ModelMetrics>,
    /// The evaluator on the true clips themselves; null without an evaluator.
    #[serde(default)]
    pub ground_truth: Option<GroundTruth>,
    /// The dataset folder evaluated.
    #[serde(default)]
    pub data: String,
    /// `test`, `train` or `all`.
    #[serde(default)]
    pub split: String,
    /// The evaluator's name.
    #[serde(default)]
    pub evaluator: Option<String>,
    /// The clips of the split evaluated.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub clips: Option<usize>,
}

/// One tokenizer's figures.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ModelMetrics {
    pub id: String,
    #[serde(default)]
    pub variant: String,
    /// Per subset (`human`, ...) and, by the model's `train_skeletons`, `SUBSET/seen` and
    /// `SUBSET/unseen`.
    pub subsets: BTreeMap<String, SubsetMetrics>,
    /// The same figures per source (`SOURCE` or `SOURCE/CORPUS`, the clips' `source` and
    /// `corpus` columns).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub sources: BTreeMap<String, SubsetMetrics>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub timing: Option<Timing>,
    /// With `uvu eval --transfer`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub transfer: Option<TransferMetrics>,
}

/// How fast a tokenizer encoded and decoded the split.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Timing {
    pub frames: usize,
    pub encode_decode_seconds: f64,
    pub frames_per_second: f64,
}

/// The evaluator's figures on the true clips, per subset (no reconstruction errors).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct GroundTruth {
    pub subsets: BTreeMap<String, SubsetMetrics>,
}

/// The figures of one subset, over the clips the model took (`coverage`). Errors in
/// diameter units (MPJPE, MPJPE-NT: the means over all frames and joints of those clips)
/// and degrees (GeoDist).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SubsetMetrics {
    pub clips: usize,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub frames: Option<usize>,
    /// The clips the model took, of all the subset's (tokenizers only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub coverage: Option<Coverage>,
    /// The clips it could not take, and why.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub refused: Vec<Refused>,
    /// Where another model evaluated beside it refused some of the clips it took: its
    /// errors on the clips every model took.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub common: Option<Common>,
    #[serde(default)]
    pub mpjpe: Option<f64>,
    /// The mean of the clips' MPJPE (each clip weighs the same).
    #[serde(default)]
    pub mpjpe_per_clip: Option<f64>,
    /// MPJPE on 64-frame windows, the prediction restarting where the truth is at each.
    #[serde(default)]
    pub mpjpe_w64: Option<f64>,
    #[serde(default)]
    pub mpjpe_nt: Option<f64>,
    #[serde(default)]
    pub geodist_deg: Option<f64>,
    /// The acceleration error (`metrics::motion::MotionErrors::accel_error`), diameter
    /// units per frame squared.
    #[serde(default)]
    pub accel_error: Option<f64>,
    /// R-Precision@1, @2, @3.
    #[serde(default)]
    pub r_precision: Option<[f64; 3]>,
    #[serde(default)]
    pub fid: Option<f64>,
    #[serde(default)]
    pub matching_score: Option<f64>,
    #[serde(default)]
    pub diversity: Option<f64>,
    /// Text to motion (`uvu eval --generate`): the mean distance between the motions drawn
    /// for one caption.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub multimodality: Option<f64>,
    /// 95% half-widths: over clips for the errors, over repeats for the rest.
    #[serde(default)]
    pub ci95: Ci95,
    /// Repeats of the shuffled text metrics and diversity.
    #[serde(default)]
    pub repeats: usize,
    /// Why a metric is null.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub note: Option<String>,
}

/// How many of a subset's clips a model took.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Coverage {
    pub clips: usize,
    pub of: usize,
}

/// A model's errors on the clips of a group that every model evaluated took.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Common {
    pub clips: usize,
    pub mpjpe: Option<f64>,
    pub mpjpe_per_clip: Option<f64>,
    pub mpjpe_w64: Option<f64>,
    pub mpjpe_nt: Option<f64>,
    pub geodist_deg: Option<f64>,
    #[serde(default)]
    pub accel_error: Option<f64>,
}

/// A clip a model could not take.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Refused {
    pub id: String,
    pub reason: String,
}

/// The 95% half-widths of [`SubsetMetrics`]; absent where the metric is null.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Ci95 {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mpjpe: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mpjpe_w64: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mpjpe_nt: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub geodist_deg: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub accel_error: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub diversity: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub r_precision: Option<[f64; 3]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub matching_score: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub multimodality: Option<f64>,
}

/// The transfer benchmark (`uvu eval --transfer`; `metrics::eval::transfer_metrics`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TransferMetrics {
    pub pairs: usize,
    pub skipped: usize,
    /// Mean position error on the joints both skeletons share, diameter units.
    pub mpjpe_shared: Option<f64>,
    /// The acceleration error on those joints (`metrics::motion::accel_error`), diameter
    /// units per frame squared.
    #[serde(default)]
    pub accel_shared: Option<f64>,
    pub ci95: TransferCi95,
    pub distance_pearson_r: Option<f64>,
    pub distance_pairs: usize,
}

/// The 95% half-widths of [`TransferMetrics::mpjpe_shared`] and `accel_shared` over pairs.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TransferCi95 {
    pub mpjpe_shared: Option<f64>,
    #[serde(default)]
    pub accel_shared: Option<f64>,
}

impl ModelMetrics {
    /// Every group of clips with figures: the subsets by name, then the sources as
    /// `source NAME`.
    pub fn groups(&self) -> impl Iterator<Item = (String, &SubsetMetrics)> {
        let subsets = self.subsets.iter().map(|(k, v)| (k.clone(), v));
        subsets.chain(self.sources.iter().map(|(k, v)| (format!("source {k}"), v)))
    }
}

/// The metrics as a table, `md` or `csv`: one row per group of clips (subset, then source)
/// and model (the ground truth first, where there is one), with the clips each model took
/// of the group's, MPJPE (pooled, per clip, on 64-frame windows), MPJPE-NT, GeoDist, the
/// acceleration error, R@1, R@3, FID, matching score, diversity, multimodality and, where
/// another model refused some of its clips, MPJPE on the clips all models took (and their
/// count); a column with no figure in any row is left out.
#[must_use]
pub fn table(metrics: &MetricsFile, format: &str) -> String {
    let mut groups: Vec<String> = metrics
        .models
        .iter()
        .flat_map(|m| m.groups().map(|g| g.0))
        .collect();
    groups.sort_by_key(|g| (g.starts_with("source "), g.clone()));
    groups.dedup();
    let header: Vec<String> = [
        "subset",
        "model",
        "clips",
        "MPJPE",
        "per clip",
        "w64",
        "MPJPE-NT",
        "GeoDist",
        "accel",
        "R@1",
        "R@3",
        "FID",
        "matching",
        "diversity",
        "multimodality",
        "MPJPE on clips all took",
    ]
    .map(String::from)
    .to_vec();
    let num =
        |v: Option<f64>, digits: usize| v.map_or("-".to_string(), |x| format!("{x:.digits$}"));
    let mut lines = Vec::new();
    for g in &groups {
        let truth = metrics
            .ground_truth
            .as_ref()
            .and_then(|t| t.subsets.get(g))
            .map(|e| ("ground truth", e));
        let models = metrics.models.iter().filter_map(|m| {
            m.groups()
                .find(|(k, _)| k == g)
                .map(|(_, e)| (m.id.as_str(), e))
        });
        for (id, e) in truth.into_iter().chain(models) {
            let r = |k: usize| e.r_precision.map(|r| r[k]);
            let clips = e
                .coverage
                .map_or(e.clips.to_string(), |c| format!("{}/{}", c.clips, c.of));
            lines.push(vec![
                g.clone(),
                id.to_string(),
                clips,
                num(e.mpjpe, 4),
                num(e.mpjpe_per_clip, 4),
                num(e.mpjpe_w64, 4),
                num(e.mpjpe_nt, 4),
                num(e.geodist_deg, 2),
                num(e.accel_error, 4),
                num(r(0), 3),
                num(r(2), 3),
                num(e.fid, 3),
                num(e.matching_score, 3),
                num(e.diversity, 3),
                num(e.multimodality, 3),
                e.common
                    .as_ref()
                    .map_or("-".into(), |c| format!("{} ({})", num(c.mpjpe, 4), c.clips)),
            ]);
        }
    }
    // A column no row has a figure in is left out.
    let shown: Vec<bool> = (0..header.len())
        .map(|k| k < 3 || lines.iter().any(|r| r[k] != "-"))
        .collect();
    let keep = |r: Vec<String>| -> Vec<String> {
        r.into_iter()
            .zip(&shown)
            .filter_map(|(x, &s)| s.then_some(x))
            .collect()
    };
    let header = keep(header);
    let lines: Vec<Vec<String>> = lines.into_iter().map(keep).collect();
    if format == "csv" {
        std::iter::once(header)
            .chain(lines)
            .map(|r| r.join(","))
            .collect::<Vec<_>>()
            .join("\n")
            + "\n"
    } else {
        let mut out = format!(
            "| {} |\n|{}\n",
            header.join(" | "),
            "---|".repeat(header.len())
        );
        for r in lines {
            out.push_str(&format!("| {} |\n", r.join(" | ")));
        }
        out
    }
}

/// A gated metric: its name, its value in a subset, and whether lower is better.
type Gated = (String, Option<f64>, bool);

/// The metrics `--check` gates, in their own direction: lower is better for the errors,
/// FID and the matching score, higher for R-Precision and the share of clips taken;
/// diversity is not gated.
fn gated(s: &SubsetMetrics) -> Vec<Gated> {
    let mut out: Vec<Gated> = [
        ("mpjpe", s.mpjpe),
        ("mpjpe_per_clip", s.mpjpe_per_clip),
        ("mpjpe_w64", s.mpjpe_w64),
        ("mpjpe_nt", s.mpjpe_nt),
        ("geodist_deg", s.geodist_deg),
        ("accel_error", s.accel_error),
        ("fid", s.fid),
        ("matching_score", s.matching_score),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_string(), v, true))
    .collect();
    for k in 0..3 {
        let v = s.r_precision.map(|r| r[k]);
        out.push((format!("r_precision@{}", k + 1), v, false));
    }
    let share = s.coverage.map(|c| c.clips as f64 / c.of.max(1) as f64);
    out.push(("coverage".to_string(), share, false));
    out
}

/// Why `against` cannot be checked against `baseline`: a baseline without a model or
/// without a metric (the gate could never fail), or the two files of another dataset
/// (folder name, clip count), split, evaluator or repeat count of the text metrics.
pub fn comparable(baseline: &MetricsFile, against: &MetricsFile) -> Result<(), String> {
    let metrics = baseline
        .models
        .iter()
        .flat_map(|m| m.groups().map(|g| g.1))
        .flat_map(gated)
        .filter(|g| g.1.is_some())
        .count();
    if metrics == 0 {
        return Err(format!(
            "the baseline has {} models and no metric: a check against it could never fail",
            baseline.models.len()
        ));
    }
    let name = |d: &str| {
        std::path::Path::new(d)
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
    };
    // The clip count is compared where both files have it (older files do not).
    let clips = match (baseline.clips, against.clips) {
        (Some(b), Some(a)) => (Some(b.to_string()), Some(a.to_string())),
        _ => (None, None),
    };
    let repeats = |m: &MetricsFile| {
        let r: std::collections::BTreeSet<usize> = m
            .models
            .iter()
            .flat_map(|m| m.subsets.values().map(|s| s.repeats))
            .filter(|&r| r > 0)
            .collect();
        Some(format!("{r:?}"))
    };
    let differ = [
        ("data folder", name(&baseline.data), name(&against.data)),
        (
            "split",
            Some(baseline.split.clone()),
            Some(against.split.clone()),
        ),
        (
            "evaluator",
            baseline.evaluator.clone(),
            against.evaluator.clone(),
        ),
        ("clip count", clips.0, clips.1),
        ("repeat count", repeats(baseline), repeats(against)),
    ];
    for (what, b, a) in differ {
        if b != a {
            return Err(format!(
                "the {what} differs: {} in the baseline, {} in the file checked",
                b.unwrap_or("none".into()),
                a.unwrap_or("none".into())
            ));
        }
    }
    Ok(())
}

/// Every gated metric of a model, with its group: each subset's and source's, and the
/// transfer benchmark's MPJPE on the shared joints (lower is better) and token-distance
/// correlation (higher).
fn every_gated(m: &ModelMetrics) -> Vec<(String, String, Option<f64>, bool)> {
    let mut out: Vec<_> = m
        .groups()
        .flat_map(|(g, s)| {
            gated(s)
                .into_iter()
                .map(move |(k, v, l)| (g.clone(), k, v, l))
        })
        .collect();
    if let Some(t) = &m.transfer {
        let group = "transfer".to_string();
        out.push((group.clone(), "mpjpe_shared".into(), t.mpjpe_shared, true));
        out.push((group.clone(), "accel_shared".into(), t.accel_shared, true));
        out.push((
            group,
            "distance_pearson_r".into(),
            t.distance_pearson_r,
            false,
        ));
    }
    out
}

/// Every metric of `against` worse than `baseline`'s by more than `tolerance` (relative),
/// in its own direction, in every subset and source; a model, subset or metric of the baseline that `against` lacks
/// (or has null) counts as a regression too.
#[must_use]
pub fn check(baseline: &MetricsFile, against: &MetricsFile, tolerance: f64) -> Vec<String> {
    let mut out = Vec::new();
    for b in &baseline.models {
        let id = &b.id;
        let Some(a) = against.models.iter().find(|m| m.id == b.id) else {
            out.push(format!("{id}: missing"));
            continue;
        };
        let theirs = every_gated(a);
        for (group, name, bv, lower) in every_gated(b) {
            let Some(bx) = bv else { continue };
            let found = theirs.iter().find(|t| (&t.0, &t.1) == (&group, &name));
            let Some(ax) = found.and_then(|t| t.2) else {
                out.push(format!("{id} {group} {name}: {bx} -> null"));
                continue;
            };
            let slack = tolerance * bx.abs();
            let worse = if lower {
                ax > bx + slack
            } else {
                ax < bx - slack
            };
            if worse {
                out.push(format!("{id} {group} {name}: {bx} -> {ax}"));
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn file(v: serde_json::Value) -> MetricsFile {
        serde_json::from_value(v).unwrap()
    }

    #[test]
    fn check_goes_by_each_metrics_direction() {
        let v = serde_json::json!({"models": [{"id": "m", "subsets": {"h": {"clips": 1,
            "mpjpe": 1.0, "fid": 2.0, "r_precision": [0.5, 0.6, 0.7], "diversity": 3.0}}}]});
        let base = file(v.clone());
        let same = check(&base, &base, 0.02);
        assert!(same.is_empty(), "{same:?}");
        let mut worse = v.clone();
        worse["models"][0]["subsets"]["h"]["mpjpe"] = serde_json::json!(1.03);
        worse["models"][0]["subsets"]["h"]["r_precision"] = serde_json::json!([0.48, 0.6, 0.7]);
        worse["models"][0]["subsets"]["h"]["diversity"] = serde_json::json!(0.1);
        let found = check(&base, &file(worse), 0.02);
        assert_eq!(found.len(), 2, "{found:?}");
        assert!(found[0].contains("h mpjpe") && found[1].contains("r_precision@1"));
        let mut better = v.clone();
        better["models"][0]["subsets"]["h"]["mpjpe"] = serde_json::json!(0.5);
        better["models"][0]["subsets"]["h"]["fid"] = serde_json::json!(1.0);
        assert!(check(&base, &file(better), 0.02).is_empty());
        let gone = file(serde_json::json!({"models": []}));
        assert_eq!(check(&base, &gone, 0.02), ["m: missing"]);
    }

    #[test]
    fn transfer_sources_and_coverage_are_gated_too() {
        let v = serde_json::json!({"models": [{"id": "m", "subsets": {"h": {"clips": 2,
            "coverage": {"clips": 2, "of": 2}}}, "sources": {"bvh/a": {"clips": 1,
            "mpjpe_w64": 0.1}}, "transfer": {"pairs": 3, "skipped": 0, "mpjpe_shared": 0.2,
            "accel_shared": 0.01, "ci95": {"mpjpe_shared": 0.01}, "distance_pearson_r": 0.9,
            "distance_pairs": 3}}]});
        let base = file(v.clone());
        assert!(check(&base, &base, 0.02).is_empty());
        let mut worse = v;
        let m = &mut worse["models"][0];
        m["subsets"]["h"]["coverage"]["clips"] = 1.into();
        m["sources"]["bvh/a"]["mpjpe_w64"] = 0.2.into();
        m["transfer"]["mpjpe_shared"] = 0.3.into();
        m["transfer"]["accel_shared"] = 0.02.into();
        m["transfer"]["distance_pearson_r"] = serde_json::Value::Null;
        assert_eq!(
            check(&base, &file(worse), 0.02),
            [
                "m h coverage: 1 -> 0.5",
                "m source bvh/a mpjpe_w64: 0.1 -> 0.2",
                "m transfer mpjpe_shared: 0.2 -> 0.3",
                "m transfer accel_shared: 0.01 -> 0.02",
                "m transfer distance_pearson_r: 0.9 -> null",
            ]
        );
    }

    #[test]
    fn a_metric_null_or_absent_in_the_new_file_is_a_regression() {
        let base = file(serde_json::json!({"models": [{"id": "m", "subsets": {"h":
            {"clips": 1, "fid": 2.0}}}]}));
        let null = file(serde_json::json!({"models": [{"id": "m", "subsets": {"h":
            {"clips": 1, "fid": null}}}]}));
        assert_eq!(check(&base, &null, 0.02), ["m h fid: 2 -> null"]);
        let absent = file(serde_json::json!({"models": [{"id": "m", "subsets": {}}]}));
        assert_eq!(check(&base, &absent, 0.02), ["m h fid: 2 -> null"]);
    }
}
