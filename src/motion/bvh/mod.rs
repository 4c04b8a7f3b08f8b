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
//!
//! Here the data model and its accessors; `lexer`: tokens with line numbers; `parse`: the
//! hierarchy and motion parsers; `write`: the writer.

mod lexer;
mod parse;
mod write;

use crate::motion::rotation::{euler_to_quat, Axis};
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
        if crate::motion::rotation::is_valid_order(order) {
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

impl Bvh {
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
        crate::io::files::write_atomic(path, self.to_bvh_string().as_bytes())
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

    /// Renames joints: each `(from, to)` pair of `map` gives the joint named exactly `from`
    /// the name `to` (a skeleton with other names, such as GENEA 2022's `b_r_arm`, then
    /// supplies the joints a model knows as `RightArm`). Every `from` must be in the skeleton
    /// and the names must stay unique; the error names the joint.
    pub fn rename_joints<'m>(
        &mut self,
        map: impl IntoIterator<Item = (&'m str, &'m str)>,
    ) -> Result<(), String> {
        let mut names: Vec<String> = self.joints.iter().map(|j| j.name.clone()).collect();
        for (from, to) in map {
            let i = self
                .joints
                .iter()
                .position(|j| j.name == from)
                .ok_or_else(|| format!("joint map: the skeleton has no joint named '{from}'"))?;
            names[i] = to.to_string();
        }
        for (i, n) in names.iter().enumerate() {
            if n.is_empty() || n.chars().any(char::is_whitespace) {
                return Err(format!("joint map: '{n}' is not a BVH joint name"));
            }
            if names[..i].contains(n) {
                return Err(format!("joint map: two joints would be named '{n}'"));
            }
        }
        for (j, n) in self.joints.iter_mut().zip(names) {
            j.name = n;
        }
        Ok(())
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
