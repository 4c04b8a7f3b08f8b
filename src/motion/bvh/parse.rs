//! The parsers: the HIERARCHY section (joints, offsets, channels, end sites) and the MOTION
//! section (header and frames), never panicking on any input.

use super::lexer::{parse_f64, Lexer};
use super::{Bvh, BvhError, Channel, Joint, ParseReport};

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
