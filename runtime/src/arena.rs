//! Carving the caller's arena into the regions the synthesizer and the front end use.

/// Splits the first `len` values off `rest` (the caller checked the total length).
pub(crate) fn take<'a>(rest: &mut &'a mut [f32], len: usize) -> &'a mut [f32] {
    let (head, tail) = core::mem::take(rest).split_at_mut(len);
    *rest = tail;
    head
}
