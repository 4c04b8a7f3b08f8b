//! A small, non-executing pickle reader.
//!
//! It understands the opcodes that `torch.save` writes (protocol 2, plus a few cheap extras from
//! protocols 3 and 4) and builds a [`Value`] tree instead of running any code: a `GLOBAL` becomes
//! [`Value::Global`], a `REDUCE` becomes [`Value::Reduce`], and so on. The one exception is
//! `collections.OrderedDict()` (a `REDUCE` of that global on an empty tuple), which becomes an
//! ordinary [`Value::Dict`] so that the `SETITEMS` that follow can fill it.
//!
//! Internally the machine keeps every object in an arena and the stack and memo hold indices, so
//! an object that is memoised and then mutated (`EMPTY_DICT`, `BINPUT`, ..., `SETITEMS`) is seen
//! filled wherever it is fetched again, as in Python. The arena grows by at most a couple of
//! nodes per opcode, so memory stays proportional to the input. When the final tree is built,
//! shared objects are copied; a node budget and a depth limit stop cyclic or exponentially
//! shared inputs.

use std::collections::HashMap;
use std::fmt;

/// A decoded pickle object.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    None,
    Bool(bool),
    Int(i64),
    Float(f64),
    Str(String),
    Bytes(Vec<u8>),
    Tuple(Vec<Value>),
    List(Vec<Value>),
    /// Key/value pairs in the order the pickle set them. Repeated keys are kept as they come
    /// (Python would keep the last value); consumers decide what to do with them.
    Dict(Vec<(Value, Value)>),
    /// A `module.name` reference (`GLOBAL` / `STACK_GLOBAL`).
    Global {
        module: String,
        name: String,
    },
    /// `func(*args)` (`REDUCE`; `NEWOBJ` is represented the same way).
    Reduce {
        func: Box<Value>,
        args: Box<Value>,
    },
    /// A persistent id (`BINPERSID`): torch uses these for tensor storages.
    PersId(Box<Value>),
    /// `obj.__setstate__(state)` (`BUILD`).
    Build {
        obj: Box<Value>,
        state: Box<Value>,
    },
}

impl Value {
    /// The string, if this is a `Str`.
    pub fn as_str(&self) -> Option<&str> {
        match self {
            Value::Str(s) => Some(s),
            _ => None,
        }
    }

    /// The integer, if this is an `Int` (or a `Bool`, as in Python).
    pub fn as_int(&self) -> Option<i64> {
        match self {
            Value::Int(i) => Some(*i),
            Value::Bool(b) => Some(*b as i64),
            _ => None,
        }
    }

    /// The object with any `Build` wrappers removed (the state is dropped).
    pub fn unbuilt(&self) -> &Value {
        let mut v = self;
        while let Value::Build { obj, .. } = v {
            v = obj;
        }
        v
    }

    /// Look a string key up in a `Dict` (after removing `Build` wrappers); with repeated keys
    /// the last one wins, as in Python.
    pub fn dict_get(&self, key: &str) -> Option<&Value> {
        match self.unbuilt() {
            Value::Dict(items) => items
                .iter()
                .rev()
                .find(|(k, _)| k.as_str() == Some(key))
                .map(|(_, v)| v),
            _ => None,
        }
    }

    /// `true` for `Global { module, name }` with exactly these names.
    pub fn is_global(&self, module: &str, name: &str) -> bool {
        matches!(self, Value::Global { module: m, name: n } if m == module && n == name)
    }
}

/// Why a pickle could not be read.
#[derive(Debug, Clone, PartialEq)]
pub enum PickleError {
    /// The input ended inside an opcode or before `STOP`.
    UnexpectedEof { offset: usize },
    /// An opcode this reader does not implement.
    UnknownOpcode { opcode: u8, offset: usize },
    /// An opcode needed more stack items than there were (above the last mark).
    StackUnderflow { opcode: u8, offset: usize },
    /// `TUPLE`, `SETITEMS`, ... without a `MARK`.
    NoMark { opcode: u8, offset: usize },
    /// `BINGET` of a memo slot that was never written.
    MissingMemo { index: u64, offset: usize },
    /// Anything else that is malformed (bad UTF-8, wrong operand type, limits, ...).
    Invalid { offset: usize, message: String },
}

impl fmt::Display for PickleError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PickleError::UnexpectedEof { offset } => {
                write!(f, "pickle truncated: unexpected end of data at offset {offset}")
            }
            PickleError::UnknownOpcode { opcode, offset } => write!(
                f,
                "unsupported pickle opcode 0x{opcode:02x} ({}) at offset {offset}",
                printable(*opcode)
            ),
            PickleError::StackUnderflow { opcode, offset } => write!(
                f,
                "pickle stack underflow at opcode 0x{opcode:02x} ({}) at offset {offset}",
                printable(*opcode)
            ),
            PickleError::NoMark { opcode, offset } => write!(
                f,
                "pickle opcode 0x{opcode:02x} ({}) at offset {offset} needs a MARK, but there is none",
                printable(*opcode)
            ),
            PickleError::MissingMemo { index, offset } => {
                write!(f, "pickle memo slot {index} read at offset {offset} was never written")
            }
            PickleError::Invalid { offset, message } => {
                write!(f, "malformed pickle at offset {offset}: {message}")
            }
        }
    }
}

impl std::error::Error for PickleError {}

fn printable(op: u8) -> String {
    if op.is_ascii_graphic() {
        format!("'{}'", op as char)
    } else {
        "non-ASCII".to_string()
    }
}

/// Maximum nesting depth of the returned tree.
pub const MAX_DEPTH: usize = 256;

/// Parse a pickle and return the object left by `STOP`. Bytes after `STOP` are ignored.
pub fn parse(data: &[u8]) -> Result<Value, PickleError> {
    let mut m = Machine::new(data);
    let root = m.run()?;
    // Copying shared objects may multiply the node count; a sane pickle needs far less.
    let mut budget = m.nodes.len().saturating_mul(16).saturating_add(4096);
    m.export(root, 0, &mut budget)
}

#[derive(Debug)]
enum Node {
    None,
    Bool(bool),
    Int(i64),
    Float(f64),
    Str(String),
    Bytes(Vec<u8>),
    Tuple(Vec<usize>),
    List(Vec<usize>),
    Dict(Vec<(usize, usize)>),
    Global { module: String, name: String },
    Reduce { func: usize, args: usize },
    PersId(usize),
    Build { obj: usize, state: usize },
}

#[derive(Clone, Copy)]
enum Slot {
    Mark,
    Obj(usize),
}

struct Machine<'a> {
    data: &'a [u8],
    pos: usize,
    /// Offset of the opcode being executed (for error messages).
    op_pos: usize,
    op: u8,
    nodes: Vec<Node>,
    stack: Vec<Slot>,
    /// Number of `Mark` slots in `stack`.
    marks: usize,
    memo: HashMap<u64, usize>,
}

mod op {
    pub const MARK: u8 = b'(';
    pub const STOP: u8 = b'.';
    pub const POP: u8 = b'0';
    pub const POP_MARK: u8 = b'1';
    pub const DUP: u8 = b'2';
    pub const BINFLOAT: u8 = b'G';
    pub const BININT: u8 = b'J';
    pub const BININT1: u8 = b'K';
    pub const BININT2: u8 = b'M';
    pub const NONE: u8 = b'N';
    pub const BINPERSID: u8 = b'Q';
    pub const REDUCE: u8 = b'R';
    pub const BINUNICODE: u8 = b'X';
    pub const BINBYTES: u8 = b'B';
    pub const SHORT_BINBYTES: u8 = b'C';
    pub const EMPTY_LIST: u8 = b']';
    pub const APPEND: u8 = b'a';
    pub const BUILD: u8 = b'b';
    pub const GLOBAL: u8 = b'c';
    pub const DICT: u8 = b'd';
    pub const APPENDS: u8 = b'e';
    pub const BINGET: u8 = b'h';
    pub const LONG_BINGET: u8 = b'j';
    pub const LIST: u8 = b'l';
    pub const BINPUT: u8 = b'q';
    pub const LONG_BINPUT: u8 = b'r';
    pub const SETITEM: u8 = b's';
    pub const TUPLE: u8 = b't';
    pub const SETITEMS: u8 = b'u';
    pub const EMPTY_DICT: u8 = b'}';
    pub const EMPTY_TUPLE: u8 = b')';
    pub const PROTO: u8 = 0x80;
    pub const NEWOBJ: u8 = 0x81;
    pub const TUPLE1: u8 = 0x85;
    pub const TUPLE2: u8 = 0x86;
    pub const TUPLE3: u8 = 0x87;
    pub const NEWTRUE: u8 = 0x88;
    pub const NEWFALSE: u8 = 0x89;
    pub const LONG1: u8 = 0x8a;
    pub const LONG4: u8 = 0x8b;
    pub const SHORT_BINUNICODE: u8 = 0x8c;
    pub const BINUNICODE8: u8 = 0x8d;
    pub const BINBYTES8: u8 = 0x8e;
    pub const STACK_GLOBAL: u8 = 0x93;
    pub const MEMOIZE: u8 = 0x94;
    pub const FRAME: u8 = 0x95;
}

impl<'a> Machine<'a> {
    fn new(data: &'a [u8]) -> Self {
        Machine {
            data,
            pos: 0,
            op_pos: 0,
            op: 0,
            nodes: Vec::new(),
            stack: Vec::new(),
            marks: 0,
            memo: HashMap::new(),
        }
    }

    fn invalid(&self, message: impl Into<String>) -> PickleError {
        PickleError::Invalid {
            offset: self.op_pos,
            message: message.into(),
        }
    }

    fn take(&mut self, n: usize) -> Result<&'a [u8], PickleError> {
        let end = self
            .pos
            .checked_add(n)
            .filter(|&e| e <= self.data.len())
            .ok_or(PickleError::UnexpectedEof {
                offset: self.data.len(),
            })?;
        let s = &self.data[self.pos..end];
        self.pos = end;
        Ok(s)
    }

    fn take_array<const N: usize>(&mut self) -> Result<[u8; N], PickleError> {
        let s = self.take(N)?;
        let mut a = [0u8; N];
        a.copy_from_slice(s);
        Ok(a)
    }

    fn u8(&mut self) -> Result<u8, PickleError> {
        Ok(self.take_array::<1>()?[0])
    }

    fn u32(&mut self) -> Result<u32, PickleError> {
        Ok(u32::from_le_bytes(self.take_array()?))
    }

    fn u64_len(&mut self) -> Result<usize, PickleError> {
        let n = u64::from_le_bytes(self.take_array()?);
        // Anything longer than the input is truncated anyway; `take` reports it.
        Ok(usize::try_from(n).unwrap_or(usize::MAX))
    }

    fn line(&mut self) -> Result<&'a str, PickleError> {
        let rest = &self.data[self.pos..];
        let nl = rest
            .iter()
            .position(|&b| b == b'\n')
            .ok_or(PickleError::UnexpectedEof {
                offset: self.data.len(),
            })?;
        let s = std::str::from_utf8(&rest[..nl])
            .map_err(|_| self.invalid("GLOBAL name is not UTF-8"))?;
        self.pos += nl + 1;
        Ok(s)
    }

    fn string(&mut self, n: usize) -> Result<String, PickleError> {
        let b = self.take(n)?;
        String::from_utf8(b.to_vec()).map_err(|_| self.invalid("string is not valid UTF-8"))
    }

    fn alloc(&mut self, n: Node) -> usize {
        self.nodes.push(n);
        self.nodes.len() - 1
    }

    fn push(&mut self, n: Node) {
        let i = self.alloc(n);
        self.stack.push(Slot::Obj(i));
    }

    fn underflow(&self) -> PickleError {
        PickleError::StackUnderflow {
            opcode: self.op,
            offset: self.op_pos,
        }
    }

    fn pop(&mut self) -> Result<usize, PickleError> {
        match self.stack.last() {
            Some(Slot::Obj(i)) => {
                let i = *i;
                self.stack.pop();
                Ok(i)
            }
            // Popping through a mark is a malformed pickle.
            _ => Err(self.underflow()),
        }
    }

    fn top(&self) -> Result<usize, PickleError> {
        match self.stack.last() {
            Some(Slot::Obj(i)) => Ok(*i),
            _ => Err(self.underflow()),
        }
    }

    /// Pop everything above the topmost mark, and the mark.
    fn pop_mark(&mut self) -> Result<Vec<usize>, PickleError> {
        if self.marks == 0 {
            return Err(PickleError::NoMark {
                opcode: self.op,
                offset: self.op_pos,
            });
        }
        let mut items = Vec::new();
        while let Some(s) = self.stack.pop() {
            match s {
                Slot::Mark => {
                    self.marks -= 1;
                    items.reverse();
                    return Ok(items);
                }
                Slot::Obj(i) => items.push(i),
            }
        }
        // Unreachable while `marks` is kept in step with the stack; report it as malformed.
        Err(PickleError::NoMark {
            opcode: self.op,
            offset: self.op_pos,
        })
    }

    fn memo_put(&mut self, index: u64) -> Result<(), PickleError> {
        let top = self.top()?;
        self.memo.insert(index, top);
        Ok(())
    }

    fn memo_get(&mut self, index: u64) -> Result<(), PickleError> {
        let i = *self.memo.get(&index).ok_or(PickleError::MissingMemo {
            index,
            offset: self.op_pos,
        })?;
        self.stack.push(Slot::Obj(i));
        Ok(())
    }

    fn node_str(&self, i: usize) -> Option<&str> {
        match &self.nodes[i] {
            Node::Str(s) => Some(s),
            _ => None,
        }
    }

    fn set_items(&mut self, dict: usize, kv: &[usize]) -> Result<(), PickleError> {
        if !kv.len().is_multiple_of(2) {
            return Err(self.invalid("SETITEMS with an odd number of items"));
        }
        match &mut self.nodes[dict] {
            Node::Dict(items) => {
                items.extend(kv.chunks_exact(2).map(|p| (p[0], p[1])));
                Ok(())
            }
            _ => Err(self.invalid("SETITEM(S) on an object that is not a dict")),
        }
    }

    fn append(&mut self, list: usize, items: &[usize]) -> Result<(), PickleError> {
        match &mut self.nodes[list] {
            Node::List(v) => {
                v.extend_from_slice(items);
                Ok(())
            }
            _ => Err(self.invalid("APPEND(S) on an object that is not a list")),
        }
    }

    fn run(&mut self) -> Result<usize, PickleError> {
        loop {
            self.op_pos = self.pos;
            self.op = self.u8()?;
            match self.op {
                op::PROTO => {
                    let v = self.u8()?;
                    if v > 5 {
                        return Err(self.invalid(format!("unsupported pickle protocol {v}")));
                    }
                }
                op::FRAME => {
                    // Framing only groups opcodes; the contents are read as usual.
                    self.take(8)?;
                }
                op::STOP => {
                    let root = self.pop()?;
                    return Ok(root);
                }
                op::MARK => {
                    self.stack.push(Slot::Mark);
                    self.marks += 1;
                }
                op::POP => {
                    match self.stack.pop() {
                        Some(Slot::Mark) => self.marks -= 1,
                        Some(Slot::Obj(_)) => {}
                        None => return Err(self.underflow()),
                    };
                }
                op::POP_MARK => {
                    self.pop_mark()?;
                }
                op::DUP => {
                    let t = self.top()?;
                    self.stack.push(Slot::Obj(t));
                }
                op::NONE => self.push(Node::None),
                op::NEWTRUE => self.push(Node::Bool(true)),
                op::NEWFALSE => self.push(Node::Bool(false)),
                op::BININT => {
                    let v = i32::from_le_bytes(self.take_array()?);
                    self.push(Node::Int(v as i64));
                }
                op::BININT1 => {
                    let v = self.u8()?;
                    self.push(Node::Int(v as i64));
                }
                op::BININT2 => {
                    let v = u16::from_le_bytes(self.take_array()?);
                    self.push(Node::Int(v as i64));
                }
                op::LONG1 => {
                    let n = self.u8()? as usize;
                    let b = self.take(n)?;
                    let v = long_from_bytes(b)
                        .ok_or_else(|| self.invalid("LONG1 value does not fit in 64 bits"))?;
                    self.push(Node::Int(v));
                }
                op::LONG4 => {
                    let n = i32::from_le_bytes(self.take_array()?);
                    let n = usize::try_from(n)
                        .map_err(|_| self.invalid("LONG4 with a negative length"))?;
                    let b = self.take(n)?;
                    let v = long_from_bytes(b)
                        .ok_or_else(|| self.invalid("LONG4 value does not fit in 64 bits"))?;
                    self.push(Node::Int(v));
                }
                op::BINFLOAT => {
                    let v = f64::from_be_bytes(self.take_array()?);
                    self.push(Node::Float(v));
                }
                op::BINUNICODE => {
                    let n = self.u32()? as usize;
                    let s = self.string(n)?;
                    self.push(Node::Str(s));
                }
                op::SHORT_BINUNICODE => {
                    let n = self.u8()? as usize;
                    let s = self.string(n)?;
                    self.push(Node::Str(s));
                }
                op::BINUNICODE8 => {
                    let n = self.u64_len()?;
                    let s = self.string(n)?;
                    self.push(Node::Str(s));
                }
                op::BINBYTES => {
                    let n = self.u32()? as usize;
                    let b = self.take(n)?.to_vec();
                    self.push(Node::Bytes(b));
                }
                op::SHORT_BINBYTES => {
                    let n = self.u8()? as usize;
                    let b = self.take(n)?.to_vec();
                    self.push(Node::Bytes(b));
                }
                op::BINBYTES8 => {
                    let n = self.u64_len()?;
                    let b = self.take(n)?.to_vec();
                    self.push(Node::Bytes(b));
                }
                op::EMPTY_TUPLE => self.push(Node::Tuple(Vec::new())),
                op::TUPLE => {
                    let items = self.pop_mark()?;
                    self.push(Node::Tuple(items));
                }
                op::TUPLE1 | op::TUPLE2 | op::TUPLE3 => {
                    let n = (self.op - op::TUPLE1 + 1) as usize;
                    let mut items = vec![0; n];
                    for slot in items.iter_mut().rev() {
                        *slot = self.pop()?;
                    }
                    self.push(Node::Tuple(items));
                }
                op::EMPTY_LIST => self.push(Node::List(Vec::new())),
                op::LIST => {
                    let items = self.pop_mark()?;
                    self.push(Node::List(items));
                }
                op::APPEND => {
                    let v = self.pop()?;
                    let list = self.top()?;
                    self.append(list, &[v])?;
                }
                op::APPENDS => {
                    let items = self.pop_mark()?;
                    let list = self.top()?;
                    self.append(list, &items)?;
                }
                op::EMPTY_DICT => self.push(Node::Dict(Vec::new())),
                op::DICT => {
                    let items = self.pop_mark()?;
                    let d = self.alloc(Node::Dict(Vec::new()));
                    self.set_items(d, &items)?;
                    self.stack.push(Slot::Obj(d));
                }
                op::SETITEM => {
                    let v = self.pop()?;
                    let k = self.pop()?;
                    let d = self.top()?;
                    self.set_items(d, &[k, v])?;
                }
                op::SETITEMS => {
                    let items = self.pop_mark()?;
                    let d = self.top()?;
                    self.set_items(d, &items)?;
                }
                op::BINPUT => {
                    let i = self.u8()? as u64;
                    self.memo_put(i)?;
                }
                op::LONG_BINPUT => {
                    let i = self.u32()? as u64;
                    self.memo_put(i)?;
                }
                op::MEMOIZE => {
                    let i = self.memo.len() as u64;
                    self.memo_put(i)?;
                }
                op::BINGET => {
                    let i = self.u8()? as u64;
                    self.memo_get(i)?;
                }
                op::LONG_BINGET => {
                    let i = self.u32()? as u64;
                    self.memo_get(i)?;
                }
                op::GLOBAL => {
                    let module = self.line()?.to_string();
                    let name = self.line()?.to_string();
                    self.push(Node::Global { module, name });
                }
                op::STACK_GLOBAL => {
                    let name = self.pop()?;
                    let module = self.pop()?;
                    let (Some(module), Some(name)) = (self.node_str(module), self.node_str(name))
                    else {
                        return Err(self.invalid("STACK_GLOBAL operands are not strings"));
                    };
                    let (module, name) = (module.to_string(), name.to_string());
                    self.push(Node::Global { module, name });
                }
                op::REDUCE | op::NEWOBJ => {
                    let args = self.pop()?;
                    let func = self.pop()?;
                    if !matches!(self.nodes[args], Node::Tuple(_)) {
                        return Err(self.invalid("REDUCE/NEWOBJ arguments are not a tuple"));
                    }
                    let is_odict = matches!(&self.nodes[func],
                        Node::Global { module, name } if module == "collections" && name == "OrderedDict");
                    let empty_args = matches!(&self.nodes[args], Node::Tuple(a) if a.is_empty());
                    if is_odict && empty_args {
                        self.push(Node::Dict(Vec::new()));
                    } else {
                        self.push(Node::Reduce { func, args });
                    }
                }
                op::BINPERSID => {
                    let pid = self.pop()?;
                    self.push(Node::PersId(pid));
                }
                op::BUILD => {
                    let state = self.pop()?;
                    let obj = self.top()?;
                    // Mutate in place so memo references see the built object too.
                    let old = std::mem::replace(&mut self.nodes[obj], Node::None);
                    let moved = self.alloc(old);
                    self.nodes[obj] = Node::Build { obj: moved, state };
                }
                other => {
                    return Err(PickleError::UnknownOpcode {
                        opcode: other,
                        offset: self.op_pos,
                    });
                }
            }
        }
    }

    fn export(&self, i: usize, depth: usize, budget: &mut usize) -> Result<Value, PickleError> {
        let limit = |m: &Self| PickleError::Invalid {
            offset: m.data.len(),
            message: "object graph too deep, cyclic or too large".to_string(),
        };
        if depth > MAX_DEPTH || *budget == 0 {
            return Err(limit(self));
        }
        *budget -= 1;
        let d = depth + 1;
        let list = |ids: &[usize], budget: &mut usize| -> Result<Vec<Value>, PickleError> {
            ids.iter().map(|&j| self.export(j, d, budget)).collect()
        };
        Ok(match &self.nodes[i] {
            Node::None => Value::None,
            Node::Bool(b) => Value::Bool(*b),
            Node::Int(v) => Value::Int(*v),
            Node::Float(v) => Value::Float(*v),
            Node::Str(s) => {
                *budget = budget.saturating_sub(s.len() / 64);
                Value::Str(s.clone())
            }
            Node::Bytes(b) => {
                *budget = budget.saturating_sub(b.len() / 64);
                Value::Bytes(b.clone())
            }
            Node::Tuple(ids) => Value::Tuple(list(ids, budget)?),
            Node::List(ids) => Value::List(list(ids, budget)?),
            Node::Dict(items) => {
                let mut out = Vec::with_capacity(items.len());
                for &(k, v) in items {
                    out.push((self.export(k, d, budget)?, self.export(v, d, budget)?));
                }
                Value::Dict(out)
            }
            Node::Global { module, name } => Value::Global {
                module: module.clone(),
                name: name.clone(),
            },
            Node::Reduce { func, args } => Value::Reduce {
                func: Box::new(self.export(*func, d, budget)?),
                args: Box::new(self.export(*args, d, budget)?),
            },
            Node::PersId(p) => Value::PersId(Box::new(self.export(*p, d, budget)?)),
            Node::Build { obj, state } => Value::Build {
                obj: Box::new(self.export(*obj, d, budget)?),
                state: Box::new(self.export(*state, d, budget)?),
            },
        })
    }
}

/// Decode a little-endian two's-complement integer (`LONG1` / `LONG4`).
fn long_from_bytes(b: &[u8]) -> Option<i64> {
    if b.is_empty() {
        return Some(0);
    }
    let negative = b[b.len() - 1] & 0x80 != 0;
    let fill = if negative { 0xff } else { 0x00 };
    if b.len() > 8 {
        // Longer encodings are fine if the extra bytes are pure sign extension.
        if b[8..].iter().any(|&x| x != fill) {
            return None;
        }
        if (b[7] & 0x80 != 0) != negative {
            return None;
        }
    }
    let mut a = [fill; 8];
    let n = b.len().min(8);
    a[..n].copy_from_slice(&b[..n]);
    Some(i64::from_le_bytes(a))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn simple_dict_and_memo_sharing() {
        // {'a': [1, 2], 'b': <same list>} with the list filled after memoisation.
        let p: &[u8] =
            b"\x80\x02}q\x00(X\x01\x00\x00\x00a]q\x01(K\x01K\x02eX\x01\x00\x00\x00bh\x01u.";
        let v = parse(p).unwrap();
        let want = Value::List(vec![Value::Int(1), Value::Int(2)]);
        assert_eq!(v.dict_get("a"), Some(&want));
        assert_eq!(v.dict_get("b"), Some(&want));
    }

    #[test]
    fn ordered_dict_becomes_dict_and_build_wraps() {
        let p: &[u8] =
            b"\x80\x02ccollections\nOrderedDict\nq\x00)Rq\x01X\x01\x00\x00\x00kK\x05s}b.";
        let v = parse(p).unwrap();
        assert!(matches!(v, Value::Build { .. }));
        assert_eq!(v.dict_get("k"), Some(&Value::Int(5)));
    }

    #[test]
    fn longs_and_floats() {
        assert_eq!(long_from_bytes(&[0xff]), Some(-1));
        assert_eq!(long_from_bytes(&[0x00, 0x01]), Some(256));
        assert_eq!(long_from_bytes(&[0xff; 9]), Some(-1));
        assert_eq!(long_from_bytes(&[0, 0, 0, 0, 0, 0, 0, 0x80, 0]), None);
        let p: &[u8] = b"\x80\x02G?\xf8\x00\x00\x00\x00\x00\x00\x8a\x02\x00\x80\x86.";
        let v = parse(p).unwrap();
        assert_eq!(v, Value::Tuple(vec![Value::Float(1.5), Value::Int(-32768)]));
    }

    #[test]
    fn errors_not_panics() {
        assert!(matches!(parse(b""), Err(PickleError::UnexpectedEof { .. })));
        assert!(matches!(
            parse(b"\x80\x02\xff"),
            Err(PickleError::UnknownOpcode {
                opcode: 0xff,
                offset: 2
            })
        ));
        assert!(matches!(parse(b"t."), Err(PickleError::NoMark { .. })));
        assert!(matches!(
            parse(b"(."),
            Err(PickleError::StackUnderflow { .. })
        ));
        assert!(matches!(
            parse(b"h\x07."),
            Err(PickleError::MissingMemo { index: 7, .. })
        ));
        assert!(parse(b"X\xff\xff\xff\xff").is_err());
        // A list appended to itself: cyclic, refused when the tree is built.
        assert!(parse(b"]q\x00h\x00a.").is_err());
        // Exponential sharing: each level holds the previous one twice.
        let mut p = b"K\x01q\x00".to_vec();
        for _ in 0..60 {
            p.extend_from_slice(b"h\x00h\x00\x86q\x00");
        }
        p.push(b'.');
        assert!(parse(&p).is_err());
    }
}
