//! The writer: HIERARCHY text and whole files, numbers in Rust's shortest round-trip form.

use super::{Bvh, Joint};

impl Bvh {
    /// Joint indices in depth-first order (children in index order), starting at the roots.
    pub(super) fn traversal(&self) -> Vec<(usize, usize)> {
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
