//! What `uvu view` shows: a dataset folder (its clips' metadata in memory, Theta read per
//! clip when one is opened) or one motion file (its takes), and the figures of a clip: as
//! cleaned, its raw file, its source clip (augmented clips), its reconstruction by a
//! model, its transfer onto another clip's skeleton.

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use glam::DVec3;
use serde::Serialize;

use crate::clean::Clip;
use crate::dataset::build::read_json;
use crate::dataset::manifest::Manifest;
use crate::dataset::shards::{self, MotionRow, RejectRow, SkeletonRow};
use crate::dataset::{clip_of, motion_shards};
use crate::features::Theta;
use crate::ingest::{self, Take};
use crate::look::{Figure, LookError};
use crate::model::text::{self, embed_all};
use crate::model::{TextEncoder, Tokenizer};
use crate::tokenize::{self, Prepared};

/// One clip of the list.
#[derive(Clone, Debug, Serialize)]
pub struct Entry {
    pub id: String,
    pub source: String,
    pub subset: String,
    pub species: String,
    pub split: String,
    pub skeleton: String,
    pub joints: i64,
    pub frames: i64,
    pub fps: f64,
    pub texts: Vec<String>,
    pub raw_path: String,
    pub augmented_from: Option<String>,
    pub augmentation: Option<String>,
}

/// What the page asks for first: the kind of source, the filters' values, the models.
#[derive(Clone, Debug, Serialize)]
pub struct Info {
    /// `dataset` or `file`.
    pub kind: &'static str,
    pub name: String,
    pub clips: usize,
    pub rejects: usize,
    /// Each filter (`source`, `subset`, `species`, `split`) and its values.
    pub facets: BTreeMap<&'static str, BTreeSet<String>>,
    /// The `--model` folders' names, in order.
    pub models: Vec<String>,
    /// Whether clips' raw files can be shown (a file, or a dataset with `--input`).
    pub raw: bool,
}

/// A filtered page of the clip list.
#[derive(Clone, Debug, Default)]
pub struct Query {
    /// Words that must all appear in the id, the skeleton hash or a text (any case).
    pub text: String,
    /// facet name -> the value it must have.
    pub facets: BTreeMap<String, String>,
    /// `original` (not augmented), `augmented`, or anything else for both.
    pub kind: String,
    pub offset: usize,
    pub limit: usize,
}

/// A page of rows and how many matched in all.
#[derive(Clone, Debug, Serialize)]
pub struct Page<T> {
    pub total: usize,
    pub offset: usize,
    pub rows: Vec<T>,
}

enum Kind {
    Dataset {
        /// Per entry: its shard and row.
        at: Vec<(PathBuf, usize)>,
        skeletons: HashMap<String, SkeletonRow>,
        /// The build's raw folder (`--input`).
        input: Option<PathBuf>,
        /// An augmented dataset's source folder (its manifest's `augmented_from`).
        origin: Option<PathBuf>,
    },
    File {
        path: PathBuf,
        takes: Vec<Take>,
    },
}

/// A dataset or a file, with the models that reconstruct and transfer its clips.
pub struct Source {
    kind: Kind,
    name: String,
    entries: Vec<Entry>,
    rejects: Vec<RejectRow>,
    models: Vec<(String, Mutex<Tokenizer>)>,
    text: Mutex<Option<TextEncoder>>,
}

fn entry(row: MotionRow) -> Entry {
    Entry {
        id: row.id,
        source: row.source,
        subset: row.subset,
        species: row.species,
        split: row.split,
        skeleton: row.skeleton,
        joints: row.joints,
        frames: row.frames,
        fps: row.fps,
        texts: row.texts,
        raw_path: row.raw_path,
        augmented_from: row.augmented_from,
        augmentation: row.augmentation,
    }
}

impl Source {
    /// A dataset folder (it has manifest.json) or a motion file; `input` is a dataset's raw
    /// folder; `models` are tokenizer folders, loaded now.
    pub fn open(
        path: &Path,
        input: Option<&Path>,
        models: &[PathBuf],
    ) -> Result<Source, LookError> {
        let name = path.display().to_string();
        let models = models
            .iter()
            .map(|dir| {
                let model = Tokenizer::load(dir, 1).map_err(tokenize::TokenizeError::from)?;
                Ok((model.info.name.clone(), Mutex::new(model)))
            })
            .collect::<Result<Vec<_>, LookError>>()?;
        let text = Mutex::new(None);
        if path.is_dir() {
            let manifest: Manifest = read_json(&path.join("manifest.json"))?;
            let (mut entries, mut at) = (Vec::new(), Vec::new());
            for shard in motion_shards(path)? {
                for (i, row) in shards::read_motion_metadata(&shard)?
                    .into_iter()
                    .enumerate()
                {
                    entries.push(entry(row));
                    at.push((shard.clone(), i));
                }
            }
            let skeletons =
                shards::read_skeletons_without_embeddings(&path.join("skeletons.parquet"))?
                    .into_iter()
                    .map(|s| (s.skeleton.clone(), s))
                    .collect();
            let rejects_path = path.join("rejects.parquet");
            let rejects = if rejects_path.is_file() {
                shards::read_rejects(&rejects_path)?
            } else {
                Vec::new()
            };
            let origin = manifest
                .augmented_from
                .map(PathBuf::from)
                .filter(|d| d.is_dir());
            return Ok(Source {
                kind: Kind::Dataset {
                    at,
                    skeletons,
                    input: input.map(Path::to_path_buf),
                    origin,
                },
                name,
                entries,
                rejects,
                models,
                text,
            });
        }
        if input.is_some() {
            return Err(LookError::Invalid(
                "--input names the raw folder of a dataset; PATH is a file".into(),
            ));
        }
        let takes = ingest::read_path(path, None)?;
        let file = path
            .file_name()
            .map_or(String::new(), |n| n.to_string_lossy().into_owned());
        let entries = takes
            .iter()
            .enumerate()
            .map(|(i, t)| Entry {
                id: t.name.clone().unwrap_or_else(|| format!("take {i}")),
                source: ingest::Format::of(path)
                    .map_or("bvh", ingest::Format::name)
                    .into(),
                subset: String::new(),
                species: String::new(),
                split: String::new(),
                skeleton: file.clone(),
                joints: t.motion.skeleton.len() as i64,
                frames: t.motion.frames as i64,
                fps: t.motion.fps(),
                texts: Vec::new(),
                raw_path: file.clone(),
                augmented_from: None,
                augmentation: None,
            })
            .collect();
        Ok(Source {
            kind: Kind::File {
                path: path.to_path_buf(),
                takes,
            },
            name,
            entries,
            rejects: Vec::new(),
            models,
            text,
        })
    }

    /// The page's first request.
    #[must_use]
    pub fn info(&self) -> Info {
        let mut facets: BTreeMap<&'static str, BTreeSet<String>> = BTreeMap::new();
        for e in &self.entries {
            for (k, v) in facet_values(e) {
                if !v.is_empty() {
                    facets.entry(k).or_default().insert(v.to_string());
                }
            }
        }
        Info {
            kind: match self.kind {
                Kind::Dataset { .. } => "dataset",
                Kind::File { .. } => "file",
            },
            name: self.name.clone(),
            clips: self.entries.len(),
            rejects: self.rejects.len(),
            facets,
            models: self.models.iter().map(|(n, _)| n.clone()).collect(),
            raw: match &self.kind {
                Kind::Dataset { input, .. } => input.is_some(),
                Kind::File { .. } => true,
            },
        }
    }

    /// The clips that match `q`, one page of them.
    #[must_use]
    pub fn clips(&self, q: &Query) -> Page<Entry> {
        let words: Vec<String> = q.text.split_whitespace().map(str::to_lowercase).collect();
        let hits = self.entries.iter().filter(|e| {
            let facets_match = facet_values(e)
                .iter()
                .all(|(k, v)| q.facets.get(*k).is_none_or(|want| want == v));
            let kind_match = match q.kind.as_str() {
                "original" => e.augmented_from.is_none(),
                "augmented" => e.augmented_from.is_some(),
                _ => true,
            };
            let text_match = || {
                let text = format!("{} {} {}", e.id, e.skeleton, e.texts.join(" ")).to_lowercase();
                words.iter().all(|w| text.contains(w.as_str()))
            };
            facets_match && kind_match && (words.is_empty() || text_match())
        });
        page(hits.cloned(), q)
    }

    /// A page of the rejects whose path, stage or reason holds every word of `q.text`.
    #[must_use]
    pub fn rejects(&self, q: &Query) -> Page<RejectRow> {
        let words: Vec<String> = q.text.split_whitespace().map(str::to_lowercase).collect();
        let hits = self.rejects.iter().filter(|r| {
            let t = format!("{} {} {}", r.raw_path, r.stage, r.reason).to_lowercase();
            words.iter().all(|w| t.contains(w.as_str()))
        });
        page(hits.cloned(), q)
    }

    fn entry(&self, id: &str) -> Result<usize, LookError> {
        self.entries
            .iter()
            .position(|e| e.id == id)
            .ok_or_else(|| LookError::Invalid(format!("no clip {id:?}")))
    }

    /// The figure of clip `id` as `show` asks: `clip` (cleaned), `raw` (its raw file, the
    /// frames the clip covers), `source` (an augmented clip's source), `model:NAME` (its
    /// reconstruction, joints coloured by error), `transfer:NAME:TARGET` (its motion on
    /// clip TARGET's skeleton).
    pub fn figure(&self, id: &str, show: &str) -> Result<Figure, LookError> {
        let index = self.entry(id)?;
        let (what, rest) = show.split_once(':').unwrap_or((show, ""));
        match what {
            "clip" => Ok(Figure::from_motion(&self.clip(index)?.to_motion(true), id)),
            "raw" => self.raw(index),
            "source" => self.source_clip(index),
            "model" => {
                let p = self.prepared(index)?;
                let mut model = self.model(rest)?;
                let (theta, _) = tokenize::reconstruct(&mut model, &p)?;
                let recon = p
                    .clip
                    .with_theta(&theta, p.clip.frame_time_s)
                    .to_motion(true);
                let mut f = Figure::from_motion(&recon, &format!("{id} by {rest}"));
                f.compare_with(&Figure::from_motion(&p.clip.to_motion(true), id));
                Ok(f)
            }
            "transfer" => {
                let (model_name, target_id) = rest.split_once(':').ok_or_else(|| {
                    LookError::Invalid(format!("{show:?}: give transfer:MODEL:TARGET_ID"))
                })?;
                let p = self.prepared(index)?;
                let target = self.prepared(self.entry(target_id)?)?;
                let mut model = self.model(model_name)?;
                let codes = tokenize::tokenize(&mut model, &p)?;
                let theta = tokenize::decode(&mut model, &codes, &target)?;
                let moved = target
                    .clip
                    .with_theta(&theta, p.clip.frame_time_s)
                    .to_motion(true);
                let target_id = &self.entries[self.entry(target_id)?].id;
                Ok(Figure::from_motion(&moved, &format!("{id} on {target_id}")))
            }
            _ => Err(LookError::Invalid(format!(
                "{show:?}: show clip, raw, source, model:NAME or transfer:NAME:TARGET"
            ))),
        }
    }

    fn model(&self, name: &str) -> Result<std::sync::MutexGuard<'_, Tokenizer>, LookError> {
        let (_, m) = self.models.iter().find(|(n, _)| n == name).ok_or_else(|| {
            LookError::Invalid(format!("no model {name:?} (give it with --model)"))
        })?;
        Ok(m.lock().unwrap_or_else(std::sync::PoisonError::into_inner))
    }

    /// Clip `index` as cleaned: a dataset's clip in diameter units, or a file's take
    /// through the built-in pipeline (as `uvu tokenize` cleans it).
    fn clip(&self, index: usize) -> Result<Clip, LookError> {
        match &self.kind {
            Kind::Dataset { at, skeletons, .. } => {
                let (row, s) = self.row(at, skeletons, index)?;
                Ok(clip_of(&row, s))
            }
            Kind::File { path, takes } => Ok(tokenize::clean_builtin(path, &takes[index].motion)?),
        }
    }

    fn row<'a>(
        &self,
        at: &[(PathBuf, usize)],
        skeletons: &'a HashMap<String, SkeletonRow>,
        index: usize,
    ) -> Result<(MotionRow, &'a SkeletonRow), LookError> {
        let (shard, i) = &at[index];
        let row =
            shards::read_motion_at(shard, *i).map_err(crate::dataset::build::BuildError::from)?;
        let s = skeletons.get(&row.skeleton).ok_or_else(|| {
            LookError::Invalid(format!(
                "skeleton {} is not in skeletons.parquet",
                row.skeleton
            ))
        })?;
        Ok((row, s))
    }

    /// Clip `index` ready for a model: Theta and the skeleton input (its canonical names
    /// embedded by the text encoder now, as the build embeds them: the shards' copies are
    /// not read, being most of an augmented dataset's skeletons.parquet).
    fn prepared(&self, index: usize) -> Result<Prepared, LookError> {
        let mut text = self
            .text
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        match &self.kind {
            Kind::Dataset { at, skeletons, .. } => {
                let (row, s) = self.row(at, skeletons, index)?;
                let clip = clip_of(&row, s);
                let theta = Theta {
                    frames: row.frames as usize,
                    joints: s.parents.len(),
                    values: row.theta,
                    start_position: DVec3::from_array(row.start_position),
                };
                let embed = embed_all(encoder(&mut text)?, s.canonical_names.iter().cloned())
                    .map_err(tokenize::TokenizeError::from)?;
                let input = s.input(&embed);
                let raw = clip.in_raw_units();
                Ok(Prepared {
                    clip,
                    theta,
                    input,
                    raw,
                })
            }
            Kind::File { path, takes } => {
                let take = vec![takes[index].clone()];
                Ok(tokenize::prepare_takes(
                    path,
                    take,
                    None,
                    encoder(&mut text)?,
                )?)
            }
        }
    }

    /// The raw file of clip `index` as read, the frames the clip covers.
    fn raw(&self, index: usize) -> Result<Figure, LookError> {
        let e = &self.entries[index];
        match &self.kind {
            Kind::File { takes, .. } => Ok(Figure::from_motion(&takes[index].motion, "raw")),
            Kind::Dataset { input: None, .. } => Err(LookError::Invalid(
                "the raw files are shown with --input (the build's raw folder)".into(),
            )),
            Kind::Dataset {
                input: Some(input),
                at,
                skeletons,
                ..
            } => {
                let path = input.join(&e.raw_path);
                let takes = ingest::read_path(&path, None)?;
                let Some(take) = takes.first() else {
                    return Err(LookError::Invalid(format!("{}: no take", path.display())));
                };
                let (row, _) = self.row(at, skeletons, index)?;
                let m = &take.motion;
                let start = (row.raw_start_frame.max(0) as usize).min(m.frames);
                let frames = ((e.frames as f64 / e.fps * m.fps()).round() as usize).max(1);
                let end = (start + frames).min(m.frames);
                let channels = m.skeleton.channel_count();
                let mut slice = m.clone();
                slice.values = m.values[start * channels..end * channels].to_vec();
                slice.frames = end - start;
                Ok(Figure::from_motion(&slice, &format!("raw {}", e.raw_path)))
            }
        }
    }

    /// An augmented clip's source clip, from the dataset it was made from.
    fn source_clip(&self, index: usize) -> Result<Figure, LookError> {
        let e = &self.entries[index];
        let Some(from) = &e.augmented_from else {
            return Err(LookError::Invalid(format!(
                "{} is not an augmented clip",
                e.id
            )));
        };
        match &self.kind {
            Kind::Dataset {
                origin: Some(origin),
                ..
            } => Ok(Figure::from_motion(
                &crate::dataset::export_clip(origin, from, true)?,
                from,
            )),
            Kind::Dataset { .. } => {
                // A merged folder may hold the source too.
                let i = self.entry(from).map_err(|_| {
                    LookError::Invalid(format!(
                        "the source {from} is not here and manifest.json names no folder that holds it"
                    ))
                })?;
                Ok(Figure::from_motion(&self.clip(i)?.to_motion(true), from))
            }
            Kind::File { .. } => Err(LookError::Invalid("a file has no augmented clips".into())),
        }
    }
}

/// The text encoder, loaded on first use.
fn encoder(slot: &mut Option<TextEncoder>) -> Result<&mut TextEncoder, LookError> {
    if slot.is_none() {
        let loaded =
            TextEncoder::load(&text::default_dir(), 1).map_err(tokenize::TokenizeError::from)?;
        *slot = Some(loaded);
    }
    Ok(slot.as_mut().expect("loaded above"))
}

fn facet_values(e: &Entry) -> [(&'static str, &str); 4] {
    [
        ("source", &e.source),
        ("subset", &e.subset),
        ("species", &e.species),
        ("split", &e.split),
    ]
}

fn page<T>(hits: impl Iterator<Item = T>, q: &Query) -> Page<T> {
    let mut total = 0;
    let mut rows = Vec::new();
    for (i, hit) in hits.enumerate() {
        total += 1;
        if i >= q.offset && rows.len() < q.limit {
            rows.push(hit);
        }
    }
    Page {
        total,
        offset: q.offset,
        rows,
    }
}
