//! What the two command lines share: handing training commands from `stylegestures` to the
//! `stylegestures-train` binary ([`handoff`]). Argument parsing lives in each binary.

pub mod handoff;
