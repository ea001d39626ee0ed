//! Shared by the hostile-input tests: `tests/hostile.rs` of this crate and
//! `urbanhuro-experiment/tests/hostile_config.rs` (which includes this file by path). Byte
//! mutations of valid inputs as proptest strategies, and an allocator that records the peak heap
//! use of the current thread.

#![allow(dead_code)]

use proptest::prelude::*;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

/// One edit of a byte string. Positions are taken modulo the input's length (or line count).
#[derive(Clone, Debug)]
pub enum Mutation {
    /// XOR one byte with a non-zero mask.
    Flip(usize, u8),
    /// Cut the input at a position.
    Truncate(usize),
    /// Repeat a line.
    DuplicateLine(usize),
    /// Remove a line.
    DeleteLine(usize),
    /// Exchange two lines.
    SwapLines(usize, usize),
    /// Insert bytes at a position.
    Insert(usize, Vec<u8>),
}

/// Bytes that trip parsers: quotes, separators, line ends, a byte-order mark, bytes that are not
/// UTF-8, special and huge numbers, impossible dates, TOML and XML punctuation.
pub const GARBAGE: &[&[u8]] = &[
    b"\"",
    b",",
    b"\t",
    b"\n",
    b"\r\n",
    b"\r",
    b"\xef\xbb\xbf",
    b"\xff",
    b"\xc3",
    b"\0",
    b" ",
    b"NaN",
    b"-inf",
    b"1e309",
    b"-1",
    b"0",
    b"4294967296",
    b"18446744073709551616",
    b"1e15",
    b"2024-02-30 25:61:00",
    b"9999-12-31 23:59:59",
    b"=",
    b"[",
    b"]",
    b"[[",
    b"{",
    b"'",
    b"#",
    b"<",
    b"/>",
    b"&amp;",
    b"&#0;",
    b"<!--",
    b"]]>",
    b"<?xml version=\"1.0\"?>",
];

/// A short run of hostile bytes: a [`GARBAGE`] token or random bytes.
pub fn garbage() -> impl Strategy<Value = Vec<u8>> {
    prop_oneof![
        3 => prop::sample::select(GARBAGE).prop_map(<[u8]>::to_vec),
        1 => prop::collection::vec(any::<u8>(), 1..16),
    ]
}

/// One [`Mutation`].
pub fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        3 => (any::<usize>(), 1u8..=255).prop_map(|(i, m)| Mutation::Flip(i, m)),
        1 => any::<usize>().prop_map(Mutation::Truncate),
        2 => any::<usize>().prop_map(Mutation::DuplicateLine),
        2 => any::<usize>().prop_map(Mutation::DeleteLine),
        1 => (any::<usize>(), any::<usize>()).prop_map(|(a, b)| Mutation::SwapLines(a, b)),
        3 => (any::<usize>(), garbage()).prop_map(|(i, g)| Mutation::Insert(i, g)),
    ]
}

/// The lines of `data`, each with its line end.
fn lines(data: &[u8]) -> Vec<&[u8]> {
    data.split_inclusive(|&b| b == b'\n').collect()
}

/// `data` after `m`.
pub fn apply(data: &[u8], m: &Mutation) -> Vec<u8> {
    let mut out = data.to_vec();
    let n = data.len();
    let ls = lines(data);
    let k = |i: &usize| i % ls.len();
    match m {
        Mutation::Flip(i, mask) if n > 0 => out[i % n] ^= mask,
        Mutation::Truncate(i) if n > 0 => out.truncate(i % n),
        Mutation::Insert(i, g) => {
            let at = i % (n + 1);
            out.splice(at..at, g.iter().copied());
        }
        Mutation::DuplicateLine(i) if !ls.is_empty() => {
            let k = k(i);
            out = [&ls[..=k], &ls[k..]].concat().concat();
        }
        Mutation::DeleteLine(i) if !ls.is_empty() => {
            let k = k(i);
            out = [&ls[..k], &ls[k + 1..]].concat().concat();
        }
        Mutation::SwapLines(a, b) if !ls.is_empty() => {
            let mut ls = ls.clone();
            let (a, b) = (k(a), k(b));
            ls.swap(a, b);
            out = ls.concat();
        }
        _ => {}
    }
    out
}

/// `valid` after 1 to `max` mutations.
pub fn mutated(valid: Vec<u8>, max: usize) -> impl Strategy<Value = Vec<u8>> {
    prop::collection::vec(mutation(), 1..=max)
        .prop_map(move |ms| ms.iter().fold(valid.clone(), |d, m| apply(&d, m)))
}

/// A hostile input for a parser of `valid`: arbitrary bytes (a quarter of the cases) or `valid`
/// mutated 1 to 4 times.
pub fn hostile(valid: Vec<u8>) -> impl Strategy<Value = Vec<u8>> {
    prop_oneof![
        1 => prop::collection::vec(any::<u8>(), 0..512),
        3 => mutated(valid, 4),
    ]
}

/// Number of lines of `data` as a line counter sees them (a final line without a line end
/// counts).
pub fn line_count(data: &[u8]) -> u64 {
    data.iter().filter(|&&b| b == b'\n').count() as u64 + 1
}

// ---------------------------------------------------------------------------------------------
// Peak heap use per thread.

thread_local! {
    static LIVE: Cell<usize> = const { Cell::new(0) };
    static PEAK: Cell<usize> = const { Cell::new(0) };
}

fn grew(n: usize) {
    let _ = LIVE.try_with(|l| {
        let v = l.get().saturating_add(n);
        l.set(v);
        let _ = PEAK.try_with(|p| p.set(p.get().max(v)));
    });
}

fn shrank(n: usize) {
    let _ = LIVE.try_with(|l| l.set(l.get().saturating_sub(n)));
}

/// The system allocator, counting the live bytes of each thread (a block freed by another thread
/// than its allocator's is counted there, so only the peak of a single-threaded call is exact).
pub struct PeakAlloc;

// SAFETY: every call is forwarded to `System` unchanged; the counters are const-initialised
// thread locals without destructors, so touching them never allocates.
unsafe impl GlobalAlloc for PeakAlloc {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let p = System.alloc(layout);
        if !p.is_null() {
            grew(layout.size());
        }
        p
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        let p = System.alloc_zeroed(layout);
        if !p.is_null() {
            grew(layout.size());
        }
        p
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        System.dealloc(ptr, layout);
        shrank(layout.size());
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let p = System.realloc(ptr, layout, new_size);
        if !p.is_null() {
            shrank(layout.size());
            grew(new_size);
        }
        p
    }
}

/// Runs `f` and returns its value with the most heap bytes this thread held at once during it,
/// beyond what it held before (needs [`PeakAlloc`] as the binary's global allocator).
pub fn peak_heap<T>(f: impl FnOnce() -> T) -> (T, usize) {
    let base = LIVE.with(Cell::get);
    PEAK.with(|p| p.set(base));
    let v = f();
    let peak = PEAK.with(Cell::get);
    (v, peak.saturating_sub(base))
}

/// A limit for [`peak_heap`] in tests: 64 MiB.
pub const HEAP_LIMIT: usize = 64 << 20;
