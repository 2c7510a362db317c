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
    pub subsets: BTreeMap<String, SubsetMetrics>,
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

/// The figures of one subset. Errors in diameter units (MPJPE, MPJPE-NT: the means over
/// all frames and joints) and degrees (GeoDist).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SubsetMetrics {
    pub clips: usize,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub frames: Option<usize>,
    #[serde(default)]
    pub mpjpe: Option<f64>,
    #[serde(default)]
    pub mpjpe_nt: Option<f64>,
    #[serde(default)]
    pub geodist_deg: Option<f64>,
    /// R-Precision@1, @2, @3.
    #[serde(default)]
    pub r_precision: Option<[f64; 3]>,
    #[serde(default)]
    pub fid: Option<f64>,
    #[serde(default)]
    pub matching_score: Option<f64>,
    #[serde(default)]
    pub diversity: Option<f64>,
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

/// The 95% half-widths of [`SubsetMetrics`]; absent where the metric is null.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Ci95 {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mpjpe: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mpjpe_nt: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub geodist_deg: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub diversity: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub r_precision: Option<[f64; 3]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub matching_score: Option<f64>,
}

/// The transfer benchmark (`uvu eval --transfer`; `metrics::eval::transfer_metrics`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TransferMetrics {
    pub pairs: usize,
    pub skipped: usize,
    /// Mean position error on the joints both skeletons share, diameter units.
    pub mpjpe_shared: Option<f64>,
    pub ci95: TransferCi95,
    pub distance_pearson_r: Option<f64>,
    pub distance_pairs: usize,
}

/// The 95% half-width of [`TransferMetrics::mpjpe_shared`] over pairs.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TransferCi95 {
    pub mpjpe_shared: Option<f64>,
}

/// The metrics as a table: one row per model (the ground truth first, where there is one),
/// columns subset x {MPJPE, MPJPE-NT, GeoDist, R@1, R@3, FID}; `md` or `csv`.
#[must_use]
pub fn table(metrics: &MetricsFile, format: &str) -> String {
    let mut subsets: Vec<&String> = metrics
        .models
        .iter()
        .flat_map(|m| m.subsets.keys())
        .collect();
    subsets.sort();
    subsets.dedup();
    let cols = ["MPJPE", "MPJPE-NT", "GeoDist", "R@1", "R@3", "FID"];
    let mut header = vec!["model".to_string()];
    for s in &subsets {
        header.extend(cols.iter().map(|c| format!("{s} {c}")));
    }
    let num =
        |v: Option<f64>, digits: usize| v.map_or("-".to_string(), |x| format!("{x:.digits$}"));
    let truth = metrics
        .ground_truth
        .as_ref()
        .map(|t| ("ground truth", &t.subsets));
    let models = metrics.models.iter().map(|m| (m.id.as_str(), &m.subsets));
    let mut lines = Vec::new();
    for (id, entries) in truth.into_iter().chain(models) {
        let mut row = vec![id.to_string()];
        for s in &subsets {
            let e = entries.get(*s).cloned().unwrap_or_default();
            let r = |k: usize| e.r_precision.map(|r| r[k]);
            row.push(num(e.mpjpe, 4));
            row.push(num(e.mpjpe_nt, 4));
            row.push(num(e.geodist_deg, 2));
            row.push(num(r(0), 3));
            row.push(num(r(2), 3));
            row.push(num(e.fid, 3));
        }
        lines.push(row);
    }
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
/// FID and the matching score, higher for R-Precision; diversity is not gated.
fn gated(s: &SubsetMetrics) -> Vec<Gated> {
    let mut out: Vec<Gated> = [
        ("mpjpe", s.mpjpe),
        ("mpjpe_nt", s.mpjpe_nt),
        ("geodist_deg", s.geodist_deg),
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
    out
}

/// Why `against` cannot be checked against `baseline`: a baseline without a model or
/// without a metric (the gate could never fail), or the two files of another dataset
/// (folder name, clip count), split, evaluator or repeat count of the text metrics.
pub fn comparable(baseline: &MetricsFile, against: &MetricsFile) -> Result<(), String> {
    let metrics = baseline
        .models
        .iter()
        .flat_map(|m| m.subsets.values())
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

/// Every metric of `against` worse than `baseline`'s by more than `tolerance` (relative),
/// in its own direction; a model, subset or metric of the baseline that `against` lacks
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
        for (subset, bs) in &b.subsets {
            let theirs = a.subsets.get(subset).map(gated);
            for (k, (name, bv, lower)) in gated(bs).into_iter().enumerate() {
                let Some(bx) = bv else { continue };
                let Some(ax) = theirs.as_ref().and_then(|t| t[k].1) else {
                    out.push(format!("{id} {subset} {name}: {bx} -> null"));
                    continue;
                };
                let slack = tolerance * bx.abs();
                let worse = if lower {
                    ax > bx + slack
                } else {
                    ax < bx - slack
                };
                if worse {
                    out.push(format!("{id} {subset} {name}: {bx} -> {ax}"));
                }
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
