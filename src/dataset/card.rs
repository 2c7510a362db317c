//! The dataset card, `README.md` in a dataset folder (written by `uvu build`, `uvu merge`
//! and `uvu augment`): YAML front matter that Hugging Face `datasets` reads as it is
//! (`datasets.load_dataset(DIR)` gives the clips by split, and the skeletons and rejects
//! as configs), the license of each source from the pipeline's labels, and the
//! manifest's counts.
//!
//! Every motion shard holds one split (`write_split_shards`), so the card lists each
//! split's files. `features` are the Parquet columns as `datasets` reads them (polars
//! writes strings as `string_view` and lists as `large_list`).

use std::fmt::Write as _;
use std::path::Path;

use polars::prelude::DataType;

use super::build::BuildError;
use super::manifest::Manifest;
use super::shards;

/// One column as `datasets` YAML features: `dtype: X`, or `large_list: X` for lists.
fn feature(name: &str, dtype: &DataType) -> String {
    let value = |d: &DataType| match d {
        DataType::String => "string_view",
        DataType::Boolean => "bool",
        DataType::Float32 => "float32",
        DataType::Float64 => "float64",
        DataType::Int32 => "int32",
        DataType::Int64 => "int64",
        DataType::UInt32 => "uint32",
        DataType::UInt64 => "uint64",
        _ => "string",
    };
    match dtype {
        DataType::List(inner) => {
            format!("    - name: {name}\n      large_list: {}\n", value(inner))
        }
        d => format!("    - name: {name}\n      dtype: {}\n", value(d)),
    }
}

/// The `features` block of one Parquet file.
fn features(path: &Path) -> Result<String, BuildError> {
    let schema = shards::parquet_schema(path)?;
    Ok(schema.iter().map(|(n, d)| feature(n, d)).collect())
}

/// A YAML string: quoted, with `"` and `\` escaped.
fn quoted(text: &str) -> String {
    format!("\"{}\"", text.replace('\\', "\\\\").replace('"', "\\\""))
}

/// Writes `out/README.md` for the dataset whose manifest is `m` (its shards already there).
pub fn write(out: &Path, m: &Manifest) -> Result<(), BuildError> {
    let mut splits: Vec<(String, Vec<&str>)> = Vec::new();
    for name in &m.shards {
        let path = out.join(name);
        let column = shards::read_parquet(&path, Some(&["split"]))?;
        let split = column
            .column("split")
            .ok()
            .and_then(|c| {
                let c = c.str().ok()?;
                (!c.is_empty()).then(|| c.get(0).map(str::to_string))?
            })
            .unwrap_or_else(|| "train".into()); // an empty shard: any split will do
        match splits.iter_mut().find(|(s, _)| *s == split) {
            Some((_, files)) => files.push(name),
            None => splits.push((split, vec![name])),
        }
    }
    let mut y = String::from("---\n");
    let licenses = m.licenses.clone().unwrap_or_default();
    let _ = writeln!(y, "license: other");
    let _ = writeln!(
        y,
        "pretty_name: {}",
        quoted(&format!("uvu dataset ({})", m.source))
    );
    y.push_str("tags:\n- motion\n- bvh\n- uvu\nconfigs:\n- config_name: clips\n  default: true\n  data_files:\n");
    for (split, files) in &splits {
        let _ = writeln!(y, "  - split: {split}\n    path:");
        for f in files {
            let _ = writeln!(y, "    - {f}");
        }
    }
    for (config, file) in [
        ("skeletons", "skeletons.parquet"),
        ("rejects", "rejects.parquet"),
    ] {
        let _ = writeln!(
            y,
            "- config_name: {config}\n  data_files:\n  - split: train\n    path: {file}"
        );
    }
    y.push_str("dataset_info:\n");
    let first = m.shards.first().map(|s| out.join(s));
    let parts = [
        ("clips", first),
        ("skeletons", Some(out.join("skeletons.parquet"))),
        ("rejects", Some(out.join("rejects.parquet"))),
    ];
    for (config, path) in parts {
        if let Some(path) = path {
            let _ = writeln!(y, "- config_name: {config}\n  features:");
            y.push_str(&features(&path)?);
        }
    }
    y.push_str("---\n\n");

    let mut b = String::new();
    let _ = writeln!(b, "# uvu dataset: {}\n", m.source);
    let _ = writeln!(
        b,
        "Made by uvu {} (`uvu build --source {}`{}), pipeline `{}` (sha256 {}).\n",
        m.uvu_version,
        m.source,
        m.augmented_from
            .as_ref()
            .map_or(String::new(), |d| format!(", then `uvu augment` of {d}")),
        m.pipeline.file,
        m.pipeline.sha256
    );
    let _ = writeln!(
        b,
        "{} clips ({:.3} hours, {} frames) from {} inputs; {} skeletons; {} rejects \
         (rejects.parquet says which input, at which stage and why).\n",
        m.clips, m.hours, m.frames, m.inputs, m.skeletons, m.rejects
    );
    b.push_str("| split | shards |\n|---|---|\n");
    for (split, files) in &splits {
        let _ = writeln!(b, "| {split} | {} |", files.join(", "));
    }
    b.push_str("\n## Licenses\n\nAs the pipeline's labels state them, per corpus (the `corpus` column) or path prefix:\n\n");
    if licenses.is_empty() {
        b.push_str(
            "None stated: the pipeline's labels name no license; check each source's terms.\n",
        );
    } else {
        b.push_str("| corpus | license |\n|---|---|\n");
        for (corpus, license) in &licenses {
            let _ = writeln!(b, "| {corpus} | {license} |");
        }
    }
    b.push_str(
        "\n## Loading\n\n```python\nimport datasets\nclips = datasets.load_dataset(\"DIR\")  \
         # DatasetDict by split\nskeletons = datasets.load_dataset(\"DIR\", \"skeletons\")[\"train\"]\n```\n\n\
         Each row of `clips` is a window: `theta` is (frames x joints x 9) float32 flattened \
         (schemas/README.md in the uvu repository), its skeleton the row of `skeletons` with \
         the same `skeleton` hash. polars (`pl.scan_parquet(\"DIR/motions-*.parquet\")`) and \
         duckdb (`SELECT ... FROM 'DIR/motions-*.parquet'`) read the shards as they are.\n",
    );
    Ok(crate::fsio::write_atomic(
        &out.join("README.md"),
        (y + &b).as_bytes(),
    )?)
}
