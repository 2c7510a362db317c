//! Joint-name standardization (DESIGN.md pass 4): raw BVH joint names -> one canonical
//! vocabulary, by deterministic rules kept as data in `pipelines/names.toml` (compiled in).
//!
//! # The vocabulary
//! PascalCase, the side first, a chain number last:
//!
//! | canonical | raw examples |
//! |---|---|
//! | `Root` | `joint_Root`, `Bip01`, `base` (a dummy root outside the body) |
//! | `Hips` | `Hips`, `hip`, `pelvis`, `mixamorig:Hips`, `Hips__a8f3` |
//! | `Spine`, `Spine1`.. | `Spine`, `abdomen`, `Ab`, `LowerBack`, `upperback` (`Spine1`), `mSpine3` |
//! | `Chest`, `Chest2`.. | `chest`, `thorax`, `Chest2` |
//! | `Neck`, `Neck1`, `Head`, `HeadEnd`, `Jaw` | `lowerneck`, `upperneck`, `HeadTop_End`, `Bip01_HeadNub`, `Dog_Jaw` |
//! | `LeftShoulder` | `LeftShoulder` (Mixamo), `lCollar`, `lclavicle`, `b_LeftClav`, `Shoulder_L` |
//! | `LeftUpperArm` | `LeftArm`, `lShldr`, `UpperArm_L`, `LeftUpArm`, `lhumerus`, `DEF-upper_arm.L` |
//! | `LeftForearm` | `LeftForeArm`, `LowerArm_L`, `LeftLowArm`, `LeftElbow`, `lradius` |
//! | `LeftHand`, `LeftFingerBase`, `LeftFingers` | `lHand`, `LeftWrist`, `lwrist`; `LeftFingerBase`; `LFingers` |
//! | `LeftThumb1`, `LeftIndex1`, `LeftMiddle1`, `LeftRing1`, `LeftPinky1`.. | `LeftHandIndex1`, `lIndex2`, `lMid1`, `mHandThumb1Left` |
//! | `LeftHipJoint` | `LHipJoint`, `lhipjoint`, `lButtock` (CMU: pelvis to thigh) |
//! | `LeftThigh` | `LeftUpLeg`, `lThigh`, `UpperLeg_L`, `Bip01_L_Thigh`, `LeftHip`, `lfemur` |
//! | `LeftShin` | `LeftLeg`, `lShin`, `LowerLeg_L`, `LeftKnee`, `ltibia` |
//! | `LeftFoot`, `LeftToe` | `LeftAnkle`, `lFoot`; `LeftToeBase`, `Toes_L`, `LeftForeFoot` |
//! | `LeftEye`, `LeftEar1`, `Tail`, `Tail1`.. | `leftEye`, `mEyeLeft`, `mFaceEar1Left`, `b_Tail001` |
//!
//! plus the Second Life face (`mFaceLipUpperLeft` -> `LeftUpperLip`, ...) and end joints
//! (`LeftHand_End` -> `LeftHandEnd`). A joint is named after the bone that starts at it:
//! `LeftThigh` sits at the hip, `LeftShin` at the knee, `LeftHand` at the wrist.
//! Quadrupeds use the same words: a dog's front leg keeps the arm words of its rig
//! (MANN `LeftShoulder > LeftArm > LeftForeArm > LeftHand` becomes `LeftShoulder >
//! LeftUpperArm > LeftForearm > LeftHand`); its hind leg gets the leg words.
//!
//! # The rules (in order; the data file documents each table)
//! 1. Strip the namespace (up to the last `:`), rig prefixes (`Bip01_`, `b_`, `joint_`,
//!    `DEF-`, ...), camel prefixes (`mSpine1`), a random `__xyz` suffix, rig suffixes.
//! 2. Split into words (separators, camelCase, digits); side words (`Left`, `L`, `l` as in
//!    `lThigh`, `.L`, `_R`) give the side; one all-digit word is the chain number (leading
//!    zeros dropped: `b_Tail003` -> `Tail3`); a trailing `End`/`Nub` marks an end joint.
//! 3. Look the remaining words up as one phrase (`Up Leg` = `UpLeg` = `upleg`): in the
//!    sided table when there is a side, else in the centre table, then the sided one
//!    (`Elbow` -> `Forearm`). `lfemur`-style lower-case names may start with a side.
//! 4. In a skeleton ([`standardize`]), neighbour fixes: a `Shoulder` whose child is a
//!    `Forearm` is the upper arm (`LeftCollar > LeftShoulder > LeftElbow`), a `Hand` under a
//!    `Hand` is the `FingerBase` (CMU ASF `lwrist > lhand`), a `Thigh` over a `Thigh` is the
//!    `HipJoint`.
//!
//! Names the rules cannot place are unmapped (`None`), never guessed: helpers and
//! attachments (`Bip01_Footsteps`, `Dog_LeftArmor001`, `cyl_1`), the Labrador's side strap
//! `Dog_LeftTail001` (a tail takes no side), `child1`. The `names` pass then tries each
//! on its nearest vocabulary phrase in the text-embedding space
//! ([`crate::clean::NearestNames::nearest`], from [`NameRules::unread`] and
//! [`NameRules::phrases`]).
//!
//! # Example
//! ```
//! use uvu::clean::names::{NameRules, Side};
//! let rules = NameRules::builtin();
//! assert_eq!(rules.canonical("mixamorig:LeftUpLeg").as_deref(), Some("LeftThigh"));
//! assert_eq!(rules.canonical("lShldr").as_deref(), Some("LeftUpperArm"));
//! assert_eq!(rules.canonical("Bip01_Footsteps"), None);
//! assert_eq!(rules.side("Bip01_R_Toe0Nub"), Some(Side::Right));
//! ```

use std::collections::{BTreeMap, HashMap, HashSet};
use std::sync::OnceLock;

use serde::Deserialize;
use thiserror::Error;

/// The rules compiled into the binary.
const BUILTIN: &str = include_str!("../../pipelines/names.toml");

/// Left or right, as read from a joint name.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Side {
    Left,
    Right,
}

impl Side {
    /// The other side.
    #[must_use]
    pub fn opposite(self) -> Side {
        match self {
            Side::Left => Side::Right,
            Side::Right => Side::Left,
        }
    }

    /// `"Left"` or `"Right"`, as it starts a canonical name.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Side::Left => "Left",
            Side::Right => "Right",
        }
    }
}

/// A rules file that cannot be used, naming the key at fault.
#[derive(Debug, Error)]
pub enum NamesError {
    #[error("names rules: {0}")]
    Toml(#[from] toml::de::Error),
    #[error("names rules: `{key}`: `{part}` is not a part name (PascalCase letters and digits)")]
    BadPart { key: String, part: String },
    #[error("names rules: `{key}`: `{word}` {why}")]
    BadWord {
        key: String,
        word: String,
        why: &'static str,
    },
    #[error("names rules: `{key}`: `{phrase}` is already listed under `{first}`")]
    DuplicatePhrase {
        key: String,
        phrase: String,
        first: String,
    },
    #[error("names rules: `{key}`: `{part}` is not a part of [center] or [sided]")]
    UnknownPart { key: String, part: String },
    #[error("names rules: `{key}`: give exactly one of `parent` and `child`")]
    NeighbourShape { key: String },
}

/// The rules file as written.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RulesFile {
    strip: StripFile,
    words: WordsFile,
    #[serde(default)]
    exact: BTreeMap<String, Vec<String>>,
    center: BTreeMap<String, Vec<String>>,
    sided: BTreeMap<String, Vec<String>>,
    #[serde(default)]
    neighbour: Vec<NeighbourFile>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct StripFile {
    prefixes: Vec<String>,
    camel_prefixes: Vec<String>,
    random_suffix_marker: String,
    suffixes: Vec<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct WordsFile {
    left: Vec<String>,
    right: Vec<String>,
    end: Vec<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct NeighbourFile {
    part: String,
    parent: Option<String>,
    child: Option<String>,
    becomes: String,
}

/// Which neighbour a fix looks at.
#[derive(Debug)]
enum Relation {
    Parent(String),
    Child(String),
}

#[derive(Debug)]
struct Neighbour {
    part: String,
    relation: Relation,
    becomes: String,
}

/// The vocabulary and rules, parsed from `pipelines/names.toml` (compiled in).
#[derive(Debug)]
pub struct NameRules {
    /// Lower case, longest first.
    prefixes: Vec<String>,
    camel_prefixes: Vec<String>,
    random_suffix_marker: String,
    /// Lower case.
    suffixes: Vec<String>,
    /// Side words, lower case, longest first (the order `lfemur`-style names are tried in).
    side_words: Vec<(String, Side)>,
    /// End words, lower case.
    end: Vec<String>,
    /// Phrase key (lower case, letters run together) -> canonical part.
    exact: HashMap<String, String>,
    center: HashMap<String, String>,
    sided: HashMap<String, String>,
    /// Every (part, phrase as written, sided) of `[center]` and `[sided]`, for the
    /// nearest-neighbour fallback.
    phrases: Vec<(String, String, bool)>,
    neighbours: Vec<Neighbour>,
}

/// One name read by the rules: `side + part + number`, or `side + part + "End"`.
#[derive(Clone, Debug, PartialEq)]
struct Reading<'r> {
    side: Option<Side>,
    part: &'r str,
    number: Option<u32>,
    end: bool,
}

impl<'r> Reading<'r> {
    /// The reading, or `None` where the raw number would clash with the part's own
    /// (`UpperBack2`: `Spine1` already has one).
    fn of(side: Option<Side>, part: &'r str, number: Option<u32>, end: bool) -> Option<Self> {
        if number.is_some() && part.ends_with(|c: char| c.is_ascii_digit()) {
            return None;
        }
        Some(Reading {
            side,
            part,
            number,
            end,
        })
    }

    fn name(&self) -> String {
        let mut out = String::from(self.side.map_or("", Side::name));
        out.push_str(self.part);
        if self.end {
            if !self.part.ends_with("End") {
                out.push_str("End");
            }
        } else if let Some(n) = self.number {
            out.push_str(&n.to_string());
        }
        out
    }
}

/// The words of a stripped name, with the side, number and end marker taken out.
struct Words {
    side: Option<Side>,
    /// Both a left and a right word.
    conflict: bool,
    /// The remaining words, lower case, run together.
    key: String,
    /// The same words, lower case, spaced.
    phrase: String,
    numbers: Vec<u32>,
    /// A digit word too long for `u32`.
    bad_number: bool,
    end: bool,
}

impl NameRules {
    /// The rules of `pipelines/names.toml`, parsed once.
    #[must_use]
    pub fn builtin() -> &'static NameRules {
        static RULES: OnceLock<NameRules> = OnceLock::new();
        // The file is compiled in and parsed by a unit test, so this cannot fail at run time.
        RULES.get_or_init(|| {
            NameRules::from_toml(BUILTIN).expect("pipelines/names.toml is valid (unit-tested)")
        })
    }

    /// Parses and checks a rules file in the format of `pipelines/names.toml`.
    pub fn from_toml(text: &str) -> Result<NameRules, NamesError> {
        let file: RulesFile = toml::from_str(text)?;
        let words = |key: &str, list: Vec<String>| -> Result<Vec<String>, NamesError> {
            let mut out = Vec::with_capacity(list.len());
            for word in list {
                if word.is_empty() {
                    return Err(NamesError::BadWord {
                        key: key.to_string(),
                        word,
                        why: "is empty",
                    });
                }
                out.push(word.to_lowercase());
            }
            out.sort_by_key(|w| std::cmp::Reverse(w.len()));
            Ok(out)
        };
        let prefixes = words("strip.prefixes", file.strip.prefixes)?;
        let suffixes = words("strip.suffixes", file.strip.suffixes)?;
        let left = words("words.left", file.words.left)?;
        let right = words("words.right", file.words.right)?;
        if let Some(w) = left.iter().find(|w| right.contains(w)) {
            return Err(NamesError::BadWord {
                key: "words.right".into(),
                word: w.clone(),
                why: "is also in `words.left`",
            });
        }
        let mut side_words: Vec<(String, Side)> =
            left.into_iter().map(|w| (w, Side::Left)).collect();
        side_words.extend(right.into_iter().map(|w| (w, Side::Right)));
        side_words.sort_by_key(|(w, _)| std::cmp::Reverse(w.len()));
        let end = words("words.end", file.words.end)?;
        let mut camel_prefixes = file.strip.camel_prefixes;
        for p in &camel_prefixes {
            if p.is_empty() || !p.chars().all(char::is_lowercase) {
                return Err(NamesError::BadWord {
                    key: "strip.camel_prefixes".into(),
                    word: p.clone(),
                    why: "must be lower-case letters",
                });
            }
        }
        camel_prefixes.sort_by_key(|w| std::cmp::Reverse(w.len()));
        if file.strip.random_suffix_marker.is_empty() {
            return Err(NamesError::BadWord {
                key: "strip.random_suffix_marker".into(),
                word: String::new(),
                why: "is empty",
            });
        }
        let phrases: Vec<(String, String, bool)> = [(&file.center, false), (&file.sided, true)]
            .into_iter()
            .flat_map(|(table, sided)| {
                table.iter().flat_map(move |(part, list)| {
                    list.iter().map(move |p| (part.clone(), p.clone(), sided))
                })
            })
            .collect();
        let exact = phrase_table("exact", file.exact, true)?;
        let center = phrase_table("center", file.center, false)?;
        let sided = phrase_table("sided", file.sided, false)?;

        let is_part = |p: &str| center.values().chain(sided.values()).any(|v| v == p);
        let mut neighbours = Vec::with_capacity(file.neighbour.len());
        for (i, n) in file.neighbour.into_iter().enumerate() {
            let key = format!("neighbour[{i}]");
            let relation = match (n.parent, n.child) {
                (Some(p), None) => Relation::Parent(p),
                (None, Some(c)) => Relation::Child(c),
                _ => return Err(NamesError::NeighbourShape { key }),
            };
            let (other_field, other) = match &relation {
                Relation::Parent(p) => ("parent", p),
                Relation::Child(c) => ("child", c),
            };
            for (field, part) in [
                ("part", &n.part),
                (other_field, other),
                ("becomes", &n.becomes),
            ] {
                if !is_part(part) {
                    return Err(NamesError::UnknownPart {
                        key: format!("{key}.{field}"),
                        part: part.clone(),
                    });
                }
            }
            neighbours.push(Neighbour {
                part: n.part,
                relation,
                becomes: n.becomes,
            });
        }
        Ok(NameRules {
            prefixes,
            camel_prefixes,
            random_suffix_marker: file.strip.random_suffix_marker,
            suffixes,
            side_words,
            end,
            exact,
            center,
            sided,
            phrases,
            neighbours,
        })
    }

    /// The canonical name of one raw joint name, or `None` when the rules cannot map it.
    /// The neighbour fixes need the skeleton: see [`standardize`].
    #[must_use]
    pub fn canonical(&self, raw: &str) -> Option<String> {
        self.read(raw).map(|r| r.name())
    }

    /// The side a raw name states (`lThigh`, `UpperLeg_L`, `Dog_LeftArmor001`), also for
    /// names that stay unmapped; `None` for a centre name or one with both sides.
    #[must_use]
    pub fn side(&self, raw: &str) -> Option<Side> {
        match self.read(raw) {
            Some(r) => r.side,
            None => {
                let w = self.words(self.strip(raw));
                if w.conflict { None } else { w.side }
            }
        }
    }

    /// What the rules read in a name they cannot map, for the nearest-neighbour fallback:
    /// its words without side, number and end mark (`Dog_LeftTail001` -> `tail`, Left, 1);
    /// `None` when it has both sides, several numbers or no words.
    #[must_use]
    pub fn unread(&self, raw: &str) -> Option<Unread> {
        let w = self.words(self.strip(raw));
        if w.conflict || w.bad_number || w.numbers.len() > 1 || w.phrase.is_empty() {
            return None;
        }
        Some(Unread {
            side: w.side,
            phrase: w.phrase,
            number: w.numbers.first().copied(),
            end: w.end,
        })
    }

    /// Every phrase of the `[center]` and `[sided]` tables: (part, phrase, sided).
    #[must_use]
    pub fn phrases(&self) -> &[(String, String, bool)] {
        &self.phrases
    }

    /// Canonical names for a whole skeleton (see [`standardize`]), with these rules.
    #[must_use]
    pub fn standardize(&self, raw_names: &[String], parents: &[Option<usize>]) -> Standardized {
        self.standardize_with(raw_names, parents, &mut |_| None)
    }

    /// [`NameRules::standardize`], asking `fallback` for each name the rules cannot map
    /// (the raw name -> a canonical name, or `None` to leave it unmapped).
    pub fn standardize_with(
        &self,
        raw_names: &[String],
        parents: &[Option<usize>],
        fallback: &mut dyn FnMut(&str) -> Option<String>,
    ) -> Standardized {
        let n = raw_names.len();
        let parent = |j: usize| {
            parents
                .get(j)
                .copied()
                .flatten()
                .filter(|&p| p < n && p != j)
        };
        let mut children = vec![Vec::new(); n];
        for j in 0..n {
            if let Some(p) = parent(j) {
                children[p].push(j);
            }
        }
        let first: Vec<Option<Reading>> = raw_names.iter().map(|r| self.read(r)).collect();

        // Neighbour fixes, all decided on the first reading.
        let same = |r: &Reading, q: &Option<Reading>, part: &str| {
            q.as_ref()
                .is_some_and(|q| !q.end && q.side == r.side && q.part == part)
        };
        let mut readings = first.clone();
        for (j, reading) in readings.iter_mut().enumerate() {
            let Some(r) = reading.as_mut().filter(|r| !r.end) else {
                continue;
            };
            let rule = self.neighbours.iter().find(|rule| {
                rule.part == r.part
                    && match &rule.relation {
                        Relation::Parent(p) => parent(j).is_some_and(|q| same(r, &first[q], p)),
                        Relation::Child(c) => children[j].iter().any(|&q| same(r, &first[q], c)),
                    }
            });
            if let Some(rule) = rule {
                r.part = &rule.becomes;
            }
        }

        let mut taken = HashSet::with_capacity(n);
        let mut canonical = Vec::with_capacity(n);
        let mut unmapped = Vec::new();
        for (j, (raw, reading)) in raw_names.iter().zip(&readings).enumerate() {
            let name = match reading {
                Some(r) => r.name(),
                None => fallback(raw).unwrap_or_else(|| {
                    unmapped.push(j);
                    self.strip(raw).to_string()
                }),
            };
            let name = unique(name, &taken);
            taken.insert(name.clone());
            canonical.push(name);
        }
        Standardized {
            canonical,
            unmapped,
        }
    }

    /// Rule 1: the raw name without namespace, rig prefixes and suffixes, trimmed of
    /// separators. A strip that would leave nothing is skipped (`b_` -> `b`); a name of
    /// separators only comes back as it is (trimmed of white space).
    fn strip<'a>(&self, raw: &'a str) -> &'a str {
        let raw = raw.trim();
        let not_alnum = |c: char| !c.is_alphanumeric();
        let mut s = match raw.rfind(':') {
            Some(i) if i + 1 < raw.len() => &raw[i + 1..],
            _ => raw,
        };
        'prefixes: loop {
            for p in &self.prefixes {
                if let Some(head) = s.get(..p.len())
                    && head.eq_ignore_ascii_case(p)
                {
                    let rest = s[p.len()..].trim_start_matches(not_alnum);
                    if !rest.is_empty() {
                        s = rest;
                        continue 'prefixes;
                    }
                }
            }
            break;
        }
        for p in &self.camel_prefixes {
            if let Some(rest) = s.strip_prefix(p.as_str())
                && rest.starts_with(char::is_uppercase)
            {
                s = rest;
                break;
            }
        }
        let marker = self.random_suffix_marker.as_str();
        if let Some(i) = s.rfind(marker) {
            let tail = &s[i + marker.len()..];
            if i > 0 && !tail.is_empty() && tail.chars().all(char::is_alphanumeric) {
                s = &s[..i];
            }
        }
        for suffix in &self.suffixes {
            let cut = s.len().saturating_sub(suffix.len());
            if cut > 0 && s.is_char_boundary(cut) && s[cut..].eq_ignore_ascii_case(suffix) {
                s = &s[..cut];
                break;
            }
        }
        let s = s.trim_matches(not_alnum);
        if s.is_empty() { raw } else { s }
    }

    /// Rule 2: the words of a stripped name.
    fn words(&self, stripped: &str) -> Words {
        let mut w = Words {
            side: None,
            conflict: false,
            key: String::new(),
            phrase: String::new(),
            numbers: Vec::new(),
            bad_number: false,
            end: false,
        };
        let mut rest: Vec<String> = Vec::new();
        for word in split_words(stripped) {
            let lower = word.to_lowercase();
            let side = self
                .side_words
                .iter()
                .find_map(|(w, side)| (*w == lower).then_some(*side));
            if let Some(side) = side {
                w.conflict |= w.side.is_some_and(|s| s != side);
                w.side = Some(side);
            } else if word.chars().all(|c| c.is_ascii_digit()) {
                match word.parse() {
                    Ok(n) => w.numbers.push(n),
                    Err(_) => w.bad_number = true,
                }
            } else {
                rest.push(lower);
            }
        }
        if rest.len() > 1 && rest.last().is_some_and(|l| self.end.contains(l)) {
            rest.pop();
            w.end = true;
        }
        w.key = rest.concat();
        w.phrase = rest.join(" ");
        w
    }

    /// Rules 1 to 3 on one name.
    fn read(&self, raw: &str) -> Option<Reading<'_>> {
        let stripped = self.strip(raw);
        if let Some(part) = self.exact.get(&phrase_key(stripped)) {
            return Some(Reading {
                side: None,
                part,
                number: None,
                end: false,
            });
        }
        let w = self.words(stripped);
        if w.conflict || w.bad_number || w.numbers.len() > 1 || w.key.is_empty() {
            return None;
        }
        let (side, part) = match w.side {
            Some(side) => (Some(side), self.sided.get(&w.key)?),
            None => match self.center.get(&w.key).or_else(|| self.sided.get(&w.key)) {
                Some(part) => (None, part),
                // `lfemur`, `rhipjoint`: a lower-case name may start with its side.
                None if !stripped.chars().any(char::is_uppercase) => self.side_in_front(&w.key)?,
                None => return None,
            },
        };
        Reading::of(side, part, w.numbers.first().copied(), w.end)
    }

    /// `lfemur` -> (Left, `Thigh`): a side word in front of a sided phrase.
    fn side_in_front(&self, key: &str) -> Option<(Option<Side>, &String)> {
        self.side_words.iter().find_map(|(word, side)| {
            let rest = key.strip_prefix(word.as_str())?;
            self.sided.get(rest).map(|part| (Some(*side), part))
        })
    }
}

/// A name the rules cannot map, as read by [`NameRules::unread`].
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Unread {
    pub side: Option<Side>,
    /// The remaining words, lower case, spaced (`face jaw shaper`).
    pub phrase: String,
    number: Option<u32>,
    end: bool,
}

impl Unread {
    /// The canonical name with `part` for these words (side, chain number, end mark as
    /// the rules write them), or `None` where the number would clash with the part's own.
    #[must_use]
    pub fn name(&self, part: &str) -> Option<String> {
        Reading::of(self.side, part, self.number, self.end).map(|r| r.name())
    }
}

/// Canonical names for a whole skeleton.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Standardized {
    /// One name per joint, unique within the skeleton.
    pub canonical: Vec<String>,
    /// The joints whose raw names the rules could not map, in joint order.
    pub unmapped: Vec<usize>,
}

/// Canonical names for a whole skeleton with the builtin rules.
///
/// Each joint is read by [`NameRules::canonical`], then fixed by its neighbours (rule 4 of
/// the module doc). An unmapped joint keeps its raw name stripped of namespace, prefixes
/// and suffixes (`Dog_LeftArmor001` -> `LeftArmor001`) and is listed in `unmapped`.
/// Names are then made unique in joint order (parents first): a name already taken by an
/// earlier joint gets the next free number after its own (`Spine` -> `Spine1`, `Spine1` ->
/// `Spine2`), so CMU's `LowerBack > Spine > Spine1` becomes `Spine > Spine1 > Spine2`.
/// `parents[j]` is joint `j`'s parent (`None` for a root); a missing or out-of-range entry
/// counts as a root.
#[must_use]
pub fn standardize(raw_names: &[String], parents: &[Option<usize>]) -> Standardized {
    NameRules::builtin().standardize(raw_names, parents)
}

/// `name`, or `name` with the next free number after its trailing one.
fn unique(name: String, taken: &HashSet<String>) -> String {
    if !taken.contains(&name) {
        return name;
    }
    let base = name.trim_end_matches(|c: char| c.is_ascii_digit());
    let mut k: u64 = name[base.len()..].parse().unwrap_or(0);
    loop {
        k += 1;
        let candidate = format!("{base}{k}");
        if !taken.contains(&candidate) {
            return candidate;
        }
    }
}

/// Splits on non-alphanumeric characters, lower-to-upper case changes, letter-digit
/// changes, and before the last capital of a capital run (`LHipJoint` -> L, Hip, Joint).
fn split_words(s: &str) -> Vec<&str> {
    let chars: Vec<(usize, char)> = s.char_indices().collect();
    let mut out = Vec::new();
    let mut start: Option<usize> = None;
    for (k, &(i, c)) in chars.iter().enumerate() {
        if !c.is_alphanumeric() {
            if let Some(st) = start.take() {
                out.push(&s[st..i]);
            }
            continue;
        }
        if let Some(st) = start {
            let prev = chars[k - 1].1;
            let next = chars.get(k + 1).map(|&(_, c)| c);
            let boundary = (prev.is_lowercase() && c.is_uppercase())
                || (prev.is_ascii_digit() != c.is_ascii_digit())
                || (prev.is_uppercase()
                    && c.is_uppercase()
                    && next.is_some_and(char::is_lowercase));
            if boundary {
                out.push(&s[st..i]);
                start = Some(i);
            }
        } else {
            start = Some(i);
        }
    }
    if let Some(st) = start {
        out.push(&s[st..]);
    }
    out
}

/// A phrase as a lookup key: lower case, letters and digits only (`Up Leg` -> `upleg`).
fn phrase_key(phrase: &str) -> String {
    phrase
        .chars()
        .filter(|c| c.is_alphanumeric())
        .flat_map(char::to_lowercase)
        .collect()
}

/// A table of `Part = [phrases]` inverted to phrase key -> part, checked.
fn phrase_table(
    table: &str,
    parts: BTreeMap<String, Vec<String>>,
    digits_allowed: bool,
) -> Result<HashMap<String, String>, NamesError> {
    let mut out: HashMap<String, String> = HashMap::new();
    for (part, phrases) in parts {
        let key = format!("{table}.{part}");
        let pascal = part.starts_with(|c: char| c.is_ascii_uppercase())
            && part.chars().all(|c| c.is_ascii_alphanumeric());
        if !pascal {
            return Err(NamesError::BadPart { key, part });
        }
        for phrase in phrases {
            let k = phrase_key(&phrase);
            if k.is_empty() {
                return Err(NamesError::BadWord {
                    key,
                    word: phrase,
                    why: "has no letters",
                });
            }
            if !digits_allowed && k.chars().any(|c| c.is_ascii_digit()) {
                return Err(NamesError::BadWord {
                    key,
                    word: phrase,
                    why: "has digits (numbers come from the raw name)",
                });
            }
            if let Some(first) = out.get(&k) {
                return Err(NamesError::DuplicatePhrase {
                    key,
                    phrase,
                    first: format!("{table}.{first}"),
                });
            }
            out.insert(k, part.clone());
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rules() -> &'static NameRules {
        NameRules::builtin()
    }

    fn canon(raw: &str) -> Option<String> {
        rules().canonical(raw)
    }

    fn check(cases: &[(&str, Option<&str>)]) {
        let wrong: Vec<String> = cases
            .iter()
            .filter(|(raw, want)| canon(raw).as_deref() != *want)
            .map(|(raw, want)| format!("{raw}: got {:?}, want {want:?}", canon(raw)))
            .collect();
        assert!(wrong.is_empty(), "{}", wrong.join("\n"));
    }

    fn names(raw: &[&str]) -> Vec<String> {
        raw.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn builtin_rules_parse() {
        let r = NameRules::from_toml(BUILTIN).unwrap();
        assert!(r.center.contains_key("hips"));
        assert_eq!(r.sided.get("upleg").map(String::as_str), Some("Thigh"));
    }

    #[test]
    fn strips_namespaces_prefixes_and_random_suffixes() {
        check(&[
            ("mixamorig:LeftUpLeg", Some("LeftThigh")),
            ("mixamorig1:Hips", Some("Hips")),
            ("Character1:Spine", Some("Spine")),
            ("mixamorig_LeftArm", Some("LeftUpperArm")),
            ("Bip01_L_Thigh", Some("LeftThigh")),
            ("Bip01 R Calf", Some("RightShin")),
            ("b_Tail3", Some("Tail3")),
            ("b__Neck1", Some("Neck1")),
            ("joint_Root", Some("Root")),
            ("Dog_Jaw", Some("Jaw")),
            ("DEF-upper_arm.L", Some("LeftUpperArm")),
            ("ORG_spine", Some("Spine")),
            ("BN_Spine1", Some("Spine1")),
            ("Hips__a8f3", Some("Hips")),
            ("mSpine1", Some("Spine1")),
            ("LeftKnee_jnt", Some("LeftShin")),
        ]);
        let r = rules();
        assert_eq!(r.strip("Dog_LeftArmor001"), "LeftArmor001");
        assert_eq!(r.strip("b__LeftFinger"), "LeftFinger");
        assert_eq!(r.strip("mixamorig:HeadTop_End"), "HeadTop_End");
        // A prefix that would leave nothing, and a marker at the start, stay (trimmed).
        assert_eq!(r.strip("b_"), "b");
        assert_eq!(r.strip("__a8f3"), "a8f3");
        // `m` is a prefix only before a capital.
        assert_eq!(r.strip("mid"), "mid");
    }

    #[test]
    fn reads_sides_from_prefixes_and_suffixes() {
        let r = rules();
        let cases = [
            ("lThigh", Some(Side::Left)),
            ("rShldr", Some(Side::Right)),
            ("LHipJoint", Some(Side::Left)),
            ("RThumb", Some(Side::Right)),
            ("UpperLeg_L", Some(Side::Left)),
            ("thigh.R", Some(Side::Right)),
            ("LeftUpLeg", Some(Side::Left)),
            ("mHandIndex1Left", Some(Side::Left)),
            ("Bip01_R_Toe0Nub", Some(Side::Right)),
            ("lfemur", Some(Side::Left)),
            ("Dog_LeftArmor001", Some(Side::Left)), // unmapped, still sided
            ("Hips", None),
            ("LowerBack", None),
            ("lowerback", None),
            ("Left_R_Hand", None), // both sides: neither
        ];
        for (raw, want) in cases {
            assert_eq!(r.side(raw), want, "{raw}");
        }
        assert_eq!(canon("Left_R_Hand"), None);
        assert_eq!(Side::Left.opposite(), Side::Right);
    }

    #[test]
    fn applies_synonyms() {
        check(&[
            // thigh = upper leg = up leg = hip (with a side)
            ("LeftUpLeg", Some("LeftThigh")),
            ("UpperLeg_L", Some("LeftThigh")),
            ("b_LeftLegUpper", Some("LeftThigh")),
            ("LeftHip", Some("LeftThigh")),
            ("lThigh", Some("LeftThigh")),
            // shin = knee = lower leg = leg
            ("LeftLeg", Some("LeftShin")),
            ("LowerLeg_R", Some("RightShin")),
            ("LeftLowLeg", Some("LeftShin")),
            ("RightKnee", Some("RightShin")),
            ("rShin", Some("RightShin")),
            // shoulder = collar = clavicle; upper arm = arm = shldr
            ("LeftShoulder", Some("LeftShoulder")),
            ("lCollar", Some("LeftShoulder")),
            ("b_RightClav", Some("RightShoulder")),
            ("Shoulder_L", Some("LeftShoulder")),
            ("LeftArm", Some("LeftUpperArm")),
            ("lShldr", Some("LeftUpperArm")),
            ("LeftUpArm", Some("LeftUpperArm")),
            ("UpperArm_R", Some("RightUpperArm")),
            // forearm = lower arm = elbow; hand = wrist
            ("LeftForeArm", Some("LeftForearm")),
            ("LowerArm_L", Some("LeftForearm")),
            ("RightLowArm", Some("RightForearm")),
            ("LeftElbow", Some("LeftForearm")),
            ("Hand_L", Some("LeftHand")),
            ("RightWrist", Some("RightHand")),
            // feet
            ("LeftAnkle", Some("LeftFoot")),
            ("Foot_R", Some("RightFoot")),
            ("LeftToeBase", Some("LeftToe")),
            ("Toes_L", Some("LeftToe")),
            ("LeftToes", Some("LeftToe")),
            ("LeftForeFoot", Some("LeftToe")),
            // trunk
            ("hip", Some("Hips")),
            ("pelvis", Some("Hips")),
            ("Root Hips", Some("Hips")),
            ("abdomen", Some("Spine")),
            ("Ab", Some("Spine")),
            ("LowerBack", Some("Spine")),
            ("chest", Some("Chest")),
            ("neck", Some("Neck")),
            ("head", Some("Head")),
            // CMU's hip joint between pelvis and thigh
            ("lButtock", Some("LeftHipJoint")),
            ("RHipJoint", Some("RightHipJoint")),
            // hands, face, animals
            ("LeftFingerBase", Some("LeftFingerBase")),
            ("LFingers", Some("LeftFingers")),
            ("b__LeftFinger", Some("LeftFinger")),
            ("LThumb", Some("LeftThumb")),
            ("leftEye", Some("LeftEye")),
            ("mEyeRight", Some("RightEye")),
            ("Tail", Some("Tail")),
            ("mFaceJaw", Some("Jaw")),
            ("mFaceRoot", Some("Face")),
            ("mFaceLipUpperLeft", Some("LeftUpperLip")),
            ("mFaceLipUpperCenter", Some("UpperLip")),
            ("mFaceChin", Some("Chin")),
            // no side: the bare part
            ("Elbow", Some("Forearm")),
            ("Wrist", Some("Hand")),
        ]);
    }

    #[test]
    fn reads_lower_case_names_that_start_with_their_side() {
        check(&[
            ("lfemur", Some("LeftThigh")),
            ("rtibia", Some("RightShin")),
            ("lhipjoint", Some("LeftHipJoint")),
            ("lclavicle", Some("LeftShoulder")),
            ("lhumerus", Some("LeftUpperArm")),
            ("lradius", Some("LeftForearm")),
            ("lwrist", Some("LeftHand")),
            ("rfingers", Some("RightFingers")),
            ("lthumb", Some("LeftThumb")),
            ("ltoes", Some("LeftToe")),
            // whole phrases win over a side in front
            ("lowerback", Some("Spine")),
            ("upperback", Some("Spine1")),
            ("thorax", Some("Chest")),
            ("lowerneck", Some("Neck")),
            ("upperneck", Some("Neck1")),
        ]);
    }

    #[test]
    fn keeps_chain_numbers() {
        check(&[
            ("Spine1", Some("Spine1")),
            ("Spine2", Some("Spine2")),
            ("Chest4", Some("Chest4")),
            ("Neck1", Some("Neck1")),
            ("Tail1", Some("Tail1")),
            ("b_Tail001", Some("Tail1")),
            ("b_LeftToe002", Some("LeftToe2")),
            ("b_LeftLeg1", Some("LeftShin1")),
            ("LeftHandIndex1", Some("LeftIndex1")),
            ("LeftHandIndex", Some("LeftIndex")),
            ("lIndex2", Some("LeftIndex2")),
            ("rMid1", Some("RightMiddle1")),
            ("mHandPinky3Right", Some("RightPinky3")),
            ("mixamorig:RightHandThumb2", Some("RightThumb2")),
            ("mFaceEar2Left", Some("LeftEar2")),
            ("DEF-spine.003", Some("Spine3")),
            // two numbers, or a number on a numbered part: unmapped
            ("Finger0_1", None),
            ("UpperBack2", None),
        ]);
    }

    #[test]
    fn names_end_joints() {
        check(&[
            ("mixamorig:HeadTop_End", Some("HeadEnd")),
            ("Bip01_HeadNub", Some("HeadEnd")),
            ("LeftHand_End", Some("LeftHandEnd")),
            ("Bip01_L_Finger0Nub", Some("LeftFingerEnd")),
            ("Bip01_R_Toe0Nub", Some("RightToeEnd")),
            ("End", None),
        ]);
    }

    #[test]
    fn leaves_helpers_unmapped() {
        check(&[
            ("Bip01_Footsteps", None),
            ("Dog_LeftArmor001", None),
            ("Dog_LeftTail001", None), // a tail takes no side
            ("cyl_1", None),
            ("mFaceJawShaper", None),
            ("mFaceEyeAltLeft", None),
            ("child1", None),
            ("", None),
            ("::", None),
        ]);
        assert_eq!(canon("Bip01").as_deref(), Some("Root"));
        assert_eq!(canon("base").as_deref(), Some("Root"));
    }

    /// The tricky names of the development corpus (`count folder name` list), one per rig.
    const CORPUS: &[(&str, Option<&str>)] = &[
        // Bandai Namco
        ("joint_Root", Some("Root")),
        ("UpperLeg_R", Some("RightThigh")),
        ("LowerLeg_L", Some("LeftShin")),
        ("Toes_R", Some("RightToe")),
        ("LowerArm_R", Some("RightForearm")),
        // CMU, Daz style
        ("rButtock", Some("RightHipJoint")),
        ("rThigh", Some("RightThigh")),
        ("lShin", Some("LeftShin")),
        ("rCollar", Some("RightShoulder")),
        ("rShldr", Some("RightUpperArm")),
        ("lForeArm", Some("LeftForearm")),
        ("rPinky2", Some("RightPinky2")),
        ("lRing1", Some("LeftRing1")),
        ("rightEye", Some("RightEye")),
        // CMU, ASF and MotionBuilder style
        ("LHipJoint", Some("LeftHipJoint")),
        ("LowerBack", Some("Spine")),
        ("RightFingerBase", Some("RightFingerBase")),
        ("RFingers", Some("RightFingers")),
        ("RThumb", Some("RightThumb")),
        ("rhipjoint", Some("RightHipJoint")),
        ("lowerneck", Some("Neck")),
        ("rhand", Some("RightHand")),
        ("base", Some("Root")),
        ("child2", None),
        // OpenCollar (Second Life)
        ("mSpine4", Some("Spine4")),
        ("mHandThumb1Left", Some("LeftThumb1")),
        ("mFaceEyeLidLowerRight", Some("RightLowerEyelid")),
        ("mFaceEyebrowOuterLeft", Some("LeftOuterEyebrow")),
        ("mFaceEyecornerInnerRight", Some("RightInnerEyeCorner")),
        ("mFaceForeheadCenter", Some("Forehead")),
        ("mFaceNoseLeft", Some("LeftNose")),
        ("mFaceTongueTip", Some("TongueTip")),
        ("mFaceTeethLower", Some("LowerTeeth")),
        ("cyl_1", None),
        // fixtures
        ("Chest2", Some("Chest2")),
        ("LeftCollar", Some("LeftShoulder")),
        ("RightLowLeg", Some("RightShin")),
        ("mixamorig:LeftEye", Some("LeftEye")),
        ("RightHandRing", Some("RightRing")),
        ("RightHand_End", Some("RightHandEnd")),
        ("Base", Some("Root")),
        // MANN dog (front legs keep the arm words)
        ("LeftArm", Some("LeftUpperArm")),
        ("RightForeArm", Some("RightForearm")),
        ("LeftUpLeg", Some("LeftThigh")),
        ("Tail1", Some("Tail1")),
        // Tencent Labrador (3ds Max biped)
        ("Bip01", Some("Root")),
        ("Bip01_Footsteps", None),
        ("b_Hips", Some("Hips")),
        ("b__Neck2", Some("Neck2")),
        ("b_LeftClav", Some("LeftShoulder")),
        ("b_RightFinger", Some("RightFinger")),
        ("b_LeftAnkle", Some("LeftFoot")),
        ("b_RightLegUpper", Some("RightThigh")),
        ("b_RightLeg1", Some("RightShin1")),
        ("b_Tail009", Some("Tail9")),
        ("Dog_RightArmor002", None),
        ("Dog_LeftTail009", None),
    ];

    #[test]
    fn maps_the_tricky_corpus_names() {
        check(CORPUS);
    }

    #[test]
    fn splits_words() {
        assert_eq!(split_words("LHipJoint"), ["L", "Hip", "Joint"]);
        assert_eq!(split_words("lThigh"), ["l", "Thigh"]);
        assert_eq!(split_words("HeadTop_End"), ["Head", "Top", "End"]);
        assert_eq!(split_words("Finger0Nub"), ["Finger", "0", "Nub"]);
        assert_eq!(split_words("upper_arm.L"), ["upper", "arm", "L"]);
        assert_eq!(split_words("HEADTop"), ["HEAD", "Top"]);
        assert_eq!(split_words("Bip01 L"), ["Bip", "01", "L"]);
    }

    #[test]
    fn makes_names_unique_along_a_chain() {
        // CMU MotionBuilder: LowerBack > Spine > Spine1 > Neck > Neck1
        let raw = names(&["Hips", "LowerBack", "Spine", "Spine1", "Neck", "Neck1"]);
        let parents = [None, Some(0), Some(1), Some(2), Some(3), Some(4)];
        let out = standardize(&raw, &parents);
        assert_eq!(
            out.canonical,
            ["Hips", "Spine", "Spine1", "Spine2", "Neck", "Neck1"]
        );
        assert!(out.unmapped.is_empty());
        // Second Life: hip > mSpine1 > mSpine2 > abdomen > mSpine3 > mSpine4 > chest
        let raw = names(&[
            "hip", "mSpine1", "mSpine2", "abdomen", "mSpine3", "mSpine4", "chest",
        ]);
        let parents = [None, Some(0), Some(1), Some(2), Some(3), Some(4), Some(5)];
        let out = standardize(&raw, &parents);
        let want = [
            "Hips", "Spine1", "Spine2", "Spine", "Spine3", "Spine4", "Chest",
        ];
        assert_eq!(out.canonical, want);
    }

    #[test]
    fn keeps_stripped_raw_names_of_unmapped_joints() {
        let raw = names(&[
            "Bip01",
            "Bip01_Footsteps",
            "b_Hips",
            "Dog_LeftArmor001",
            "cyl_1",
            "cyl_1",
        ]);
        let parents = [None, Some(0), Some(0), Some(2), Some(2), Some(2)];
        let out = standardize(&raw, &parents);
        let want = [
            "Root",
            "Footsteps",
            "Hips",
            "LeftArmor001",
            "cyl_1",
            "cyl_2",
        ];
        assert_eq!(out.canonical, want);
        assert_eq!(out.unmapped, [1, 3, 4, 5]);
    }

    #[test]
    fn fixes_a_shoulder_above_an_elbow() {
        // CMU Boxing_Toes: LeftCollar > LeftShoulder > LeftElbow > LeftWrist
        let raw = names(&[
            "Hips",
            "LeftCollar",
            "LeftShoulder",
            "LeftElbow",
            "LeftWrist",
        ]);
        let parents = [None, Some(0), Some(1), Some(2), Some(3)];
        let out = standardize(&raw, &parents);
        let want = [
            "Hips",
            "LeftShoulder",
            "LeftUpperArm",
            "LeftForearm",
            "LeftHand",
        ];
        assert_eq!(out.canonical, want);
        // tmoco arm.bvh: Shoulder > Elbow > Wrist, no side
        let out = standardize(
            &names(&["Shoulder", "Elbow", "Wrist"]),
            &[None, Some(0), Some(1)],
        );
        assert_eq!(out.canonical, ["UpperArm", "Forearm", "Hand"]);
        // Mixamo: LeftShoulder > LeftArm keeps the shoulder
        let out = standardize(&names(&["LeftShoulder", "LeftArm"]), &[None, Some(0)]);
        assert_eq!(out.canonical, ["LeftShoulder", "LeftUpperArm"]);
    }

    #[test]
    fn fixes_a_hand_under_a_hand() {
        // CMU ASF: lradius > lwrist > lhand > lfingers, lthumb under lwrist
        let raw = names(&[
            "lradius",
            "lwrist",
            "lhand",
            "lfingers",
            "lthumb",
            "lhand_end",
        ]);
        let parents = [None, Some(0), Some(1), Some(2), Some(1), Some(2)];
        let out = standardize(&raw, &parents);
        let want = [
            "LeftForearm",
            "LeftHand",
            "LeftFingerBase",
            "LeftFingers",
            "LeftThumb",
            "LeftHandEnd",
        ];
        assert_eq!(out.canonical, want);
        // the other side's hand is no neighbour
        let out = standardize(&names(&["lHand", "rHand"]), &[None, Some(0)]);
        assert_eq!(out.canonical, ["LeftHand", "RightHand"]);
    }

    #[test]
    fn fixes_a_thigh_above_a_thigh() {
        let raw = names(&["Hips", "LeftHip", "LeftUpLeg", "LeftLeg"]);
        let out = standardize(&raw, &[None, Some(0), Some(1), Some(2)]);
        assert_eq!(
            out.canonical,
            ["Hips", "LeftHipJoint", "LeftThigh", "LeftShin"]
        );
    }

    #[test]
    fn survives_bad_parents() {
        let raw = names(&["Hips", "Hips", "LeftHand"]);
        let out = standardize(&raw, &[Some(7), Some(1)]);
        assert_eq!(out.canonical, ["Hips", "Hips1", "LeftHand"]);
        assert_eq!(standardize(&[], &[]), Standardized::default());
    }

    const MINIMAL: &str = r#"
        [strip]
        prefixes = []
        camel_prefixes = []
        random_suffix_marker = "__"
        suffixes = []
        [words]
        left = ["left"]
        right = ["right"]
        end = ["end"]
        [center]
        Hips = ["hips"]
        [sided]
        Hand = ["hand"]
    "#;

    fn error(extra: &str) -> String {
        NameRules::from_toml(&format!("{MINIMAL}{extra}"))
            .unwrap_err()
            .to_string()
    }

    #[test]
    fn reads_a_minimal_rules_file() {
        let r = NameRules::from_toml(MINIMAL).unwrap();
        assert_eq!(r.canonical("left_hand").as_deref(), Some("LeftHand"));
        assert_eq!(r.canonical("LeftUpLeg"), None);
    }

    #[test]
    fn rules_errors_name_the_key() {
        let e = NameRules::from_toml(&MINIMAL.replace("[center]", "[centre]")).unwrap_err();
        assert!(e.to_string().contains("centre"), "{e}");
        let e = error("[exact]\nhips = [\"x\"]\n");
        assert!(e.contains("`exact.hips`"), "{e}");
        let e = NameRules::from_toml(&MINIMAL.replace("[\"hand\"]", "[\"hips\", \"Hip S\"]"));
        let e = e.unwrap_err().to_string();
        assert!(e.contains("`sided.Hand`") && e.contains("Hip S"), "{e}");
        let e = NameRules::from_toml(&MINIMAL.replace("[\"hand\"]", "[\"hand2\"]"));
        assert!(e.unwrap_err().to_string().contains("`sided.Hand`"));
        let e = error("[[neighbour]]\npart = \"Hand\"\nbecomes = \"Hips\"\n");
        assert!(e.contains("`neighbour[0]`"), "{e}");
        let e = error("[[neighbour]]\npart = \"Hand\"\nparent = \"Foot\"\nbecomes = \"Hips\"\n");
        assert!(
            e.contains("`neighbour[0].parent`") && e.contains("Foot"),
            "{e}"
        );
        let e = NameRules::from_toml(&MINIMAL.replace("left = [\"left\"]", "left = [\"\"]"));
        assert!(e.unwrap_err().to_string().contains("`words.left`"));
        let e = NameRules::from_toml(&MINIMAL.replace("[\"right\"]", "[\"right\", \"left\"]"));
        assert!(e.unwrap_err().to_string().contains("`words.right`"));
    }
}
