//! `uvu`: the command line. Parses arguments, runs the command (src/cli/, one file per
//! group of commands), maps errors to the exit code.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

#[macro_use]
mod cli;

use cli::{dataset, file, generate, look, model, search};

/// UvU: build, clean and evaluate the Unified BVH Universe of motion data.
#[derive(Parser)]
#[command(version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Describe a motion file: joints, hierarchy, channels, frames, fps, diameter and
    /// anything the reader tolerated. FBX and glTF files hold takes (FBX animation
    /// stacks, glTF animations): all are listed (`takes`), one is described (`take`: the
    /// first, or the one --take names). Scene formats are sampled at their own frame rate
    /// (glTF has none: 30 fps).
    Info(file::InfoArgs),
    /// Convert a motion file to BVH. BVH in gives the same hierarchy, names, channel
    /// layout and values out. FBX and glTF are sampled at --fps (default: the file's own
    /// frame rate; glTF has none: 30) and give one take: the first, or the one --take
    /// names (`uvu info` lists them). Joints whose translation is animated get position
    /// channels; rotations are written as Zrotation Xrotation Yrotation.
    Convert(file::ConvertArgs),
    /// Build a dataset from a raw folder: read every file, run the pipeline's passes, cut
    /// windows, dedupe, and write Parquet shards (motions-NNNNN, skeletons, rejects) and
    /// manifest.json. Every input ends up in the clips or in the rejects, with a reason.
    /// Resumable: a rerun skips the chunks of files already done (same paths, same
    /// sha256). Exits 0 when the build ran, even if inputs were rejected.
    Build(dataset::BuildArgs),
    /// Join the folders of `uvu build --shard I/N` workers into one dataset, deduping
    /// clips across them. Complete datasets (builds of any source or input, outputs of
    /// `uvu augment`) are joined the same way: their clips in order, a clip whose motion
    /// an earlier one has becomes a reject "duplicate of ID", manifest.json lists the
    /// folders joined.
    Merge(dataset::MergeArgs),
    /// Tables of a dataset: clips, frames, hours, skeletons and joints per subset; per
    /// source, subset and split; rejects by stage and reason.
    Stats(dataset::StatsArgs),
    /// Write one clip of a dataset as BVH, in diameter units (the skeleton's diameter is
    /// 1), with only the root translating.
    Export(dataset::ExportArgs),
    /// Augment a built dataset: rest-pose variants (the pose at a drawn frame becomes the
    /// rest pose; paper eqs. 1-4), mirrored copies (by canonical left/right names) and
    /// topology variants (a leaf chain dropped, a bone split, siblings reordered). Every
    /// variant keeps the source's world-space motion exactly (topology: on the joints both
    /// skeletons share). Writes a dataset folder of the augmented clips only, each with
    /// `augmented_from` and `augmentation` (JSON); variants that cannot be made (a
    /// skeleton without left/right pairs) are listed in rejects.parquet with the reason.
    /// The same seed gives the same output.
    Augment(dataset::AugmentArgs),
    /// Tokenize a motion file: it is cleaned by the built-in BVH pipeline (diameter
    /// units, canonical names, 30 fps) and encoded; CODES.json holds `model`, `fps`,
    /// `frames` (T), `downsample` (r), `start_position` and `codes` (T/r lists of R ints,
    /// T rounded up to a multiple of r by repeating the last frame).
    Tokenize(model::TokenizeArgs),
    /// Decode CODES.json onto a skeleton: FILE's cleaned rest pose, raw joint names and
    /// units; frames and fps from CODES.json.
    Decode(model::DecodeArgs),
    /// Motion transfer: SRC's motion encoded and decoded onto TARGET's skeleton (its
    /// cleaned rest pose, names and units).
    Transfer(model::TransferArgs),
    /// Encode and decode a file on its own skeleton; write the result and print MPJPE,
    /// MPJPE-NT (diameter units) and GeoDist (degrees) against the cleaned input.
    Reconstruct(model::ReconstructArgs),
    /// Clean a motion through the tokenizer: encoded and decoded on its own cleaned
    /// skeleton (written in the file's units and raw names), the frame count kept;
    /// --keep-trajectory keeps the root's path exactly. What the codes cannot say (jitter,
    /// single-joint spikes) is dropped, and so is what they say badly.
    Denoise(model::DenoiseArgs),
    /// One motion from several, in order, on the first one's skeleton (the others
    /// transferred onto it): by default their codes are joined and decoded together, so
    /// the decoder makes each seam; --method concat and crossfade are the plain ways to
    /// compare with. The frames are the parts' summed (each cleaned at the built-in
    /// pipeline's rate).
    Compose(model::ComposeArgs),
    /// A motion for a caption on any skeleton: the text-to-motion generator (a masked
    /// transformer over the tokenizer's codes, classifier-free guidance) draws the codes,
    /// the tokenizer decodes them on the skeleton of --skeleton. Same seed, same bytes.
    Generate(generate::GenerateArgs),
    /// The motion between two others: START's and END's codes kept, --frames of codes
    /// between them generated (with --text, for that caption), decoded on --skeleton.
    Inbetween(generate::InbetweenArgs),
    /// Evaluate tokenizers on a dataset split: every clip reconstructed on its skeleton,
    /// MPJPE / MPJPE-NT / GeoDist per subset, and in the evaluator's space FID, diversity,
    /// R-Precision@1/2/3 and the matching score (batches of 32, repeated with a 95%
    /// interval). Writes metrics.json and prints a table (rows: models; columns: subset x
    /// metric). With --check, compares two metrics files instead.
    Eval(model::EvalArgs),
    /// List the cleaning passes, or print one's documentation.
    Passes(dataset::PassesArgs),
    /// Find motions by a caption ("a dog jumps") or like a clip or file (--like), in the
    /// evaluator's space; the dataset's clips are indexed on the first search
    /// (search-index.parquet in the dataset folder, rebuilt when the clips or the evaluator
    /// change). Prints rank, score (cosine), id, species, skeleton, texts.
    Search(search::SearchArgs),
    /// Draw a motion as a stick figure: a PNG of one pose (or --poses N of them) or a GIF
    /// of its frames, Y up, scaled to the skeleton's diameter, with the root's path and a
    /// floor grid; --compare puts more motions beside it on the same timeline (--errors:
    /// joints coloured by their distance to INPUT's). No browser or GPU needed.
    Render(look::RenderArgs),
    /// Look at a dataset or a motion file in the browser: serves a page on 127.0.0.1 (the
    /// clip list with filters and search, rejects, a 3D player with orbit, zoom, pan and
    /// a timeline; beside a clip its raw file (--input), its source (augmented clips), its
    /// reconstruction or transfer by each --model). Prints the URL; Ctrl-C stops it.
    View(look::ViewArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        // A reader that closed early (`uvu stats | head`) is not an error (as ripgrep).
        Err(err) if cli::is_broken_pipe(&err) => ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("error: {err:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Info(a) => file::info(&a),
        Command::Convert(a) => file::convert(&a),
        Command::Build(a) => dataset::build(&a),
        Command::Merge(a) => dataset::merge(&a),
        Command::Stats(a) => dataset::stats(&a),
        Command::Export(a) => dataset::export(&a),
        Command::Augment(a) => dataset::augment(&a),
        Command::Tokenize(a) => model::tokenize(&a),
        Command::Decode(a) => model::decode(&a),
        Command::Transfer(a) => model::transfer(&a),
        Command::Reconstruct(a) => model::reconstruct(&a),
        Command::Denoise(a) => model::denoise(&a),
        Command::Compose(a) => model::compose(&a),
        Command::Generate(a) => generate::generate(&a),
        Command::Inbetween(a) => generate::inbetween(&a),
        Command::Eval(a) => model::eval(&a),
        Command::Passes(a) => dataset::passes(&a),
        Command::Search(a) => search::search(&a),
        Command::Render(a) => look::render(&a),
        Command::View(a) => look::view(&a),
    }
}
