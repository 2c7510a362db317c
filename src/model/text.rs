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

    /// One 384-d unit vector per text.
    pub fn encode(&mut self, texts: &[&str]) -> Result<Vec<Vec<f32>>, ModelError> {
        let mut out = Vec::with_capacity(texts.len());
        for batch in texts.chunks(BATCH) {
            out.extend(self.encode_batch(batch)?);
        }
        Ok(out)
    }

    fn encode_batch(&mut self, texts: &[&str]) -> Result<Vec<Vec<f32>>, ModelError> {
        let err = |message: String| ModelError::Model {
            path: self.dir.display().to_string(),
            message,
        };
        let encodings = self
            .tokenizer
            .encode_batch(texts.to_vec(), true)
            .map_err(|e| err(e.to_string()))?;
        let len = encodings
            .iter()
            .map(|e| e.get_ids().len().min(MAX_TOKENS))
            .max()
            .unwrap_or(0)
            .max(1);
        let mut ids = Array2::<i64>::zeros((texts.len(), len));
        let mut mask = Array2::<i64>::zeros((texts.len(), len));
        for (i, e) in encodings.iter().enumerate() {
            let tokens = e.get_ids().iter().zip(e.get_attention_mask());
            for (k, (&id, &m)) in tokens.take(MAX_TOKENS).enumerate() {
                ids[[i, k]] = i64::from(id);
                mask[[i, k]] = i64::from(m);
            }
        }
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

/// The names pass's nearest-neighbour fallback over the shipped text encoder
/// ([`default_dir`]), loaded on the first name the rules cannot map.
#[must_use]
pub fn nearest_names() -> NearestNames {
    NearestNames::new(|| {
        let encoder = TextEncoder::load(&default_dir(), 1).map_err(|e| e.to_string())?;
        Ok(Box::new(encoder) as Box<dyn TextEmbedder>)
    })
}
