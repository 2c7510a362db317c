//! Cutting clips into windows and rejecting the too short.

use super::{Clip, Rejected};

/// Windows of at most `window` frames without overlap. A clip shorter than `min_frames`
/// is rejected ("too short: N frames"); a last window shorter than `min_frames` is
/// dropped and its frame count returned.
pub fn cut(clip: &Clip, window: usize, min_frames: usize) -> Result<(Vec<Clip>, usize), Rejected> {
    if clip.frames < min_frames {
        return Err(Rejected(format!("too short: {} frames", clip.frames)));
    }
    let mut out = Vec::new();
    let mut dropped = 0;
    let mut start = 0;
    while start < clip.frames {
        let end = (start + window).min(clip.frames);
        if end - start < min_frames {
            dropped = end - start;
            break;
        }
        out.push(clip.slice(start, end));
        start = end;
    }
    Ok((out, dropped))
}
