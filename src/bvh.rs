//! BVH (Biovision Hierarchy) motion files: parser and writer.
//!
//! The parser is tolerant of layout: CRLF or LF line ends, tabs or spaces, any amount of
//! whitespace, a UTF-8 byte-order mark, case-insensitive keywords and channel names, names with
//! prefixes such as `mixamorig:`, any number of position/rotation channels per joint, and
//! `End Site` blocks. It never panics; malformed input gives a [`BvhError`] naming the line.
//!
//! # Frame count
//!
//! The `Frames:` header is authoritative:
//! - **More** non-blank data lines than the header says: the first `Frames` lines are kept and
//!   the rest are ignored without being parsed (as, e.g., the reference Python loader does);
//!   [`Bvh::parse_with_report`] tells how many were ignored.
//!   (`assimp-testmodels__Boxing_Toes.bvh` says 3069 frames and has 3070 lines: 3069 are kept.)
//! - **Fewer** data lines than the header says: an error ([`BvhError::TooFewFrames`]).
//!
//! Blank lines in the motion section are skipped. Every kept data line must hold exactly
//! `num_channels` finite numbers.

use crate::rotation::{euler_to_quat, Axis};
use glam::DQuat;
use std::fmt;
use std::path::Path;

/// One channel of a joint.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Channel {
    Xposition,
    Yposition,
    Zposition,
    Xrotation,
    Yrotation,
    Zrotation,
}

impl Channel {
    /// The BVH spelling, e.g. "Zrotation".
    pub fn name(self) -> &'static str {
        match self {
            Channel::Xposition => "Xposition",
            Channel::Yposition => "Yposition",
            Channel::Zposition => "Zposition",
            Channel::Xrotation => "Xrotation",
            Channel::Yrotation => "Yrotation",
            Channel::Zrotation => "Zrotation",
        }
    }

    /// Parse a channel name, case-insensitively.
    pub fn from_name(s: &str) -> Option<Channel> {
        let all = [
            Channel::Xposition,
            Channel::Yposition,
            Channel::Zposition,
            Channel::Xrotation,
            Channel::Yrotation,
            Channel::Zrotation,
        ];
        all.into_iter().find(|c| c.name().eq_ignore_ascii_case(s))
    }

    pub fn is_rotation(self) -> bool {
        matches!(
            self,
            Channel::Xrotation | Channel::Yrotation | Channel::Zrotation
        )
    }

    pub fn is_position(self) -> bool {
        !self.is_rotation()
    }

    pub fn axis(self) -> Axis {
        match self {
            Channel::Xposition | Channel::Xrotation => Axis::X,
            Channel::Yposition | Channel::Yrotation => Axis::Y,
            Channel::Zposition | Channel::Zrotation => Axis::Z,
        }
    }

    /// The rotation channel about `axis`.
    pub fn rotation(axis: Axis) -> Channel {
        match axis {
            Axis::X => Channel::Xrotation,
            Axis::Y => Channel::Yrotation,
            Axis::Z => Channel::Zrotation,
        }
    }

    /// The position channel along `axis`.
    pub fn position(axis: Axis) -> Channel {
        match axis {
            Axis::X => Channel::Xposition,
            Axis::Y => Channel::Yposition,
            Axis::Z => Channel::Zposition,
        }
    }
}

impl fmt::Display for Channel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// One joint of the hierarchy. Joints are stored in file (depth-first) order; the root is index 0.
#[derive(Clone, Debug, PartialEq)]
pub struct Joint {
    pub name: String,
    pub parent: Option<usize>,
    pub offset: [f64; 3],
    pub channels: Vec<Channel>,
    /// Column of this joint's first channel within a frame.
    pub channel_start: usize,
    /// Offset of the `End Site` block, if the joint has one.
    pub end_site: Option<[f64; 3]>,
}

impl Joint {
    /// The name without any namespace prefix: everything after the last ':'
    /// ("mixamorig:LeftArm" -> "LeftArm").
    pub fn base_name(&self) -> &str {
        base_name(&self.name)
    }

    /// Column (within a frame) of channel `ch`, if the joint has it.
    pub fn channel_index(&self, ch: Channel) -> Option<usize> {
        self.channels
            .iter()
            .position(|&c| c == ch)
            .map(|i| self.channel_start + i)
    }

    /// The joint's rotation order: the axes of its rotation channels in channel order, when it
    /// has exactly three rotation channels about distinct axes.
    pub fn rotation_order(&self) -> Option<[Axis; 3]> {
        let rots: Vec<Axis> = self
            .channels
            .iter()
            .filter(|c| c.is_rotation())
            .map(|c| c.axis())
            .collect();
        if rots.len() != 3 {
            return None;
        }
        let order = [rots[0], rots[1], rots[2]];
        if crate::rotation::is_valid_order(order) {
            Some(order)
        } else {
            None
        }
    }

    /// Columns (within a frame) of the rotation channels, in channel order (matching
    /// [`Joint::rotation_order`]).
    pub fn rotation_columns(&self) -> Option<[usize; 3]> {
        self.rotation_order()?;
        let cols: Vec<usize> = self
            .channels
            .iter()
            .enumerate()
            .filter(|(_, c)| c.is_rotation())
            .map(|(i, _)| self.channel_start + i)
            .collect();
        Some([cols[0], cols[1], cols[2]])
    }

    /// Columns of the position channels (in channel order).
    pub fn position_columns(&self) -> Vec<usize> {
        self.channels
            .iter()
            .enumerate()
            .filter(|(_, c)| c.is_position())
            .map(|(i, _)| self.channel_start + i)
            .collect()
    }
}

/// The name without a namespace prefix (everything after the last ':').
pub fn base_name(name: &str) -> &str {
    match name.rfind(':') {
        Some(i) => &name[i + 1..],
        None => name,
    }
}

/// A parsed BVH file.
#[derive(Clone, Debug, PartialEq)]
pub struct Bvh {
    pub joints: Vec<Joint>,
    /// Seconds per frame (0 when unknown, e.g. from [`Bvh::parse_hierarchy`] without MOTION).
    pub frame_time: f64,
    pub num_channels: usize,
    /// frames x num_channels, row-major.
    pub motion: Vec<f64>,
}

/// Details of a successful parse that are not part of the data.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct ParseReport {
    /// Non-blank lines after the header's frame count that were ignored.
    pub ignored_data_lines: usize,
    /// The frame count stated in the header.
    pub header_frames: usize,
}

/// A BVH parse error; `line` is 1-based.
#[derive(Clone, Debug, PartialEq)]
pub enum BvhError {
    /// The text ended where `expected` was needed.
    UnexpectedEof { expected: String },
    /// A token other than the one expected.
    Unexpected {
        line: usize,
        found: String,
        expected: String,
    },
    /// A number that does not parse (or is not finite).
    BadNumber { line: usize, token: String },
    /// An unknown channel name.
    BadChannel { line: usize, token: String },
    /// The `CHANNELS` count disagrees with the names listed, or a channel repeats.
    ChannelCount { line: usize, message: String },
    /// A structural problem in the hierarchy (duplicate OFFSET, missing OFFSET, several roots...).
    Structure { line: usize, message: String },
    /// A data line with the wrong number of values.
    FrameWidth {
        line: usize,
        expected: usize,
        found: usize,
    },
    /// Fewer data lines than the `Frames:` header says.
    TooFewFrames { expected: usize, found: usize },
    /// Frame time not positive.
    BadFrameTime { line: usize, value: f64 },
}

impl fmt::Display for BvhError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            BvhError::UnexpectedEof { expected } => {
                write!(f, "unexpected end of file, expected {expected}")
            }
            BvhError::Unexpected {
                line,
                found,
                expected,
            } => {
                write!(f, "line {line}: expected {expected}, found '{found}'")
            }
            BvhError::BadNumber { line, token } => {
                write!(f, "line {line}: invalid number '{token}'")
            }
            BvhError::BadChannel { line, token } => {
                write!(f, "line {line}: unknown channel '{token}'")
            }
            BvhError::ChannelCount { line, message } => write!(f, "line {line}: {message}"),
            BvhError::Structure { line, message } => write!(f, "line {line}: {message}"),
            BvhError::FrameWidth {
                line,
                expected,
                found,
            } => write!(
                f,
                "line {line}: frame has {found} values, expected {expected} (one per channel)"
            ),
            BvhError::TooFewFrames { expected, found } => write!(
                f,
                "header says {expected} frames but only {found} data lines follow"
            ),
            BvhError::BadFrameTime { line, value } => {
                write!(f, "line {line}: frame time must be positive, got {value}")
            }
        }
    }
}

impl std::error::Error for BvhError {}

/// Lexer over whitespace-separated tokens, remembering line numbers.
struct Lexer<'a> {
    lines: Vec<&'a str>,
    /// Index of the current line.
    line: usize,
    /// Tokens of the current line not yet consumed.
    toks: std::vec::IntoIter<&'a str>,
}

impl<'a> Lexer<'a> {
    fn new(text: &'a str) -> Self {
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        let lines: Vec<&str> = text.split('\n').collect();
        let first: Vec<&str> = lines
            .first()
            .map(|l| l.split_whitespace().collect())
            .unwrap_or_default();
        Lexer {
            lines,
            line: 0,
            toks: first.into_iter(),
        }
    }

    /// Next token and its 1-based line.
    fn next(&mut self) -> Option<(usize, &'a str)> {
        loop {
            if let Some(t) = self.toks.next() {
                return Some((self.line + 1, t));
            }
            self.line += 1;
            let l = self.lines.get(self.line)?;
            let v: Vec<&str> = l.split_whitespace().collect();
            self.toks = v.into_iter();
        }
    }

    fn expect_any(&mut self, what: &str) -> Result<(usize, &'a str), BvhError> {
        self.next().ok_or_else(|| BvhError::UnexpectedEof {
            expected: what.to_string(),
        })
    }

    fn expect_kw(&mut self, kw: &str) -> Result<usize, BvhError> {
        let (line, t) = self.expect_any(&format!("'{kw}'"))?;
        if t.eq_ignore_ascii_case(kw) {
            Ok(line)
        } else {
            Err(BvhError::Unexpected {
                line,
                found: t.to_string(),
                expected: format!("'{kw}'"),
            })
        }
    }

    fn number(&mut self, what: &str) -> Result<(usize, f64), BvhError> {
        let (line, t) = self.expect_any(what)?;
        Ok((line, parse_f64(t, line)?))
    }

    fn count(&mut self, what: &str) -> Result<(usize, usize), BvhError> {
        let (line, t) = self.expect_any(what)?;
        let n = t.parse::<usize>().map_err(|_| BvhError::BadNumber {
            line,
            token: t.to_string(),
        })?;
        Ok((line, n))
    }

    /// Tokens left on the current line (consumes them).
    fn rest_of_line(&mut self) -> Vec<&'a str> {
        self.toks.by_ref().collect()
    }
}

fn parse_f64(t: &str, line: usize) -> Result<f64, BvhError> {
    match t.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        _ => Err(BvhError::BadNumber {
            line,
            token: t.to_string(),
        }),
    }
}

enum Open {
    Joint(usize),
    EndSite {
        offset: Option<[f64; 3]>,
        owner: usize,
    },
}

/// Parse the HIERARCHY section (everything up to, not including, MOTION). Returns the joints and
/// the channel count; the lexer is left after the root's closing brace.
fn parse_hierarchy_section(lx: &mut Lexer) -> Result<(Vec<Joint>, usize), BvhError> {
    lx.expect_kw("HIERARCHY")?;
    let line = lx.expect_kw("ROOT")?;
    let (_, name) = lx.expect_any("root name")?;
    lx.expect_kw("{")?;
    let mut joints = vec![Joint {
        name: name.to_string(),
        parent: None,
        offset: [0.0; 3],
        channels: Vec::new(),
        channel_start: 0,
        end_site: None,
    }];
    let mut has_offset = vec![false];
    let mut has_channels = vec![false];
    let mut opened_at = vec![line];
    let mut num_channels = 0usize;
    let mut stack = vec![Open::Joint(0)];

    while let Some(top) = stack.last_mut() {
        let (line, tok) = lx.expect_any("'}' closing a block")?;
        match top {
            Open::EndSite { offset, owner } => {
                if tok.eq_ignore_ascii_case("OFFSET") {
                    if offset.is_some() {
                        return Err(BvhError::Structure {
                            line,
                            message: "End Site has two OFFSETs".into(),
                        });
                    }
                    let (_, x) = lx.number("OFFSET x")?;
                    let (_, y) = lx.number("OFFSET y")?;
                    let (_, z) = lx.number("OFFSET z")?;
                    *offset = Some([x, y, z]);
                } else if tok == "}" {
                    let owner = *owner;
                    let off = offset.unwrap_or([0.0; 3]);
                    let Some(j) = joints.get_mut(owner) else {
                        return Err(BvhError::Structure {
                            line,
                            message: "End Site without joint".into(),
                        });
                    };
                    if j.end_site.is_some() {
                        return Err(BvhError::Structure {
                            line,
                            message: format!("joint '{}' has more than one End Site", j.name),
                        });
                    }
                    j.end_site = Some(off);
                    stack.pop();
                } else {
                    return Err(BvhError::Unexpected {
                        line,
                        found: tok.to_string(),
                        expected: "'OFFSET' or '}' in End Site".into(),
                    });
                }
            }
            Open::Joint(ji) => {
                let ji = *ji;
                if tok.eq_ignore_ascii_case("OFFSET") {
                    if has_offset[ji] {
                        return Err(BvhError::Structure {
                            line,
                            message: format!("joint '{}' has two OFFSETs", joints[ji].name),
                        });
                    }
                    let (_, x) = lx.number("OFFSET x")?;
                    let (_, y) = lx.number("OFFSET y")?;
                    let (_, z) = lx.number("OFFSET z")?;
                    joints[ji].offset = [x, y, z];
                    has_offset[ji] = true;
                } else if tok.eq_ignore_ascii_case("CHANNELS") {
                    if has_channels[ji] {
                        return Err(BvhError::Structure {
                            line,
                            message: format!("joint '{}' has two CHANNELS lines", joints[ji].name),
                        });
                    }
                    if joints.len() > ji + 1 {
                        return Err(BvhError::Structure {
                            line,
                            message: format!(
                                "CHANNELS of joint '{}' after its child joints",
                                joints[ji].name
                            ),
                        });
                    }
                    let (cline, n) = lx.count("channel count")?;
                    let mut chans = Vec::new();
                    for _ in 0..n.min(64) {
                        let (l, t) = lx.expect_any("channel name")?;
                        let c = Channel::from_name(t).ok_or_else(|| BvhError::BadChannel {
                            line: l,
                            token: t.to_string(),
                        })?;
                        if chans.contains(&c) {
                            return Err(BvhError::ChannelCount {
                                line: l,
                                message: format!(
                                    "channel {c} repeated in joint '{}'",
                                    joints[ji].name
                                ),
                            });
                        }
                        chans.push(c);
                    }
                    if n > 6 {
                        return Err(BvhError::ChannelCount {
                            line: cline,
                            message: format!("CHANNELS {n}: at most 6 distinct channels exist"),
                        });
                    }
                    joints[ji].channel_start = num_channels;
                    num_channels += chans.len();
                    joints[ji].channels = chans;
                    has_channels[ji] = true;
                } else if tok.eq_ignore_ascii_case("JOINT") {
                    let (_, name) = lx.expect_any("joint name")?;
                    lx.expect_kw("{")?;
                    if !has_offset[ji] {
                        return Err(BvhError::Structure {
                            line,
                            message: format!(
                                "joint '{}' has no OFFSET before its children",
                                joints[ji].name
                            ),
                        });
                    }
                    joints.push(Joint {
                        name: name.to_string(),
                        parent: Some(ji),
                        offset: [0.0; 3],
                        channels: Vec::new(),
                        channel_start: num_channels,
                        end_site: None,
                    });
                    has_offset.push(false);
                    has_channels.push(false);
                    opened_at.push(line);
                    stack.push(Open::Joint(joints.len() - 1));
                } else if tok.eq_ignore_ascii_case("End") {
                    lx.expect_kw("Site")?;
                    lx.expect_kw("{")?;
                    stack.push(Open::EndSite {
                        offset: None,
                        owner: ji,
                    });
                } else if tok == "}" {
                    if !has_offset[ji] {
                        return Err(BvhError::Structure {
                            line: opened_at[ji],
                            message: format!("joint '{}' has no OFFSET", joints[ji].name),
                        });
                    }
                    stack.pop();
                } else {
                    return Err(BvhError::Unexpected {
                        line,
                        found: tok.to_string(),
                        expected: "'OFFSET', 'CHANNELS', 'JOINT', 'End Site' or '}'".into(),
                    });
                }
            }
        }
    }
    Ok((joints, num_channels))
}

impl Bvh {
    /// Parse a whole BVH file (HIERARCHY and MOTION). See the module docs for the frame-count rule.
    pub fn parse(text: &str) -> Result<Bvh, BvhError> {
        Self::parse_with_report(text).map(|(b, _)| b)
    }

    /// As [`Bvh::parse`], also telling how many extra data lines were ignored.
    pub fn parse_with_report(text: &str) -> Result<(Bvh, ParseReport), BvhError> {
        let mut lx = Lexer::new(text);
        let (joints, num_channels) = parse_hierarchy_section(&mut lx)?;
        match lx.next() {
            Some((_, t)) if t.eq_ignore_ascii_case("ROOT") => {
                return Err(BvhError::Structure {
                    line: lx.line + 1,
                    message: "more than one ROOT is not supported".into(),
                })
            }
            Some((_, t)) if t.eq_ignore_ascii_case("MOTION") => {}
            Some((line, t)) => {
                return Err(BvhError::Unexpected {
                    line,
                    found: t.to_string(),
                    expected: "'MOTION'".into(),
                })
            }
            None => {
                return Err(BvhError::UnexpectedEof {
                    expected: "'MOTION'".into(),
                })
            }
        }
        let (frames, _) = parse_motion_header(&mut lx)?;
        let (frame_time, ft_line) = parse_frame_time(&mut lx)?;
        let extra = lx.rest_of_line();
        if let Some(t) = extra.first() {
            return Err(BvhError::Unexpected {
                line: ft_line,
                found: t.to_string(),
                expected: "end of line after the frame time".into(),
            });
        }
        // Data lines follow the Frame Time line.
        let first_data = lx.line + 1;
        let remaining = lx.lines.len().saturating_sub(first_data);
        // Reserve no more than the text can hold: each value takes at least two characters
        // (a digit and a separator), whatever the header and the line count claim.
        let text_left: usize = lx.lines[first_data.min(lx.lines.len())..]
            .iter()
            .map(|l| l.len() + 1)
            .sum();
        let cap = frames
            .min(remaining)
            .saturating_mul(num_channels)
            .min(text_left / 2);
        let mut motion = Vec::with_capacity(cap);
        let mut found = 0usize;
        let mut ignored = 0usize;
        for (li, l) in lx.lines.iter().enumerate().skip(first_data) {
            let mut toks = l.split_whitespace().peekable();
            if toks.peek().is_none() {
                continue;
            }
            if found >= frames {
                ignored += 1;
                continue;
            }
            let start = motion.len();
            for t in toks {
                motion.push(parse_f64(t, li + 1)?);
            }
            let n = motion.len() - start;
            if n != num_channels {
                return Err(BvhError::FrameWidth {
                    line: li + 1,
                    expected: num_channels,
                    found: n,
                });
            }
            found += 1;
        }
        if found < frames && num_channels > 0 {
            return Err(BvhError::TooFewFrames {
                expected: frames,
                found,
            });
        }
        let bvh = Bvh {
            joints,
            frame_time,
            num_channels,
            motion,
        };
        Ok((
            bvh,
            ParseReport {
                ignored_data_lines: ignored,
                header_frames: frames,
            },
        ))
    }

    /// Parse a HIERARCHY section only (as written by [`Bvh::hierarchy_text`]); the result has
    /// zero frames. If a MOTION header follows, its frame time is kept (and the data ignored);
    /// otherwise `frame_time` is 0.
    pub fn parse_hierarchy(text: &str) -> Result<Bvh, BvhError> {
        let mut lx = Lexer::new(text);
        let (joints, num_channels) = parse_hierarchy_section(&mut lx)?;
        let mut frame_time = 0.0;
        match lx.next() {
            None => {}
            Some((_, t)) if t.eq_ignore_ascii_case("MOTION") => {
                parse_motion_header(&mut lx)?;
                frame_time = parse_frame_time(&mut lx)?.0;
            }
            Some((line, t)) => {
                return Err(BvhError::Unexpected {
                    line,
                    found: t.to_string(),
                    expected: "end of file or 'MOTION'".into(),
                })
            }
        }
        Ok(Bvh {
            joints,
            frame_time,
            num_channels,
            motion: Vec::new(),
        })
    }

    /// Read and parse a file; the error names the file.
    pub fn from_file(path: impl AsRef<Path>) -> anyhow::Result<Bvh> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|e| {
            if e.kind() == std::io::ErrorKind::InvalidData {
                anyhow::anyhow!("{}: not a BVH file (not UTF-8 text)", path.display())
            } else {
                anyhow::anyhow!("reading BVH file {}: {e}", path.display())
            }
        })?;
        Bvh::parse(&text).map_err(|e| anyhow::anyhow!("parsing BVH file {}: {e}", path.display()))
    }

    /// Write to a file (atomically: a reader never sees half of it).
    pub fn write_file(&self, path: impl AsRef<Path>) -> anyhow::Result<()> {
        let path = path.as_ref();
        crate::fsutil::write_atomic(path, self.to_bvh_string().as_bytes())
    }

    /// Number of frames (0 when there are no channels).
    pub fn frames(&self) -> usize {
        self.motion
            .len()
            .checked_div(self.num_channels)
            .unwrap_or(0)
    }

    /// Frame `i` (all channels). Returns an empty slice when `i` is out of range.
    pub fn frame(&self, i: usize) -> &[f64] {
        let nc = self.num_channels;
        let s = i.saturating_mul(nc);
        self.motion.get(s..s.saturating_add(nc)).unwrap_or(&[])
    }

    /// Mutable frame `i`; empty when out of range.
    pub fn frame_mut(&mut self, i: usize) -> &mut [f64] {
        let nc = self.num_channels;
        let s = i.saturating_mul(nc);
        self.motion
            .get_mut(s..s.saturating_add(nc))
            .unwrap_or(&mut [])
    }

    /// Frames per second (0 when the frame time is not positive).
    pub fn fps(&self) -> f64 {
        if self.frame_time > 0.0 {
            1.0 / self.frame_time
        } else {
            0.0
        }
    }

    /// Index of the joint called `name`: an exact match first, otherwise the first joint whose
    /// name without namespace prefix (see [`base_name`]) equals `name`.
    pub fn joint_index(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.name == name).or_else(|| {
            self.joints
                .iter()
                .position(|j| j.base_name() == base_name(name))
        })
    }

    /// Rotation order of joint `joint` (see [`Joint::rotation_order`]).
    pub fn rotation_order(&self, joint: usize) -> Option<[Axis; 3]> {
        self.joints.get(joint)?.rotation_order()
    }

    /// Euler angles (degrees, channel order) of `joint` at `frame`.
    pub fn joint_euler(&self, frame: usize, joint: usize) -> Option<[f64; 3]> {
        let cols = self.joints.get(joint)?.rotation_columns()?;
        let f = self.frame(frame);
        Some([*f.get(cols[0])?, *f.get(cols[1])?, *f.get(cols[2])?])
    }

    /// Local rotation of `joint` at `frame`.
    pub fn joint_rotation(&self, frame: usize, joint: usize) -> Option<DQuat> {
        let order = self.rotation_order(joint)?;
        Some(euler_to_quat(self.joint_euler(frame, joint)?, order))
    }

    /// Children of each joint, in joint order.
    pub fn children(&self) -> Vec<Vec<usize>> {
        let mut ch = vec![Vec::new(); self.joints.len()];
        for (i, j) in self.joints.iter().enumerate() {
            if let Some(p) = j.parent {
                if p < ch.len() && p != i {
                    ch[p].push(i);
                }
            }
        }
        ch
    }

    /// Check internal consistency (channel columns within range and not overlapping, parents
    /// before children, motion length a multiple of the channel count).
    pub fn validate(&self) -> Result<(), BvhError> {
        let err = |m: String| {
            Err(BvhError::Structure {
                line: 0,
                message: m,
            })
        };
        if self.joints.is_empty() {
            return err("no joints".into());
        }
        let mut used = vec![false; self.num_channels];
        for (i, j) in self.joints.iter().enumerate() {
            match j.parent {
                None if i != 0 => {
                    return err(format!(
                        "joint '{}' has no parent but is not the root",
                        j.name
                    ))
                }
                Some(p) if p >= i => {
                    return err(format!("joint '{}' has parent {p} not before it", j.name))
                }
                _ => {}
            }
            for k in 0..j.channels.len() {
                match used.get_mut(j.channel_start + k) {
                    Some(u) if !*u => *u = true,
                    _ => {
                        return err(format!(
                            "joint '{}' channel columns out of range or shared",
                            j.name
                        ))
                    }
                }
            }
        }
        if used.iter().any(|u| !u) {
            return err("channel columns not all used".into());
        }
        if self.num_channels > 0 && !self.motion.len().is_multiple_of(self.num_channels) {
            return err("motion length is not a multiple of the channel count".into());
        }
        Ok(())
    }

    /// Joint indices in depth-first order (children in index order), starting at the roots.
    fn traversal(&self) -> Vec<(usize, usize)> {
        let ch = self.children();
        let mut out = Vec::with_capacity(self.joints.len());
        let mut stack: Vec<(usize, usize)> = self
            .joints
            .iter()
            .enumerate()
            .filter(|(i, j)| {
                j.parent.is_none() || j.parent.is_some_and(|p| p >= self.joints.len() || p == *i)
            })
            .map(|(i, _)| (i, 0))
            .rev()
            .collect();
        let mut seen = vec![false; self.joints.len()];
        while let Some((j, d)) = stack.pop() {
            if seen[j] {
                continue;
            }
            seen[j] = true;
            out.push((j, d));
            for &c in ch[j].iter().rev() {
                stack.push((c, d + 1));
            }
        }
        out
    }

    fn write_hierarchy(&self, s: &mut String) {
        use std::fmt::Write;
        let order = self.traversal();
        s.push_str("HIERARCHY\n");
        let indent = |s: &mut String, d: usize| {
            for _ in 0..d {
                s.push('\t');
            }
        };
        // Close blocks as depth decreases.
        let mut open: Vec<usize> = Vec::new(); // joint indices with open braces
        let close = |s: &mut String, open: &mut Vec<usize>, to_depth: usize, joints: &[Joint]| {
            while open.len() > to_depth {
                let Some(j) = open.pop() else { break };
                let d = open.len();
                if let Some(e) = joints[j].end_site {
                    indent(s, d + 1);
                    s.push_str("End Site\n");
                    indent(s, d + 1);
                    s.push_str("{\n");
                    indent(s, d + 2);
                    let _ = writeln!(s, "OFFSET {} {} {}", e[0], e[1], e[2]);
                    indent(s, d + 1);
                    s.push_str("}\n");
                }
                indent(s, d);
                s.push_str("}\n");
            }
        };
        for (j, d) in order {
            close(s, &mut open, d, &self.joints);
            let jt = &self.joints[j];
            indent(s, d);
            let _ = writeln!(s, "{} {}", if d == 0 { "ROOT" } else { "JOINT" }, jt.name);
            indent(s, d);
            s.push_str("{\n");
            indent(s, d + 1);
            let _ = writeln!(
                s,
                "OFFSET {} {} {}",
                jt.offset[0], jt.offset[1], jt.offset[2]
            );
            if !jt.channels.is_empty() || d == 0 {
                indent(s, d + 1);
                let _ = write!(s, "CHANNELS {}", jt.channels.len());
                for c in &jt.channels {
                    let _ = write!(s, " {c}");
                }
                s.push('\n');
            }
            open.push(j);
        }
        close(s, &mut open, 0, &self.joints);
    }

    /// The HIERARCHY section alone (no MOTION); [`Bvh::parse_hierarchy`] reads it back.
    pub fn hierarchy_text(&self) -> String {
        let mut s = String::new();
        self.write_hierarchy(&mut s);
        s
    }

    /// The whole file. Numbers are written with Rust's shortest round-trip formatting, so
    /// parse -> write -> parse reproduces every value exactly. Channel columns are written in
    /// hierarchy order, read from each joint's `channel_start`.
    pub fn to_bvh_string(&self) -> String {
        use std::fmt::Write;
        let mut s = String::with_capacity(self.motion.len() * 10 + 4096);
        self.write_hierarchy(&mut s);
        let frames = self.frames();
        let _ = writeln!(
            s,
            "MOTION\nFrames: {frames}\nFrame Time: {}",
            self.frame_time
        );
        let cols = self.file_columns();
        for f in 0..frames {
            for (i, v) in self.file_row(f, &cols).enumerate() {
                if i > 0 {
                    s.push(' ');
                }
                let _ = write!(s, "{v}");
            }
            s.push('\n');
        }
        s
    }

    /// The channel columns in the order a file lists them (hierarchy order).
    pub fn file_columns(&self) -> Vec<usize> {
        self.traversal()
            .iter()
            .flat_map(|&(j, _)| {
                let jt = &self.joints[j];
                (0..jt.channels.len()).map(move |k| jt.channel_start + k)
            })
            .collect()
    }

    /// Frame `f`'s values in file order (`cols` from [`Bvh::file_columns`]), as a MOTION line
    /// lists them.
    pub fn file_row<'s>(&'s self, f: usize, cols: &'s [usize]) -> impl Iterator<Item = f64> + 's {
        let row = self.frame(f);
        cols.iter()
            .map(move |&c| row.get(c).copied().unwrap_or(0.0))
    }
}

fn parse_motion_header(lx: &mut Lexer) -> Result<(usize, usize), BvhError> {
    // "Frames:" N, also "Frames" ":" N and "Frames:N".
    let (line, t) = lx.expect_any("'Frames:'")?;
    let lower = t.to_ascii_lowercase();
    if !lower.starts_with("frames") {
        return Err(BvhError::Unexpected {
            line,
            found: t.to_string(),
            expected: "'Frames:'".into(),
        });
    }
    let rest = &t["frames".len()..];
    let rest = rest.strip_prefix(':').unwrap_or(rest);
    let num_tok = if !rest.is_empty() {
        rest
    } else {
        let (l, mut n) = lx.expect_any("frame count")?;
        if n == ":" {
            n = lx.expect_any("frame count")?.1;
        }
        let _ = l;
        n
    };
    let n = num_tok.parse::<usize>().map_err(|_| BvhError::BadNumber {
        line: lx.line + 1,
        token: num_tok.to_string(),
    })?;
    Ok((n, line))
}

fn parse_frame_time(lx: &mut Lexer) -> Result<(f64, usize), BvhError> {
    let line = lx.expect_kw("Frame")?;
    let (l2, t) = lx.expect_any("'Time:'")?;
    let lower = t.to_ascii_lowercase();
    if !lower.starts_with("time") {
        return Err(BvhError::Unexpected {
            line: l2,
            found: t.to_string(),
            expected: "'Time:'".into(),
        });
    }
    let rest = &t["time".len()..];
    let rest = rest.strip_prefix(':').unwrap_or(rest);
    let (vl, vt) = if !rest.is_empty() {
        (l2, rest)
    } else {
        let (l, mut v) = lx.expect_any("frame time")?;
        if v == ":" {
            v = lx.expect_any("frame time")?.1;
        }
        (l, v)
    };
    let _ = line;
    let ft = parse_f64(vt, vl)?;
    if ft <= 0.0 {
        return Err(BvhError::BadFrameTime {
            line: vl,
            value: ft,
        });
    }
    Ok((ft, lx.line + 1))
}

#[cfg(test)]
mod tests {
    use super::*;

    const SIMPLE: &str = "HIERARCHY\r\nROOT Hips\r\n{\r\n\tOFFSET 0 0 0\r\n\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\r\n\tJOINT mixamorig:Spine\r\n\t{\r\n\t\tOFFSET 0 10 0\r\n\t\tCHANNELS 3 Zrotation Xrotation Yrotation\r\n\t\tEnd Site\r\n\t\t{\r\n\t\t\tOFFSET 0 5 0\r\n\t\t}\r\n\t}\r\n}\r\nMOTION\r\nFrames: 2\r\nFrame Time: 0.05\r\n1 2 3 4 5 6 7 8 9\r\n\r\n9 8 7 6 5 4 3 2 1\r\n";

    #[test]
    fn parses_simple() {
        let b = Bvh::parse(SIMPLE).expect("parse");
        assert_eq!(b.joints.len(), 2);
        assert_eq!(b.num_channels, 9);
        assert_eq!(b.frames(), 2);
        assert!((b.fps() - 20.0).abs() < 1e-9);
        assert_eq!(b.joint_index("Spine"), Some(1));
        assert_eq!(b.joints[1].end_site, Some([0.0, 5.0, 0.0]));
        assert_eq!(b.rotation_order(1), Some([Axis::Z, Axis::X, Axis::Y]));
        assert_eq!(b.frame(1)[0], 9.0);
        assert!(b.frame(2).is_empty());
        let again = Bvh::parse(&b.to_bvh_string()).expect("reparse");
        assert_eq!(again, b);
        let h = Bvh::parse_hierarchy(&b.hierarchy_text()).expect("hier");
        assert_eq!(h.joints, b.joints);
        assert_eq!(h.frames(), 0);
        b.validate().expect("valid");
    }

    #[test]
    fn frame_count_rules() {
        let more = SIMPLE.replace("Frames: 2", "Frames: 1");
        let (b, r) = Bvh::parse_with_report(&more).expect("extra lines tolerated");
        assert_eq!(b.frames(), 1);
        assert_eq!(r.ignored_data_lines, 1);
        let fewer = SIMPLE.replace("Frames: 2", "Frames: 3");
        assert!(matches!(
            Bvh::parse(&fewer),
            Err(BvhError::TooFewFrames {
                expected: 3,
                found: 2
            })
        ));
        let wide = SIMPLE.replace("9 8 7 6 5 4 3 2 1", "9 8 7 6 5 4 3 2");
        let e = Bvh::parse(&wide).unwrap_err();
        assert!(e.to_string().contains("line 21"), "{e}");
    }

    #[test]
    fn never_panics_on_prefixes() {
        for i in 0..SIMPLE.len() {
            if SIMPLE.is_char_boundary(i) {
                let _ = Bvh::parse(&SIMPLE[..i]);
                let _ = Bvh::parse_hierarchy(&SIMPLE[..i]);
            }
        }
        let _ = Bvh::parse("HIERARCHY ROOT a { OFFSET 0 0 0 CHANNELS 99999999999999999999 }");
        let _ = Bvh::parse("HIERARCHY ROOT a { OFFSET 0 0 0 CHANNELS 3 Xrotation Yrotation Zrotation } MOTION Frames: 18446744073709551615 Frame Time: 0.1\n1 2 3");
    }
}
