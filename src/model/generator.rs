//! The exported text-to-motion generator (model.json kind `generator`): `masked.onnx`
//! (first-layer logits from tokens with masks) and `residual.onnx` (a later layer's
//! logits from the layers below it), both conditioned on a caption's MiniLM embedding or
//! on nothing (`keep` false). One motion at a time, no padding.

use std::path::Path;

use ort::session::Session;
use ort::value::TensorRef;

use super::tokenizer::{ModelInfo, ort_err};
use super::{ModelError, text};

/// A caption-conditioned model of codes: [`Generator`], or a test's stand-in.
pub trait CodeModel {
    /// K, the codebook size (the mask token is K).
    fn codebook(&self) -> usize;
    /// R, the codes per step.
    fn depth(&self) -> usize;
    /// Logits (`steps x K`) of the first layer at every step from `tokens` (codes, or K
    /// where masked), with the caption or without.
    fn masked(&mut self, tokens: &[i64], conditioned: bool) -> Result<Vec<f32>, ModelError>;
    /// Logits (`steps x K`) of `layer` (1..R) from `codes` (`steps x R`, the layers from
    /// `layer` on ignored).
    fn residual(
        &mut self,
        codes: &[i64],
        layer: usize,
        conditioned: bool,
    ) -> Result<Vec<f32>, ModelError>;
}

/// The generator's sessions and the caption it is conditioned on.
pub struct Generator {
    pub info: ModelInfo,
    masked: Session,
    residual: Session,
    /// The caption's MiniLM embedding (zeros when there is none: only unconditioned runs).
    pub caption: Vec<f32>,
    codebook: usize,
    depth: usize,
}

impl Generator {
    /// Loads the generator in `dir`.
    pub fn load(dir: &Path, threads: usize) -> Result<Generator, ModelError> {
        let info = ModelInfo::load(dir)?;
        if info.kind != "generator" {
            return Err(info.err(format!("a {} model, not a generator", info.kind)));
        }
        let Some(q) = info.quantizer.clone() else {
            return Err(info.err("model.json has no quantizer".into()));
        };
        Ok(Generator {
            masked: info.session("masked", threads)?,
            residual: info.session("residual", threads)?,
            info,
            caption: vec![0.0; text::DIM],
            codebook: q.codebook_size,
            depth: q.depth,
        })
    }

    /// The `logits` output of a run, checked to be `1 x steps x K`.
    fn logits(
        info: &ModelInfo,
        outputs: &ort::session::SessionOutputs,
        steps: usize,
        k: usize,
    ) -> Result<Vec<f32>, ModelError> {
        let (shape, values) = outputs["logits"]
            .try_extract_tensor::<f32>()
            .map_err(ort_err(info))?;
        if shape.len() != 3 || shape[1] as usize != steps || shape[2] as usize != k {
            return Err(info.err(format!(
                "logits of shape {shape:?}, expected [1, {steps}, {k}]"
            )));
        }
        Ok(values.to_vec())
    }
}

impl CodeModel for Generator {
    fn codebook(&self) -> usize {
        self.codebook
    }

    fn depth(&self) -> usize {
        self.depth
    }

    fn masked(&mut self, tokens: &[i64], conditioned: bool) -> Result<Vec<f32>, ModelError> {
        let steps = tokens.len();
        let err = ort_err(&self.info);
        let (keep, pad) = ([conditioned], vec![false; steps]);
        let outputs = self
            .masked
            .run(ort::inputs![
                "tokens" => TensorRef::from_array_view(([1, steps], tokens)).map_err(&err)?,
                "text_embedding" => TensorRef::from_array_view(([1, text::DIM], &self.caption[..])).map_err(&err)?,
                "keep" => TensorRef::from_array_view(([1], &keep[..])).map_err(&err)?,
                "pad" => TensorRef::from_array_view(([1, steps], &pad[..])).map_err(&err)?,
            ])
            .map_err(&err)?;
        Self::logits(&self.info, &outputs, steps, self.codebook)
    }

    fn residual(
        &mut self,
        codes: &[i64],
        layer: usize,
        conditioned: bool,
    ) -> Result<Vec<f32>, ModelError> {
        let steps = codes.len() / self.depth;
        let err = ort_err(&self.info);
        let (keep, pad, layer) = ([conditioned], vec![false; steps], [layer as i64]);
        let outputs = self
            .residual
            .run(ort::inputs![
                "codes" => TensorRef::from_array_view(([1, steps, self.depth], codes)).map_err(&err)?,
                "layer" => TensorRef::from_array_view(([1], &layer[..])).map_err(&err)?,
                "text_embedding" => TensorRef::from_array_view(([1, text::DIM], &self.caption[..])).map_err(&err)?,
                "keep" => TensorRef::from_array_view(([1], &keep[..])).map_err(&err)?,
                "pad" => TensorRef::from_array_view(([1, steps], &pad[..])).map_err(&err)?,
            ])
            .map_err(&err)?;
        Self::logits(&self.info, &outputs, steps, self.codebook)
    }
}
