use super::{Clip, Context, Pass, PassReport, Rejected};

/// Divides lengths by the diameter.
pub struct Scale;

impl Pass for Scale {
    fn name(&self) -> &'static str {
        "scale"
    }

    fn doc(&self) -> &'static str {
        "Scale normalization: divides every offset, translation and End Site offset by the \
         diameter (the longest root-to-leaf chain of joints, summing rest offset lengths; \
         End Sites not counted), so every skeleton's diameter is 1 and MPJPE is in diameter \
         units on every dataset. The factor is kept as `diameter_raw`.\n\
         Why: datasets come in metres, centimetres and inches; a dog and a human must be \
         comparable.\n\
         Example: CMU (inches, diameter about 37) and Bandai (centimetres, about 95) both \
         end with diameter 1."
    }

    fn run(&self, clip: &mut Clip, _: &Context) -> Result<PassReport, Rejected> {
        let d = clip.diameter();
        if !(d.is_finite() && d > 0.0) {
            return Err(Rejected(format!(
                "the diameter is {d}: the skeleton has no extent"
            )));
        }
        for v in clip.offsets.iter_mut().chain(clip.translations.iter_mut()) {
            *v /= d;
        }
        for e in &mut clip.end_sites {
            e.offset /= d;
        }
        clip.diameter_raw *= d;
        Ok(PassReport::changed(format!("divided by the diameter {d}")))
    }
}
