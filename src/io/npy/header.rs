//! The `.npy` header: the Python dict literal `{'descr': '<f4', 'fortran_order': False,
//! 'shape': (3, 4), }` that numpy writes, parsed strictly in one pass.
//!
//! Why not npyz's parser: it is a general Python-literal grammar that backtracks (a 166-byte
//! header of nested brackets took it a minute) and costs about a millisecond per header under
//! the fuzzer; this one accepts only the three keys numpy writes and is linear in the header.

use anyhow::{bail, Result};

/// What a header says.
#[derive(Debug, PartialEq, Eq)]
pub struct Header {
    /// The dtype string, such as `<f4`.
    pub descr: String,
    pub fortran_order: bool,
    pub shape: Vec<u64>,
}

/// Parses the header text (the bytes between the length field and the data).
pub fn parse(text: &[u8]) -> Result<Header> {
    let mut p = Cursor { text, pos: 0 };
    let (mut descr, mut fortran_order, mut shape) = (None, None, None);
    p.expect(b'{')?;
    loop {
        p.skip_space();
        if p.eat(b'}') {
            break;
        }
        let key = p.string()?;
        p.expect(b':')?;
        match key.as_str() {
            "descr" if descr.is_none() => descr = Some(p.string()?),
            "fortran_order" if fortran_order.is_none() => fortran_order = Some(p.boolean()?),
            "shape" if shape.is_none() => shape = Some(p.shape()?),
            "descr" | "fortran_order" | "shape" => p.fail(&format!("'{key}' given twice"))?,
            other => p.fail(&format!("unknown key '{other}'"))?,
        }
        p.skip_space();
        if !p.eat(b',') {
            p.expect(b'}')?;
            break;
        }
    }
    p.skip_space();
    if p.pos != text.len() {
        p.fail("text after the dict")?;
    }
    match (descr, fortran_order, shape) {
        (Some(descr), Some(fortran_order), Some(shape)) => Ok(Header {
            descr,
            fortran_order,
            shape,
        }),
        _ => bail!("not a valid .npy file (header lacks 'descr', 'fortran_order' or 'shape')"),
    }
}

struct Cursor<'a> {
    text: &'a [u8],
    pos: usize,
}

impl Cursor<'_> {
    fn fail<T>(&self, what: &str) -> Result<T> {
        bail!(
            "not a valid .npy file (header: {what} at byte {})",
            self.pos
        )
    }

    fn skip_space(&mut self) {
        while matches!(self.text.get(self.pos), Some(b' ' | b'\t' | b'\n' | b'\r')) {
            self.pos += 1;
        }
    }

    /// Skips spaces, then consumes `b` if it is next.
    fn eat(&mut self, b: u8) -> bool {
        self.skip_space();
        if self.text.get(self.pos) == Some(&b) {
            self.pos += 1;
            true
        } else {
            false
        }
    }

    fn expect(&mut self, b: u8) -> Result<()> {
        if self.eat(b) {
            Ok(())
        } else {
            self.fail(&format!("expected '{}'", b as char))
        }
    }

    /// A quoted string without escapes (numpy's keys and dtypes have none).
    fn string(&mut self) -> Result<String> {
        self.skip_space();
        let quote = match self.text.get(self.pos) {
            Some(&q @ (b'\'' | b'"')) => q,
            _ => return self.fail("expected a quoted string"),
        };
        let start = self.pos + 1;
        let Some(len) = self.text[start..].iter().position(|&b| b == quote) else {
            return self.fail("unterminated string");
        };
        let s = &self.text[start..start + len];
        if !s.iter().all(|b| (b' '..=b'~').contains(b) && *b != b'\\') {
            return self.fail("a string with escapes or non-text bytes");
        }
        self.pos = start + len + 1;
        Ok(String::from_utf8_lossy(s).into_owned())
    }

    fn boolean(&mut self) -> Result<bool> {
        self.skip_space();
        for (word, value) in [(&b"True"[..], true), (&b"False"[..], false)] {
            if self.text[self.pos..].starts_with(word) {
                self.pos += word.len();
                return Ok(value);
            }
        }
        self.fail("expected True or False")
    }

    /// A tuple of non-negative integers: `()`, `(n,)`, `(a, b)`, `(a, b,)` (and `(n)`).
    fn shape(&mut self) -> Result<Vec<u64>> {
        self.expect(b'(')?;
        let mut dims = Vec::new();
        loop {
            if self.eat(b')') {
                break;
            }
            dims.push(self.integer()?);
            if !self.eat(b',') {
                self.expect(b')')?;
                break;
            }
        }
        Ok(dims)
    }

    fn integer(&mut self) -> Result<u64> {
        self.skip_space();
        let start = self.pos;
        let mut value: u64 = 0;
        while let Some(&d @ b'0'..=b'9') = self.text.get(self.pos) {
            value = match value
                .checked_mul(10)
                .and_then(|v| v.checked_add(u64::from(d - b'0')))
            {
                Some(v) => v,
                None => return self.fail("a dimension beyond 2^64"),
            };
            self.pos += 1;
        }
        if self.pos == start {
            return self.fail("expected a dimension");
        }
        Ok(value)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn header(text: &str) -> Result<Header> {
        parse(text.as_bytes())
    }

    #[test]
    fn reads_what_numpy_writes() {
        let h = header("{'descr': '<f4', 'fortran_order': False, 'shape': (3, 4), }   \n").unwrap();
        assert_eq!(
            h,
            Header {
                descr: "<f4".into(),
                fortran_order: false,
                shape: vec![3, 4]
            }
        );
        assert_eq!(
            header("{'descr':'<f8','fortran_order':True,'shape':(7,)}")
                .unwrap()
                .shape,
            [7]
        );
        assert_eq!(
            header("{\"shape\": (), \"descr\": \"<f4\", \"fortran_order\": False}")
                .unwrap()
                .shape,
            Vec::<u64>::new()
        );
    }

    #[test]
    fn refuses_anything_else() {
        for bad in [
            "",
            "{",
            "{'descr': '<f4', 'fortran_order': False}",
            "{'descr': '<f4', 'fortran_order': False, 'shape': (3, 4), 'x': 1}",
            "{'descr': '<f4', 'descr': '<f4', 'fortran_order': False, 'shape': (1,)}",
            "{'descr': '<f4', 'fortran_order': 0, 'shape': (1,)}",
            "{'descr': '<f4', 'fortran_order': False, 'shape': (-1,)}",
            "{'descr': '<f4', 'fortran_order': False, 'shape': (99999999999999999999,)}",
            "{'descr': '<f4', 'fortran_order': False, 'shape': [[[[1]]]]}",
            "{'descr': '<f4', 'fortran_order': False, 'shape': (1,)} junk",
            "{'descr': '<f\\4', 'fortran_order': False, 'shape': (1,)}",
            "{'descr': '<f4, 'fortran_order': False, 'shape': (1,)}",
        ] {
            let err = header(bad).unwrap_err().to_string();
            assert!(
                err.starts_with("not a valid .npy file (header"),
                "{bad:?}: {err}"
            );
        }
    }
}
