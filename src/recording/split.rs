//! [`Recording::stream_blocks_split`]: the blocks of a log streamed to
//! several sinks on their own threads, the decompression shared by them.
//!
//! The blocks are cut into units (one chunk's blocks, or a run of
//! unchunked ones) in file order. Each worker thread owns one sink
//! (channel `i` goes to sink `i % sinks`) and, in a loop, hands its sink
//! the next unit's blocks once that unit is decoded, or else decodes the
//! next unit nobody has taken yet (zstd, protobuf, codes) into one piece
//! per worker. So zstd runs on every core, in whatever order the workers
//! get free, while every sink still gets its blocks in file order: the
//! result does not depend on the number of workers. Units decoded and not
//! yet handed on are at most [`ahead`] (per worker count), so memory stays
//! bounded whatever the log's length.

use super::{Block, ChunkCache, NO_CHUNK, Recording, RecordingError, decode_s16};
use std::sync::{Condvar, Mutex, MutexGuard};

/// Blocks not in a chunk taken together as one unit.
const LOOSE_PER_UNIT: usize = 64;

/// Units decoded ahead of the slowest worker for `workers` workers: enough
/// for every worker to decode one while the others hand theirs on.
fn ahead(workers: usize) -> usize {
    3 * workers
}

/// One unit's blocks for one worker, their samples back to back.
#[derive(Default)]
struct Piece {
    codes: Vec<i16>,
    values: Vec<f64>,
    /// (channel, samples, scale, offset, whether codes), in file order.
    blocks: Vec<(usize, usize, f64, f64, bool)>,
}

impl Piece {
    fn clear(&mut self) {
        self.codes.clear();
        self.values.clear();
        self.blocks.clear();
    }

    /// Hands the blocks to `sink`; false when it asked to stop.
    fn hand(&self, sink: &mut impl FnMut(usize, Block<'_>) -> bool) -> bool {
        let (mut c, mut v) = (0, 0);
        for &(i, n, scale, offset, codes) in &self.blocks {
            let b = if codes {
                c += n;
                Block {
                    values: &[],
                    codes: Some(&self.codes[c - n..c]),
                    scale,
                    offset,
                }
            } else {
                v += n;
                Block {
                    values: &self.values[v - n..v],
                    codes: None,
                    scale,
                    offset,
                }
            };
            if !sink(i, b) {
                return false;
            }
        }
        true
    }
}

/// A decoded unit waiting for its workers: `pieces[w]` until worker `w`
/// takes it.
struct Slot {
    unit: usize,
    pieces: Vec<Option<Piece>>,
}

/// What the workers share (under one mutex).
struct State {
    /// The next unit nobody decodes yet.
    next: usize,
    /// Per worker, the next unit to hand to its sink.
    consumed: Vec<usize>,
    /// Decoded units, unit `u` in slot `u % slots.len()`.
    slots: Vec<Slot>,
    /// Units from here on are neither decoded nor handed on: the count, or
    /// the first unit that failed, or 0 once a sink stopped.
    limit: usize,
    /// The failure of unit `limit`.
    error: Option<RecordingError>,
    /// Emptied pieces, for reuse.
    free: Vec<Piece>,
}

/// Stops every worker when one unwinds (a panicking sink), so that the
/// others do not wait for it forever; the scope then re-raises the panic.
struct StopOnPanic<'a>(&'a Mutex<State>, &'a Condvar);

impl Drop for StopOnPanic<'_> {
    fn drop(&mut self) {
        if std::thread::panicking() {
            lock(self.0).limit = 0;
            self.1.notify_all();
        }
    }
}

fn lock(m: &Mutex<State>) -> MutexGuard<'_, State> {
    m.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

impl Recording {
    /// [`stream_blocks`](Self::stream_blocks) to several sinks at once,
    /// each on a thread of its own: channel `i` (index into `names`) goes
    /// to `sinks[i % sinks.len()]`, its blocks in the order they were
    /// written, and the chunks are decompressed by the same threads, each
    /// once. A sink returning false stops them all. Errors are those of
    /// `stream_blocks`: the first bad block in file order (its sink has
    /// had every block before it).
    pub fn stream_blocks_split<F>(
        &self,
        names: &[&str],
        sinks: Vec<F>,
    ) -> Result<(), RecordingError>
    where
        F: FnMut(usize, Block<'_>) -> bool + Send,
    {
        let n = sinks.len();
        if n <= 1 {
            return match sinks.into_iter().next() {
                Some(sink) => self.stream_blocks(names, sink),
                None => Ok(()),
            };
        }
        let (refs, topics) = self.block_refs(names)?;
        if refs.is_empty() {
            return Ok(());
        }
        // Units: the blocks of one chunk, or up to LOOSE_PER_UNIT
        // unchunked ones.
        let mut units: Vec<std::ops::Range<usize>> = Vec::new();
        let mut start = 0;
        for k in 1..=refs.len() {
            let same = k < refs.len()
                && refs[k].0.chunk == refs[start].0.chunk
                && (refs[k].0.chunk != NO_CHUNK || k - start < LOOSE_PER_UNIT);
            if !same {
                units.push(start..k);
                start = k;
            }
        }
        let mut inputs = Vec::with_capacity(n);
        for _ in 0..n {
            inputs.push(self.source.input().map_err(|source| RecordingError::Io {
                path: self.path.clone(),
                source,
            })?);
        }
        let window = ahead(n);
        let state = Mutex::new(State {
            next: 0,
            consumed: vec![0; n],
            slots: (0..window)
                .map(|_| Slot {
                    unit: usize::MAX,
                    pieces: (0..n).map(|_| None).collect(),
                })
                .collect(),
            limit: units.len(),
            error: None,
            free: Vec::new(),
        });
        let wake = Condvar::new();
        let (refs, topics, units, state, wake) = (&refs, &topics, &units, &state, &wake);
        let decode = |input: &mut super::Input<'_>,
                      cache: &mut ChunkCache,
                      unit: &std::ops::Range<usize>,
                      pieces: &mut [Piece]|
         -> Result<(), RecordingError> {
            for &(r, i) in &refs[unit.clone()] {
                // As in `stream_blocks`: blocks indexed from the summary are
                // checked here for the first time.
                let block = self.checked_block(input, cache, r, &topics[i])?;
                let p = &mut pieces[i % n];
                if block.format == "s16le" && block.codes.len().is_multiple_of(2) {
                    let (at, k) = (p.codes.len(), block.codes.len() / 2);
                    p.codes.resize(at + k, 0);
                    decode_s16(&block.codes, &mut p.codes[at..]);
                    p.blocks.push((i, k, block.scale, block.offset, true));
                } else {
                    let at = p.values.len();
                    block.values_into(&mut p.values);
                    let k = p.values.len() - at;
                    p.blocks.push((i, k, block.scale, block.offset, false));
                }
            }
            Ok(())
        };
        let decode = &decode;
        std::thread::scope(|scope| {
            for (w, (mut sink, mut input)) in sinks.into_iter().zip(inputs).enumerate() {
                scope.spawn(move || {
                    let _stop = StopOnPanic(state, wake);
                    let mut cache = ChunkCache::default();
                    let mut st = lock(state);
                    loop {
                        let c = st.consumed[w];
                        if c >= st.limit {
                            break;
                        }
                        let k = c % window;
                        if st.slots[k].unit == c
                            && let Some(p) = st.slots[k].pieces[w].take()
                        {
                            drop(st);
                            let go = p.hand(&mut sink);
                            st = lock(state);
                            st.consumed[w] = c + 1;
                            let mut p = p;
                            p.clear();
                            st.free.push(p);
                            if !go {
                                st.limit = 0;
                                st.error = None;
                            }
                            wake.notify_all();
                            continue;
                        }
                        let u = st.next;
                        let lowest = st.consumed.iter().copied().min().unwrap_or(0);
                        if u < st.limit && u < lowest + window {
                            st.next = u + 1;
                            let mut pieces: Vec<Piece> =
                                (0..n).map(|_| st.free.pop().unwrap_or_default()).collect();
                            drop(st);
                            let r = decode(&mut input, &mut cache, &units[u], &mut pieces);
                            st = lock(state);
                            match r {
                                Ok(()) => {
                                    let slot = &mut st.slots[u % window];
                                    slot.unit = u;
                                    for (s, p) in slot.pieces.iter_mut().zip(pieces) {
                                        *s = Some(p);
                                    }
                                }
                                Err(e) => {
                                    // The first failure in file order wins
                                    // (every unit before it decodes, since
                                    // every worker hands each unit on).
                                    if u < st.limit {
                                        st.limit = u;
                                        st.error = Some(e);
                                    }
                                    for mut p in pieces {
                                        p.clear();
                                        st.free.push(p);
                                    }
                                }
                            }
                            wake.notify_all();
                            continue;
                        }
                        st = wake
                            .wait(st)
                            .unwrap_or_else(std::sync::PoisonError::into_inner);
                    }
                });
            }
        });
        match lock(state).error.take() {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }
}
