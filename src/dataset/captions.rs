//! Captions from file names and the CMU trial index (a pipeline's `[captions]`), for
//! corpora without text files. They fill a clip's `texts` (one caption) and are what the
//! evaluator trains on and R-Precision is measured with:
//! - Bandai Namco Research Motiondataset (a `bandai` folder): `dataset-N_CONTENT_STYLE_NNN`
//!   -> "CONTENT, STYLE" with dashes as spaces (`dataset-2_walk-turn-left_elderly_002` ->
//!   "walk turn left, elderly").
//! - Tencent Labrador (a `labrador` folder): `dog_ACTION_NNN` -> "a dog ACTION", `quad_`
//!   dropped, `walkrun` as "walk and run", underscores as spaces.
//! - CMU (a `cmu` folder or a `cmu_` file name with `SS_TT`): the trial's "Motion
//!   Description" from the index CSV (columns `Subject`, `Trial #`, `Motion Description`).
//!
//! Nothing else gets a caption (MANN dog codes and OpenCollar pose names say nothing of
//! the content). train/necro/labels.py applies the same rules to builds without them.

use std::collections::HashMap;
use std::path::Path;

use super::{build::BuildError, file::sha256_hex};
use crate::clean::config::CaptionRules;

/// The loaded rules.
#[derive(Clone, Debug, Default)]
pub struct Captions {
    file_names: bool,
    cmu: HashMap<(u32, u32), String>,
    /// sha256 of the CMU index (part of a chunk's resume key).
    pub sha256: String,
}

impl Captions {
    /// Loads the rules (reads the CMU index when given).
    pub fn load(rules: &CaptionRules, input: &Path) -> Result<Captions, BuildError> {
        let mut out = Captions {
            file_names: rules.file_names,
            ..Captions::default()
        };
        if let Some(rel) = &rules.cmu_index {
            // Relative to --input, or to a folder above it (a build of a sub-folder of the
            // corpus with the corpus' pipeline).
            let path = input
                .ancestors()
                .map(|a| a.join(rel))
                .find(|p| p.is_file())
                .unwrap_or_else(|| input.join(rel));
            let bytes = std::fs::read(&path).map_err(|e| {
                BuildError::Invalid(format!(
                    "{}: {e} ([captions] cmu_index, relative to --input or a folder above it)",
                    path.display()
                ))
            })?;
            out.sha256 = sha256_hex(&bytes);
            out.cmu = read_cmu_index(
                &String::from_utf8_lossy(&bytes),
                &path.display().to_string(),
            )?;
        }
        Ok(out)
    }

    /// The caption of input `rel` (relative to `--input`), if the rules give one.
    #[must_use]
    pub fn caption(&self, rel: &str) -> Option<String> {
        let parts: Vec<&str> = rel.split('/').collect();
        let file = parts.last().copied().unwrap_or(rel);
        let stem = file.rsplit_once('.').map_or(file, |(s, _)| s);
        if parts.contains(&"bandai") {
            return self.file_names.then(|| bandai(stem)).flatten();
        }
        if parts.contains(&"labrador") {
            return self.file_names.then(|| labrador(stem)).flatten();
        }
        if parts.contains(&"cmu") || stem.starts_with("cmu_") {
            let (s, t) = cmu_trial(stem)?;
            return self.cmu.get(&(s, t)).cloned();
        }
        None
    }
}

fn is_word(s: &str, extra: impl Fn(char) -> bool) -> bool {
    !s.is_empty() && s.chars().all(|c| c.is_ascii_lowercase() || extra(c))
}

fn is_number(s: &str) -> bool {
    !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit())
}

/// `dataset-N_CONTENT_STYLE_NNN` -> "CONTENT, STYLE".
fn bandai(stem: &str) -> Option<String> {
    let rest = stem.strip_prefix("dataset-")?;
    let parts: Vec<&str> = rest.split('_').collect();
    let [n, content, style, k] = parts[..] else {
        return None;
    };
    let word = |s: &str| is_word(s, |c| c.is_ascii_digit() || c == '-');
    (is_number(n) && word(content) && word(style) && is_number(k))
        .then(|| format!("{}, {}", content.replace('-', " "), style.replace('-', " ")))
}

/// `dog_ACTION_NNN` -> "a dog ACTION".
fn labrador(stem: &str) -> Option<String> {
    let rest = stem.strip_prefix("dog_")?;
    let (action, k) = rest.rsplit_once('_')?;
    if !is_number(k) || !action.split('_').all(|w| is_word(w, |_| false)) {
        return None;
    }
    let action = action
        .replace("quad_", "")
        .replace("walkrun", "walk and run");
    Some(format!("a dog {}", action.replace('_', " ")))
}

/// The first `SS_TT` (1-3 digits each) among the underscore-separated parts of a name.
fn cmu_trial(stem: &str) -> Option<(u32, u32)> {
    let parts: Vec<&str> = stem.split('_').collect();
    let short = |s: &str| is_number(s) && s.len() <= 3;
    parts
        .windows(2)
        .find(|w| short(w[0]) && short(w[1]))
        .map(|w| (w[0].parse().unwrap_or(0), w[1].parse().unwrap_or(0)))
}

/// The fields of one CSV line (double quotes, `""` inside them).
fn csv_fields(line: &str) -> Vec<String> {
    let mut fields = vec![String::new()];
    let mut quoted = false;
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match c {
            '"' if quoted && chars.peek() == Some(&'"') => {
                chars.next();
                fields.last_mut().unwrap().push('"');
            }
            '"' => quoted = !quoted,
            ',' if !quoted => fields.push(String::new()),
            c => fields.last_mut().unwrap().push(c),
        }
    }
    fields
}

/// (subject, trial) -> description of the CMU index CSV (empty descriptions skipped).
fn read_cmu_index(text: &str, path: &str) -> Result<HashMap<(u32, u32), String>, BuildError> {
    let mut lines = text.lines().enumerate();
    let header = lines.next().map(|(_, l)| csv_fields(l)).unwrap_or_default();
    let col = |name: &str| {
        header
            .iter()
            .position(|h| h == name)
            .ok_or_else(|| BuildError::Invalid(format!("{path}: line 1: no column {name:?}")))
    };
    let (s, t, d) = (col("Subject")?, col("Trial #")?, col("Motion Description")?);
    let mut out = HashMap::new();
    for (i, line) in lines {
        if line.trim().is_empty() {
            continue;
        }
        let f = csv_fields(line);
        let number = |k: usize| f.get(k).and_then(|v| v.trim().parse::<u32>().ok());
        let (Some(subject), Some(trial)) = (number(s), number(t)) else {
            return Err(BuildError::Invalid(format!(
                "{path}: line {}: no Subject / Trial # number",
                i + 1
            )));
        };
        let desc = f.get(d).map_or("", |v| v.trim());
        if !desc.is_empty() {
            out.insert((subject, trial), desc.to_string());
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rules() -> Captions {
        let mut c = Captions {
            file_names: true,
            ..Captions::default()
        };
        c.cmu = read_cmu_index(
            "\"Subject\",\"Trial #\",\"Motion Description\"\n9,2,\"run, \"\"fast\"\"\"\n9,3,\"\"\n",
            "index.csv",
        )
        .unwrap();
        c
    }

    #[test]
    fn file_names_and_the_cmu_index_give_captions() {
        let c = rules();
        let cases = [
            (
                "human/bandai/x/dataset-2_walk-turn-left_elderly_002.bvh",
                Some("walk turn left, elderly"),
            ),
            (
                "human/bandai/dataset-1_bow_normal_001.bvh",
                Some("bow, normal"),
            ),
            ("human/bandai/notes_002.bvh", None),
            (
                "nonhuman/labrador/data/dog_walkrun_007.bvh",
                Some("a dog walk and run"),
            ),
            (
                "nonhuman/labrador/dog_quad_sit_down_002.bvh",
                Some("a dog sit down"),
            ),
            ("nonhuman/labrador/dog_jump.bvh", None),
            ("human/cmu/09/09_02.bvh", Some("run, \"fast\"")),
            ("samples/cmu_09_02_run.bvh", Some("run, \"fast\"")),
            ("human/cmu/09/09_03.bvh", None),
            ("nonhuman/mann_dog/D1_ex03_KAN02_014.bvh", None),
        ];
        for (rel, want) in cases {
            assert_eq!(c.caption(rel).as_deref(), want, "{rel}");
        }
        let off = Captions::default();
        assert_eq!(
            off.caption("human/bandai/dataset-1_bow_normal_001.bvh"),
            None
        );
    }

    #[test]
    fn a_bad_index_names_the_line() {
        let err = read_cmu_index("Subject,Trial #,Motion Description\nx,1,run\n", "i.csv")
            .unwrap_err()
            .to_string();
        assert!(err.contains("i.csv: line 2"), "{err}");
        let err = read_cmu_index("Subject,Trial\n", "i.csv")
            .unwrap_err()
            .to_string();
        assert!(err.contains("Trial #"), "{err}");
    }
}
