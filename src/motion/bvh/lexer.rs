//! Whitespace-separated tokens of a BVH file, with the (1-based) line each came from.

use super::BvhError;

/// Lexer over whitespace-separated tokens, remembering line numbers.
pub(super) struct Lexer<'a> {
    pub(super) lines: Vec<&'a str>,
    /// Index of the current line.
    pub(super) line: usize,
    /// Tokens of the current line not yet consumed.
    pub(super) toks: std::vec::IntoIter<&'a str>,
}

impl<'a> Lexer<'a> {
    pub(super) fn new(text: &'a str) -> Self {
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
    pub(super) fn next(&mut self) -> Option<(usize, &'a str)> {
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

    pub(super) fn expect_any(&mut self, what: &str) -> Result<(usize, &'a str), BvhError> {
        self.next().ok_or_else(|| BvhError::UnexpectedEof {
            expected: what.to_string(),
        })
    }

    pub(super) fn expect_kw(&mut self, kw: &str) -> Result<usize, BvhError> {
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

    pub(super) fn number(&mut self, what: &str) -> Result<(usize, f64), BvhError> {
        let (line, t) = self.expect_any(what)?;
        Ok((line, parse_f64(t, line)?))
    }

    pub(super) fn count(&mut self, what: &str) -> Result<(usize, usize), BvhError> {
        let (line, t) = self.expect_any(what)?;
        let n = t.parse::<usize>().map_err(|_| BvhError::BadNumber {
            line,
            token: t.to_string(),
        })?;
        Ok((line, n))
    }

    /// Tokens left on the current line (consumes them).
    pub(super) fn rest_of_line(&mut self) -> Vec<&'a str> {
        self.toks.by_ref().collect()
    }
}

pub(super) fn parse_f64(t: &str, line: usize) -> Result<f64, BvhError> {
    match t.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        _ => Err(BvhError::BadNumber {
            line,
            token: t.to_string(),
        }),
    }
}
