//! The text encoder: all-MiniLM-L6-v2 exported to ONNX by `train/` (`python -m
//! necro.text_encoder export`, run by scripts/setup-python.sh into models/text-encoder),
//! with its tokenizer.json read by the HF `tokenizers` crate, so joint-name and caption
//! embeddings are the same here as in training: 384-d, mean-pooled, L2-normalized.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use ndarray::Array2;
use ort::session::Session;
use ort::value::TensorRef;
use tokenizers::Tokenizer;

use super::{ModelError, session};
use crate::clean::{NearestNames, TextEmbedder};

/// The embedding size.
pub const DIM: usize = 384;
/// Texts are cut to this many tokens (the model's max_seq_length).
const MAX_TOKENS: usize = 256;
/// Texts per run.
const BATCH: usize = 64;

/// The text encoder's session and tokenizer.
pub struct TextEncoder {
    tokenizer: Tokenizer,
    session: Session,
    dir: PathBuf,
}

/// Where the setup puts the text encoder: `models/text-encoder` of the project.
#[must_use]
pub fn default_dir() -> PathBuf {
    super::project_roots()
        .into_iter()
        .map(|r| r.join("models/text-encoder"))
        .find(|d| d.join("model.onnx").is_file())
        .unwrap_or_else(|| PathBuf::from("models/text-encoder"))
}

impl TextEncoder {
    /// Loads `dir/model.onnx` and `dir/tokenizer.json`.
    pub fn load(dir: &Path, threads: usize) -> Result<TextEncoder, ModelError> {
        let tokenizer_path = dir.join("tokenizer.json");
        let tokenizer = Tokenizer::from_file(&tokenizer_path).map_err(|e| ModelError::Model {
            path: tokenizer_path.display().to_string(),
            message: format!("{e} (run `bash scripts/setup-python.sh` to export the text encoder)"),
        })?;
        Ok(TextEncoder {
            tokenizer,
            session: session(&dir.join("model.onnx"), threads)?,
            dir: dir.to_path_buf(),
        })
    }

    /// One 384-d unit vector per text. Texts run in batches of equal token count, none
    /// padded, so a text's embedding depends on its tokens alone: ONNX Runtime's CPU kernels
    /// give a row the same bits in any batch, where a padded row differs in its last bits.
    /// Texts of the same tokens ("Chest", "chest") run once.
    pub fn encode(&mut self, texts: &[&str]) -> Result<Vec<Vec<f32>>, ModelError> {
        let mut tokens = Vec::with_capacity(texts.len());
        for text in texts {
            // One text at a time: the batch call tokenizes on rayon's pool, whose workers may
            // be waiting for this very call (the names pass's fallback).
            let e = self
                .tokenizer
                .encode(*text, true)
                .map_err(|e| self.err(e.to_string()))?;
            let ids: Vec<i64> = e
                .get_ids()
                .iter()
                .take(MAX_TOKENS)
                .map(|&i| i64::from(i))
                .collect();
            tokens.push(ids);
        }
        let mut distinct: Vec<&Vec<i64>> = tokens.iter().collect();
        distinct.sort_by_key(|t| (t.len(), *t));
        distinct.dedup();
        let mut vectors = HashMap::with_capacity(distinct.len());
        for same in distinct.chunk_by(|a, b| a.len() == b.len()) {
            for batch in same.chunks(BATCH) {
                vectors.extend(batch.iter().copied().zip(self.run(batch)?));
            }
        }
        Ok(tokens.iter().map(|t| vectors[t].clone()).collect())
    }

    fn err(&self, message: String) -> ModelError {
        model_error(&self.dir, message)
    }

    /// The embeddings of token rows of one length.
    fn run(&mut self, rows: &[&Vec<i64>]) -> Result<Vec<Vec<f32>>, ModelError> {
        // Not `self.err`: the session is borrowed mutably below.
        let err = |message: String| model_error(&self.dir, message);
        let shape = (rows.len(), rows[0].len());
        let flat = rows.iter().flat_map(|r| r.iter().copied()).collect();
        let ids = Array2::from_shape_vec(shape, flat).map_err(|e| err(e.to_string()))?;
        let mask = Array2::<i64>::ones(shape);
        let inputs = ort::inputs![
            "input_ids" => TensorRef::from_array_view(&ids).map_err(|e| err(e.to_string()))?,
            "attention_mask" => TensorRef::from_array_view(&mask).map_err(|e| err(e.to_string()))?,
        ];
        let outputs = self.session.run(inputs).map_err(|e| err(e.to_string()))?;
        let (shape, values) = outputs["embedding"]
            .try_extract_tensor::<f32>()
            .map_err(|e| err(e.to_string()))?;
        if shape.len() != 2 || shape[1] as usize != DIM {
            return Err(err(format!(
                "embedding of shape {shape:?}, expected [N, {DIM}]"
            )));
        }
        Ok(values.chunks_exact(DIM).map(<[f32]>::to_vec).collect())
    }
}

fn model_error(dir: &Path, message: String) -> ModelError {
    ModelError::Model {
        path: dir.display().to_string(),
        message,
    }
}

impl TextEmbedder for TextEncoder {
    fn embed(&mut self, texts: &[&str]) -> Result<Vec<Vec<f32>>, String> {
        self.encode(texts).map_err(|e| e.to_string())
    }
}

/// MiniLM embeddings of every distinct text.
pub fn embed_all(
    text: &mut TextEncoder,
    texts: impl IntoIterator<Item = String>,
) -> Result<HashMap<String, Vec<f32>>, ModelError> {
    let mut distinct: Vec<String> = texts.into_iter().collect();
    distinct.sort();
    distinct.dedup();
    let refs: Vec<&str> = distinct.iter().map(String::as_str).collect();
    let vectors = text.encode(&refs)?;
    Ok(distinct.into_iter().zip(vectors).collect())
}

/// A [`TextEncoder`] behind a file of the embeddings it gave before: one file per encoder
/// and machine (named by the xxh3 of the encoder's files, the ONNX Runtime library's name
/// and the CPU features its kernels are chosen by) in the user's cache folder, so a build
/// embeds only the names no build before it did, and loads the encoder only then. Exact: an
/// embedding depends on its text alone ([`TextEncoder::encode`]), so a cached one has the
/// bits the encoder would give.
pub struct CachedEncoder {
    dir: PathBuf,
    threads: usize,
    encoder: Option<TextEncoder>,
    /// The cache file; none where there is no cache folder or the encoder's files are missing.
    file: Option<PathBuf>,
    known: HashMap<String, Vec<f32>>,
}

/// The cache folder: `UVU_CACHE_DIR` (empty: no cache), else `$XDG_CACHE_HOME/uvu`, else
/// `~/.cache/uvu`.
#[must_use]
pub fn cache_dir() -> Option<PathBuf> {
    let var = |k: &str| std::env::var_os(k).map(PathBuf::from);
    match var("UVU_CACHE_DIR") {
        Some(d) => (!d.as_os_str().is_empty()).then_some(d),
        None => var("XDG_CACHE_HOME")
            .map(|d| d.join("uvu"))
            .or_else(|| var("HOME").map(|h| h.join(".cache/uvu"))),
    }
}

/// What the cache file of the encoder in `dir` is named by; `None` where a file is missing.
fn encoder_key(dir: &Path) -> Option<String> {
    let mut h = xxhash_rust::xxh3::Xxh3::new();
    let mut block = vec![0; 1 << 20];
    for name in ["model.onnx", "model.onnx.data", "tokenizer.json"] {
        let mut file = std::fs::File::open(dir.join(name)).ok()?;
        loop {
            let n = std::io::Read::read(&mut file, &mut block).ok()?;
            if n == 0 {
                break;
            }
            h.update(&block[..n]);
        }
    }
    let library = super::runtime_library().ok()?;
    h.update(library.file_name()?.as_encoded_bytes());
    #[cfg(target_arch = "x86_64")]
    for (name, on) in [
        ("avx", std::arch::is_x86_feature_detected!("avx")),
        ("avx2", std::arch::is_x86_feature_detected!("avx2")),
        ("fma", std::arch::is_x86_feature_detected!("fma")),
        ("avx512f", std::arch::is_x86_feature_detected!("avx512f")),
        ("avx512bw", std::arch::is_x86_feature_detected!("avx512bw")),
        (
            "avx512vnni",
            std::arch::is_x86_feature_detected!("avx512vnni"),
        ),
    ] {
        h.update(if on { name.as_bytes() } else { b"-" });
    }
    Some(format!("{:032x}", h.digest128()))
}

/// The cache file: entries (text length as u32, the text, DIM float32; little-endian), then
/// the xxh3-128 of the entries. A file that fails it (cut short, or written over by two
/// processes at once) reads as empty.
fn read_cache(path: &Path) -> HashMap<String, Vec<f32>> {
    let mut known = HashMap::new();
    let Ok(bytes) = std::fs::read(path) else {
        return known;
    };
    let Some((mut rest, sum)) = bytes.split_last_chunk::<16>() else {
        return known;
    };
    if xxhash_rust::xxh3::xxh3_128(rest).to_le_bytes() != *sum {
        return known;
    }
    while let Some((len, tail)) = rest.split_first_chunk::<4>() {
        let len = u32::from_le_bytes(*len) as usize;
        let Some((text, tail)) = tail.split_at_checked(len) else {
            break;
        };
        let Some((vector, tail)) = tail.split_at_checked(4 * DIM) else {
            break;
        };
        let Ok(text) = std::str::from_utf8(text) else {
            break;
        };
        let vector = vector
            .chunks_exact(4)
            .map(|b| f32::from_le_bytes(b.try_into().expect("4 bytes")))
            .collect();
        known.insert(text.to_string(), vector);
        rest = tail;
    }
    known
}

/// Writes the cache file whole, through a temporary file of its own renamed over it (of
/// writers at the same time one wins; what the others add is embedded again).
fn write_cache(path: &Path, known: &HashMap<String, Vec<f32>>) -> std::io::Result<()> {
    static WRITES: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let mut texts: Vec<&String> = known.keys().collect();
    texts.sort();
    let mut bytes = Vec::new();
    for text in texts {
        let len = u32::try_from(text.len()).map_err(std::io::Error::other)?;
        bytes.extend(len.to_le_bytes());
        bytes.extend(text.as_bytes());
        bytes.extend(known[text].iter().flat_map(|x| x.to_le_bytes()));
    }
    bytes.extend(xxhash_rust::xxh3::xxh3_128(&bytes).to_le_bytes());
    std::fs::create_dir_all(path.parent().unwrap_or(Path::new(".")))?;
    let n = WRITES.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let tmp = path.with_extension(format!("tmp{}-{n}", std::process::id()));
    std::fs::write(&tmp, bytes)
        .and_then(|()| std::fs::rename(&tmp, path))
        .inspect_err(|_| {
            // A full disk leaves no partial file behind.
            let _ = std::fs::remove_file(&tmp);
        })
}

impl CachedEncoder {
    /// The encoder of `dir` (loaded with `threads` on the first text not cached) behind its
    /// cache file in `cache` (none: no cache).
    #[must_use]
    pub fn open(dir: &Path, threads: usize, cache: Option<&Path>) -> CachedEncoder {
        // Without a cache folder the encoder's 90 MB are not read for a key.
        let file = cache
            .and_then(|c| encoder_key(dir).map(|key| c.join(format!("text-embeddings-{key}.bin"))));
        CachedEncoder {
            dir: dir.to_path_buf(),
            threads,
            encoder: None,
            known: file.as_deref().map(read_cache).unwrap_or_default(),
            file,
        }
    }

    /// Whether the encoder itself was loaded (some text was not in the cache).
    #[must_use]
    pub fn loaded(&self) -> bool {
        self.encoder.is_some()
    }

    /// One 384-d unit vector per text, as [`TextEncoder::encode`] gives it.
    pub fn encode(&mut self, texts: &[&str]) -> Result<Vec<Vec<f32>>, ModelError> {
        let mut missing: Vec<&str> = texts
            .iter()
            .copied()
            .filter(|t| !self.known.contains_key(*t))
            .collect();
        if !missing.is_empty() {
            missing.sort_unstable();
            missing.dedup();
            let encoder = match &mut self.encoder {
                Some(e) => e,
                None => self
                    .encoder
                    .insert(TextEncoder::load(&self.dir, self.threads)?),
            };
            let vectors = encoder.encode(&missing)?;
            self.known
                .extend(missing.iter().map(|t| t.to_string()).zip(vectors));
            // A cache that cannot be written is left alone: it only saves time.
            if let Some(file) = &self.file {
                let _ = write_cache(file, &self.known);
            }
        }
        Ok(texts.iter().map(|t| self.known[*t].clone()).collect())
    }
}

impl TextEmbedder for CachedEncoder {
    fn embed(&mut self, texts: &[&str]) -> Result<Vec<Vec<f32>>, String> {
        self.encode(texts).map_err(|e| e.to_string())
    }
}

/// The names pass's nearest-neighbour fallback over the shipped text encoder
/// ([`default_dir`]) and its cache ([`CachedEncoder`]), loaded on the first name the rules
/// cannot map.
#[must_use]
pub fn nearest_names() -> NearestNames {
    NearestNames::new(|| {
        let encoder = CachedEncoder::open(&default_dir(), 1, cache_dir().as_deref());
        Ok(Box::new(encoder) as Box<dyn TextEmbedder>)
    })
}
