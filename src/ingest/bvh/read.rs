//! The BVH reader: hierarchy, then frames, with the row policy of CONTRACTS.md.
//!
//! Never panics on input and never allocates by what the file claims: `Frames:` only caps
//! the first reservation, which is also bounded by the bytes left.

use glam::DVec3;

use super::number::{fast_parts, parse_f64, scaled};
use super::{BvhFile, ParseError};
use crate::motion::Motion;
use crate::skeleton::{Channel, EndSite, Skeleton};

/// Reads a BVH file from its bytes.
pub fn read(src: &[u8]) -> Result<BvhFile, ParseError> {
    read_every(src, |_| 1).map(|(file, _)| file)
}

/// Reads a BVH file keeping only every m-th frame (frames 0, m, 2m, ... at m times the
/// frame time), m = `step(frame_time_s)`; the rows between are checked as every row is
/// (an error names the line) but their numbers are not converted. Also m.
pub fn read_every(src: &[u8], step: impl Fn(f64) -> usize) -> Result<(BvhFile, usize), ParseError> {
    let mut lex = Lexer::new(src);
    let skeleton = hierarchy(&mut lex)?;
    let (frames_declared, frame_time_s, mut warnings) = motion_header(&mut lex)?;
    let step = step(frame_time_s).max(1);
    let channels = skeleton.channel_count();
    let reserve = frames_declared
        .unwrap_or(0)
        .div_ceil(step)
        .saturating_mul(channels)
        .min(src.len().saturating_sub(lex.pos) / 2 + 1);
    let rows = rows(src, lex.pos, lex.line, (channels, step), reserve)?;
    match frames_declared {
        Some(declared) if declared != rows.frames => warnings.push(format!(
            "Frames: says {declared} but {} well-formed data rows follow; all {} kept",
            rows.frames, rows.frames
        )),
        _ => {}
    }
    if let Some(bad) = rows.first_dropped {
        warnings.push(format!(
            "dropped {} line(s) after the last frame that are not frames (first at line {}, column {}: {})",
            rows.dropped, bad.line, bad.column, bad.reason
        ));
    }
    let motion = Motion {
        skeleton,
        frame_time_s: frame_time_s * step as f64,
        frames: rows.frames.div_ceil(step),
        values: rows.values,
    };
    Ok((
        BvhFile {
            motion,
            frames_declared,
            warnings,
        },
        step,
    ))
}

/// A token of the hierarchy and header, with its 1-based position.
#[derive(Clone, Copy)]
struct Token<'a> {
    text: &'a [u8],
    line: usize,
    column: usize,
}

impl Token<'_> {
    fn is(&self, keyword: &str) -> bool {
        self.text.eq_ignore_ascii_case(keyword.as_bytes())
    }

    fn show(&self) -> String {
        format!("{:?}", String::from_utf8_lossy(self.text))
    }

    fn error(&self, message: impl Into<String>) -> ParseError {
        ParseError {
            line: self.line,
            column: self.column,
            message: message.into(),
        }
    }
}

struct Lexer<'a> {
    src: &'a [u8],
    pos: usize,
    line: usize,
    line_start: usize,
}

impl<'a> Lexer<'a> {
    fn new(src: &'a [u8]) -> Self {
        let pos = if src.starts_with(b"\xEF\xBB\xBF") {
            3
        } else {
            0
        };
        Lexer {
            src,
            pos,
            line: 1,
            line_start: pos,
        }
    }

    /// Skips whitespace, counting `\n`, `\r\n` and a lone `\r` as one line end each.
    fn skip_whitespace(&mut self) {
        while let Some(&b) = self.src.get(self.pos) {
            match b {
                b'\n' => self.new_line(),
                b'\r' if self.src.get(self.pos + 1) != Some(&b'\n') => self.new_line(),
                b' ' | b'\t' | b'\r' | 0x0b | 0x0c => self.pos += 1,
                _ => break,
            }
        }
    }

    fn new_line(&mut self) {
        self.pos += 1;
        self.line += 1;
        self.line_start = self.pos;
    }

    fn here(&self) -> Token<'a> {
        Token {
            text: b"",
            line: self.line,
            column: self.pos - self.line_start + 1,
        }
    }

    fn next(&mut self) -> Option<Token<'a>> {
        self.skip_whitespace();
        let start = self.pos;
        while self
            .src
            .get(self.pos)
            .is_some_and(|b| !b.is_ascii_whitespace() && *b != 0x0b)
        {
            self.pos += 1;
        }
        (self.pos > start).then(|| Token {
            text: &self.src[start..self.pos],
            line: self.line,
            column: start - self.line_start + 1,
        })
    }

    /// The next token, or an error that names what was expected at the end of the file.
    fn expect(&mut self, what: &str) -> Result<Token<'a>, ParseError> {
        self.next().ok_or_else(|| {
            self.here()
                .error(format!("the file ends where {what} was expected"))
        })
    }

    /// The rest of the current line, trimmed (a joint name may contain spaces).
    fn rest_of_line(&mut self) -> Token<'a> {
        while matches!(self.src.get(self.pos), Some(b' ' | b'\t')) {
            self.pos += 1;
        }
        let start = self.pos;
        while self
            .src
            .get(self.pos)
            .is_some_and(|b| *b != b'\n' && *b != b'\r')
        {
            self.pos += 1;
        }
        let mut end = self.pos;
        while end > start && self.src[end - 1].is_ascii_whitespace() {
            end -= 1;
        }
        Token {
            text: &self.src[start..end],
            line: self.line,
            column: start - self.line_start + 1,
        }
    }

    fn number(&mut self, what: &str) -> Result<f64, ParseError> {
        let t = self.expect(what)?;
        match parse_f64(t.text) {
            Some(v) if v.is_finite() => Ok(v),
            Some(_) => Err(t.error(format!("{what} is not finite: {}", t.show()))),
            None => Err(t.error(format!("{what} is not a number: {}", t.show()))),
        }
    }

    fn open_brace(&mut self, joint: &str) -> Result<(), ParseError> {
        let t = self.expect(&format!("\"{{\" after {joint:?}"))?;
        if t.text == b"{" {
            Ok(())
        } else {
            Err(t.error(format!(
                "expected \"{{\" after {joint:?}, found {}",
                t.show()
            )))
        }
    }
}

/// `ROOT name` or `JOINT name`: the name is the rest of the line; a `{` ending it opens the
/// joint's block.
fn joint_name(lex: &mut Lexer) -> Result<(String, bool), ParseError> {
    let t = lex.rest_of_line();
    let (text, braced) = match t.text.strip_suffix(b"{") {
        Some(rest) => (rest.trim_ascii_end(), true),
        None => (t.text, false),
    };
    if text.is_empty() {
        return Err(t.error("a joint without a name"));
    }
    Ok((String::from_utf8_lossy(text).into_owned(), braced))
}

fn hierarchy(lex: &mut Lexer) -> Result<Skeleton, ParseError> {
    let first = lex.next().ok_or_else(|| lex.here().error("empty file"))?;
    if !first.is("HIERARCHY") {
        return Err(first.error(format!(
            "not a BVH file: expected HIERARCHY, found {}",
            first.show()
        )));
    }
    let root = lex.expect("ROOT")?;
    if !root.is("ROOT") {
        return Err(root.error(format!("expected ROOT, found {}", root.show())));
    }
    let mut s = Skeleton {
        names: Vec::new(),
        parents: Vec::new(),
        offsets: Vec::new(),
        channels: Vec::new(),
        end_sites: Vec::new(),
    };
    let mut has_offset = Vec::new();
    // The joints whose blocks are open, innermost last.
    let mut open: Vec<usize> = Vec::new();
    let mut parent = None;
    loop {
        // A new joint: its name, then its block.
        let (name, braced) = joint_name(lex)?;
        if !braced {
            lex.open_brace(&name)?;
        }
        s.names.push(name);
        s.parents.push(parent);
        s.offsets.push(DVec3::ZERO);
        s.channels.push(Vec::new());
        has_offset.push(false);
        open.push(s.names.len() - 1);
        // The block's items until the next child joint or the end of the hierarchy.
        loop {
            let Some(&joint) = open.last() else {
                return Ok(s);
            };
            let name = &s.names[joint];
            let t = lex.expect(&format!("\"}}\" closing joint {name:?}"))?;
            if t.is("OFFSET") {
                if has_offset[joint] {
                    return Err(t.error(format!("a second OFFSET in joint {name:?}")));
                }
                s.offsets[joint] = offset(lex, name)?;
                has_offset[joint] = true;
            } else if t.is("CHANNELS") {
                s.channels[joint] = channels(lex, name)?;
            } else if t.is("JOINT") {
                parent = Some(joint);
                break;
            } else if t.is("End") {
                let site = lex.rest_of_line();
                if !(site.text.is_empty() || site.text.eq_ignore_ascii_case(b"Site")) {
                    return Err(site.error(format!("expected \"Site\", found {}", site.show())));
                }
                let what = format!("the end site of {name:?}");
                lex.open_brace(&what)?;
                let o = lex.expect(&format!("OFFSET in {what}"))?;
                if !o.is("OFFSET") {
                    return Err(o.error(format!("expected OFFSET in {what}, found {}", o.show())));
                }
                let offset = offset(lex, &what)?;
                let close = lex.expect(&format!("\"}}\" closing {what}"))?;
                if close.text != b"}" {
                    return Err(close.error(format!(
                        "expected \"}}\" closing {what}, found {}",
                        close.show()
                    )));
                }
                s.end_sites.push(EndSite {
                    parent: joint,
                    offset,
                });
            } else if t.text == b"}" {
                if !has_offset[joint] {
                    return Err(t.error(format!("joint {name:?} has no OFFSET")));
                }
                open.pop();
            } else if t.is("ROOT") {
                return Err(t.error("a second ROOT inside the hierarchy"));
            } else {
                return Err(t.error(format!(
                    "unexpected {} in joint {name:?} (expected OFFSET, CHANNELS, JOINT, End Site or \"}}\")",
                    t.show()
                )));
            }
        }
    }
}

fn offset(lex: &mut Lexer, name: &str) -> Result<DVec3, ParseError> {
    let what = format!("an OFFSET value of {name:?}");
    Ok(DVec3::new(
        lex.number(&what)?,
        lex.number(&what)?,
        lex.number(&what)?,
    ))
}

fn channels(lex: &mut Lexer, name: &str) -> Result<Vec<Channel>, ParseError> {
    let n = lex.expect("the channel count")?;
    let count = std::str::from_utf8(n.text)
        .ok()
        .and_then(|s| s.parse::<usize>().ok())
        .filter(|c| *c <= 6)
        .ok_or_else(|| {
            n.error(format!(
                "the channel count of {name:?} must be an integer from 0 to 6, found {}",
                n.show()
            ))
        })?;
    let mut out: Vec<Channel> = Vec::with_capacity(count);
    for _ in 0..count {
        let t = lex.expect(&format!("a channel name of {name:?}"))?;
        let c = std::str::from_utf8(t.text)
            .ok()
            .and_then(Channel::from_name)
            .ok_or_else(|| t.error(format!("unknown channel {} in joint {name:?}", t.show())))?;
        if out.contains(&c) {
            return Err(t.error(format!(
                "channel {} listed twice in joint {name:?}",
                c.name()
            )));
        }
        out.push(c);
    }
    Ok(out)
}

/// `MOTION`, `Frames: N` (may be missing: a warning), `Frame Time: t` (finite, > 0).
fn motion_header(lex: &mut Lexer) -> Result<(Option<usize>, f64, Vec<String>), ParseError> {
    let mut warnings = Vec::new();
    let t = lex.expect("MOTION")?;
    if t.is("ROOT") {
        return Err(t.error("a second ROOT: files with several hierarchies are not supported"));
    }
    if !t.is("MOTION") {
        return Err(t.error(format!("expected MOTION, found {}", t.show())));
    }
    let mut t = lex.expect("Frames:")?;
    let mut frames_declared = None;
    if t.text.len() >= 6 && t.text[..6].eq_ignore_ascii_case(b"Frames") {
        let mut value = t.text[6..].strip_prefix(b":").unwrap_or(&t.text[6..]);
        let mut at = t;
        if value.is_empty() {
            at = lex.expect("the frame count")?;
            value = at.text.strip_prefix(b":").unwrap_or(at.text);
            if value.is_empty() {
                at = lex.expect("the frame count")?;
                value = at.text;
            }
        }
        let n = std::str::from_utf8(value)
            .ok()
            .and_then(|s| s.parse::<usize>().ok())
            .ok_or_else(|| {
                at.error(format!(
                    "Frames: must be a whole number, found {:?}",
                    String::from_utf8_lossy(value)
                ))
            })?;
        frames_declared = Some(n);
        t = lex.expect("Frame Time:")?;
    } else {
        warnings.push(format!("line {}: no Frames: line", t.line));
    }
    if !t.is("Frame") {
        return Err(t.error(format!("expected \"Frame Time:\", found {}", t.show())));
    }
    let time = lex.expect("\"Time:\"")?;
    let mut value = match time.text.get(..4) {
        Some(k) if k.eq_ignore_ascii_case(b"Time") => &time.text[4..],
        _ => return Err(time.error(format!("expected \"Time:\", found {}", time.show()))),
    };
    value = value.strip_prefix(b":").unwrap_or(value);
    let mut at = time;
    while value.is_empty() || value == b":" {
        at = lex.expect("the frame time")?;
        value = at.text.strip_prefix(b":").unwrap_or(at.text);
    }
    let frame_time = parse_f64(value)
        .filter(|v| v.is_finite() && *v > 0.0)
        .ok_or_else(|| {
            at.error(format!(
                "Frame Time must be a finite number > 0, found {:?}",
                String::from_utf8_lossy(value)
            ))
        })?;
    // The frames start on the next line.
    let rest = lex.rest_of_line();
    if !rest.text.is_empty() {
        return Err(rest.error(format!("unexpected {} after the frame time", rest.show())));
    }
    Ok((frames_declared, frame_time, warnings))
}

/// A line that is not a frame: where, and why.
struct BadLine {
    line: usize,
    column: usize,
    reason: String,
}

struct Rows {
    values: Vec<f64>,
    frames: usize,
    dropped: usize,
    first_dropped: Option<BadLine>,
}

/// Parses the data rows from `pos` (at the end of the Frame Time line, `line`). A row is
/// well-formed when it has exactly `channels` numbers; blank lines are skipped. Lines that
/// are not frames are dropped when no frame follows them, else they are an error. The
/// values of every `step`-th frame are kept; `frames` counts them all.
fn rows(
    src: &[u8],
    mut pos: usize,
    mut line: usize,
    (channels, step): (usize, usize),
    reserve: usize,
) -> Result<Rows, ParseError> {
    let mut out = Rows {
        values: Vec::with_capacity(reserve),
        frames: 0,
        dropped: 0,
        first_dropped: None,
    };
    pos = skip_line_end(src, pos);
    while pos < src.len() {
        line += 1;
        let line_start = pos;
        let row_start = out.values.len();
        let keep = out.frames.is_multiple_of(step);
        let mut count = 0;
        let mut bad: Option<BadLine> = None;
        loop {
            while matches!(src.get(pos), Some(b' ' | b'\t' | 0x0b | 0x0c)) {
                pos += 1;
            }
            let start = pos;
            if bad.is_none()
                && let Some((m, e, end)) = fast_parts(src, pos)
                && src.get(end).is_none_or(|b| is_delimiter(*b))
            {
                // The common case: a plain decimal, parsed in one pass.
                pos = end;
                count += 1;
                if count <= channels {
                    if keep {
                        out.values.push(scaled(m, e));
                    }
                    continue;
                }
            }
            while src.get(pos).is_some_and(|b| !is_delimiter(*b)) {
                pos += 1;
            }
            if pos == start {
                break;
            }
            if bad.is_some() {
                continue;
            }
            let token = &src[start..pos];
            let column = start - line_start + 1;
            if count > channels {
                bad = Some(BadLine {
                    line,
                    column,
                    reason: format!("more than the {channels} values of a frame"),
                });
                continue;
            }
            match parse_f64(token) {
                Some(v) if v.is_finite() => {
                    count += 1;
                    if count <= channels {
                        if keep {
                            out.values.push(v);
                        }
                    } else {
                        bad = Some(BadLine {
                            line,
                            column,
                            reason: format!("more than the {channels} values of a frame"),
                        });
                    }
                }
                Some(_) => {
                    return Err(ParseError {
                        line,
                        column,
                        message: format!("non-finite value {:?}", String::from_utf8_lossy(token)),
                    });
                }
                None => {
                    let shown = String::from_utf8_lossy(&token[..token.len().min(40)]);
                    bad = Some(BadLine {
                        line,
                        column,
                        reason: format!("not a number: {shown:?}"),
                    });
                }
            }
        }
        let line_end = pos;
        pos = skip_line_end(src, pos);
        if count == 0 && bad.is_none() {
            continue;
        }
        if count == channels && bad.is_none() {
            if let Some(bad) = out.first_dropped.take() {
                return Err(ParseError {
                    line: bad.line,
                    column: bad.column,
                    message: format!("{} (a malformed row between frames)", bad.reason),
                });
            }
            out.frames += 1;
            continue;
        }
        out.values.truncate(row_start);
        out.dropped += 1;
        if out.first_dropped.is_none() {
            out.first_dropped = Some(bad.unwrap_or_else(|| BadLine {
                line,
                column: line_end - line_start + 1,
                reason: format!("{count} values where a frame has {channels}"),
            }));
        }
    }
    Ok(out)
}

/// Whether `b` ends a number in a data row.
fn is_delimiter(b: u8) -> bool {
    matches!(b, b' ' | b'\t' | b'\n' | b'\r' | 0x0b | 0x0c)
}

/// The position after the line end at `pos` (`\n`, `\r\n` or `\r`), or `pos` at the end.
fn skip_line_end(src: &[u8], pos: usize) -> usize {
    match src.get(pos) {
        Some(b'\r') if src.get(pos + 1) == Some(&b'\n') => pos + 2,
        Some(b'\r' | b'\n') => pos + 1,
        _ => pos,
    }
}
