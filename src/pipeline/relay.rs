//! The recording on a thread of its own: the solver thread copies, at every
//! step, what the acquisition and the truth read (the watched DOFs, or,
//! under the modal method, the modal coefficients and shaft phasors from
//! which the recording thread expands most of them itself; the edges'
//! regimes, the impact count) into batches, and a second thread replays
//! them through the same [`Recording`] code. With three threads the
//! second one runs the acquisition only ([`AcquireSink`]) and hands a
//! third the blocks and the truth's displacements ([`RecordSink`]: truth
//! decimator, writer). The file is bit-identical to the one the solver
//! thread writes by itself: the same computations run in the same order,
//! only elsewhere.

use super::{Drained, Recording};
use crate::daq::Acquisition;
use crate::model::{Model, Regime};
use crate::solver::transient::RunObserver;
use crate::solver::{ImpactEvent, Integrator, ModalBasis, Watch};
use std::sync::Arc;
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};

/// What [`Recording`] reads of a run's state.
pub(super) trait StateView {
    /// Displacements (the watched DOFs are current).
    fn u(&self) -> &[f64];
    /// Velocities (the watched DOFs are current).
    fn v(&self) -> &[f64];
    /// Accelerations (the watched DOFs are current).
    fn a(&self) -> &[f64];
    /// Contact regime of each edge.
    fn regimes(&self) -> &[Regime];
    /// Every impact so far.
    fn impacts(&self) -> &[ImpactEvent];
    /// Lift of each edge, m.
    fn lifts(&self) -> Vec<f64>;
}

impl StateView for Integrator<'_> {
    fn u(&self) -> &[f64] {
        &self.u
    }
    fn v(&self) -> &[f64] {
        &self.v
    }
    fn a(&self) -> &[f64] {
        &self.a
    }
    fn regimes(&self) -> &[Regime] {
        Integrator::regimes(self)
    }
    fn impacts(&self) -> &[ImpactEvent] {
        &self.impacts
    }
    fn lifts(&self) -> Vec<f64> {
        Integrator::lifts(self)
    }
}

/// Steps per batch sent to the recording thread.
const BATCH_STEPS: usize = 1024;
/// Batches in flight (bounds the memory and how far the solver runs ahead).
const BATCHES_IN_FLIGHT: usize = 4;

/// Which observer call a copied step replays.
#[derive(Clone, Copy)]
enum Call {
    /// `run_in_step(k, n)`.
    RunIn(u64, u64),
    /// `step(t)`.
    Step(f64),
}

/// How a step is copied.
#[derive(Clone, Copy, PartialEq)]
enum Kind {
    /// The watched values (Newmark: `u`, `v`, `a` are current).
    Values,
    /// The modal coefficients and the phasors; the recording thread
    /// expands the watched DOFs.
    Modal,
    /// A plain modal step after a copied one: the phasors only; the
    /// recording thread advances the coefficients it
    /// holds by `e^{lambda dt}` itself, as the step did.
    Plain,
}

/// Copied steps.
#[derive(Default)]
struct Batch {
    calls: Vec<Call>,
    /// Per step: how it is copied.
    kinds: Vec<Kind>,
    /// Per [`Kind::Values`] step: the watched `u`, then `v`, then `a`.
    values: Vec<f64>,
    /// Per [`Kind::Modal`] step: the coefficients' real parts, then their
    /// imaginary parts (`m` each).
    coefficients: Vec<f64>,
    /// Per `Modal` or `Plain` step: every shaft's phasor.
    phasors: Vec<(f64, f64)>,
    /// Shafts (phasors per modal step).
    shafts: usize,
    /// The basis of the modal steps from the step at this index on (sent
    /// when it changes).
    bases: Vec<(usize, Arc<ModalBasis>)>,
    /// Per step: every edge's regime.
    regimes: Vec<Regime>,
    /// Per step: the number of impacts so far.
    impacts_len: Vec<usize>,
    /// The impacts these steps added.
    impacts: Vec<ImpactEvent>,
    /// Every DOF of the first step (an observer's first state has them all).
    full: Option<[Vec<f64>; 3]>,
    /// The acquisition's drains these steps made ([`AcquireSink`]).
    drained: Vec<Drained>,
}

impl Batch {
    /// An empty batch with room for what this one holds.
    fn empty_like(&self) -> Self {
        Self {
            calls: Vec::with_capacity(self.calls.len()),
            kinds: Vec::with_capacity(self.kinds.len()),
            values: Vec::with_capacity(self.values.len()),
            coefficients: Vec::with_capacity(self.coefficients.len()),
            phasors: Vec::with_capacity(self.phasors.len()),
            bases: Vec::new(),
            shafts: 0,
            regimes: Vec::with_capacity(self.regimes.len()),
            impacts_len: Vec::with_capacity(self.impacts_len.len()),
            impacts: Vec::new(),
            full: None,
            drained: Vec::new(),
        }
    }

    fn clear(&mut self) {
        self.calls.clear();
        self.kinds.clear();
        self.values.clear();
        self.coefficients.clear();
        self.phasors.clear();
        self.bases.clear();
        self.regimes.clear();
        self.impacts_len.clear();
        self.impacts.clear();
        self.full = None;
        self.drained.clear();
    }
}

/// The batch in `slot`, replaced by an empty one: a batch the replay
/// returned on `back` (it keeps its capacity), else a new one with this
/// one's.
fn take_batch(slot: &mut Box<Batch>, back: &Receiver<Box<Batch>>) -> Box<Batch> {
    let mut next = match back.try_recv() {
        Ok(b) => b,
        Err(_) => Box::new(slot.empty_like()),
    };
    next.clear();
    std::mem::replace(slot, next)
}

enum Msg<'a> {
    Start(Box<Recording<'a>>),
    Steps(Box<Batch>),
}

/// The state as the recording thread rebuilds it.
struct Replay<'a> {
    model: &'a Model,
    u: Vec<f64>,
    v: Vec<f64>,
    a: Vec<f64>,
    regimes: Vec<Regime>,
    impacts: Vec<ImpactEvent>,
}

impl StateView for Replay<'_> {
    fn u(&self) -> &[f64] {
        &self.u
    }
    fn v(&self) -> &[f64] {
        &self.v
    }
    fn a(&self) -> &[f64] {
        &self.a
    }
    fn regimes(&self) -> &[Regime] {
        &self.regimes
    }
    fn impacts(&self) -> &[ImpactEvent] {
        &self.impacts
    }
    fn lifts(&self) -> Vec<f64> {
        self.model.edge_lifts(&self.u)
    }
}

/// The watched DOFs of a recording, with the displacements the edge lifts
/// read (`StateView::lifts` of the replay computes them).
fn copied_dofs(rec: &Recording, model: &Model) -> Watch {
    rec.watch().with_edge_lifts(model)
}

/// The displacements the recording reads besides the acquisition's: the
/// truth's DOFs and the edge lifts' (what the acquisition thread hands the
/// recording thread, [`AcquireSink`]).
fn recorded_dofs(rec: &Recording, model: &Model) -> Watch {
    Watch {
        u: rec.truth_dofs(),
        ..Watch::default()
    }
    .with_edge_lifts(model)
}

/// What a replay does with the steps it rebuilds.
trait Sink<'a> {
    /// The recording arrives (before the first step).
    fn start(&mut self, rec: Box<Recording<'a>>) -> Result<(), String>;
    /// A batch is about to be replayed.
    fn batch(&mut self, _b: &mut Batch) {}
    /// One rebuilt step.
    fn step(&mut self, call: Call, s: &Replay) -> Result<(), String>;
}

/// The last stage: the [`Recording`] itself (the truth and the writer, and
/// the acquisition too unless it runs on a thread of its own).
struct RecordSink<'a> {
    rec: Option<Box<Recording<'a>>>,
}

impl<'a> Sink<'a> for RecordSink<'a> {
    fn start(&mut self, rec: Box<Recording<'a>>) -> Result<(), String> {
        self.rec = Some(rec);
        Ok(())
    }
    fn batch(&mut self, b: &mut Batch) {
        if let Some(q) = self.rec.as_mut().and_then(|r| r.drained.as_mut()) {
            q.extend(b.drained.drain(..));
        }
    }
    fn step(&mut self, call: Call, s: &Replay) -> Result<(), String> {
        let Some(rec) = self.rec.as_mut() else {
            return Err("a step came before the recording".into());
        };
        match call {
            Call::RunIn(k, nn) => rec.run_in_state(k, nn, s),
            Call::Step(t) => rec.state(t, s),
        }
    }
}

/// The middle stage of three: the acquisition, on a thread of its own. It
/// pushes every step through its copy of the [`Acquisition`], drains it
/// where the recording would have (every 256 steps), and hands the
/// recording thread the drained blocks and the displacements the truth and
/// the contacts read ([`recorded_dofs`]) as [`Kind::Values`] steps.
struct AcquireSink<'a> {
    acq: Option<Acquisition>,
    acquire: bool,
    /// The recording's step count.
    steps: u64,
    dofs: Watch,
    out: Box<Batch>,
    impacts_sent: usize,
    tx: SyncSender<Msg<'a>>,
    back: Receiver<Box<Batch>>,
}

impl<'a> AcquireSink<'a> {
    fn forward(&mut self, msg: Msg<'a>) -> Result<(), String> {
        self.tx
            .send(msg)
            .map_err(|_| "the recording thread stopped".to_string())
    }

    /// Sends the steps collected so far.
    fn flush(&mut self) -> Result<(), String> {
        if self.out.calls.is_empty() && self.out.drained.is_empty() {
            return Ok(());
        }
        let full = take_batch(&mut self.out, &self.back);
        self.forward(Msg::Steps(full))
    }
}

impl<'a> Sink<'a> for AcquireSink<'a> {
    fn start(&mut self, mut rec: Box<Recording<'a>>) -> Result<(), String> {
        self.acq = Some(rec.acq.clone());
        self.acquire = rec.acquire;
        self.steps = rec.steps;
        rec.drained = Some(Default::default());
        self.forward(Msg::Start(rec))
    }
    fn step(&mut self, call: Call, s: &Replay) -> Result<(), String> {
        let Some(acq) = self.acq.as_mut() else {
            return Err("a step came before the recording".into());
        };
        // what `Recording::run_in_state` and `Recording::state` do with it
        match call {
            Call::RunIn(k, n) => {
                if self.acquire {
                    acq.push_run_in(k, n, &s.u, &s.v, &s.a);
                }
            }
            Call::Step(t) => {
                if self.acquire {
                    acq.push(t, &s.u, &s.v, &s.a);
                }
                self.steps += 1;
                if self.steps.is_multiple_of(256) {
                    self.out.drained.push(acq.drain());
                }
            }
        }
        let b = &mut self.out;
        b.calls.push(call);
        b.kinds.push(Kind::Values);
        b.values.extend(self.dofs.u.iter().map(|&d| s.u[d]));
        b.regimes.extend_from_slice(&s.regimes);
        b.impacts_len.push(s.impacts.len());
        if s.impacts.len() > self.impacts_sent {
            b.impacts.extend_from_slice(&s.impacts[self.impacts_sent..]);
            self.impacts_sent = s.impacts.len();
        }
        if b.calls.len() >= BATCH_STEPS {
            self.flush()?;
        }
        Ok(())
    }
}

/// A replay thread: rebuilds every step of every batch (`w`: the DOFs its
/// sender copies in [`Kind::Values`] steps and this thread expands in
/// modal steps) and hands it to `sink`; on an error it stops reading (its
/// sender then stops too) and returns the message.
///
/// In modal steps the solver thread follows no DOF
/// ([`Watch::without_edge_lifts`]): the expansion of the watched DOFs at
/// every step is the modal method's largest cost after the step itself,
/// and all of it is done here. A row's value does not depend on the
/// thread or its neighbours, so the file is the same bit for bit as on
/// one thread.
fn replay<'a>(
    model: &'a Model,
    w: &Watch,
    rx: Receiver<Msg<'a>>,
    back: SyncSender<Box<Batch>>,
    sink: &mut impl Sink<'a>,
) -> Result<(), String> {
    let n = model.ndof;
    let mut s = Replay {
        model,
        u: vec![0.0; n],
        v: vec![0.0; n],
        a: vec![0.0; n],
        regimes: Vec::new(),
        impacts: Vec::new(),
    };
    let ne = model.edges.len();
    let width = w.u.len() + w.v.len() + w.a.len();
    let mut basis: Option<Arc<ModalBasis>> = None;
    // the coefficients of the last modal step, scratch, `lambda c`
    let (mut c, mut t, mut lc) = Default::default();
    for msg in rx {
        let mut b = match msg {
            Msg::Start(rec) => {
                sink.start(rec)?;
                continue;
            }
            Msg::Steps(b) => b,
        };
        sink.batch(&mut b);
        if let Some([u, v, a]) = &b.full {
            s.u.copy_from_slice(u);
            s.v.copy_from_slice(v);
            s.a.copy_from_slice(a);
        }
        let mut added = b.impacts.iter();
        let mut bases = b.bases.iter().peekable();
        let (mut at_values, mut at_coefficients, mut at_modal) = (0, 0, 0);
        for (i, call) in b.calls.iter().enumerate() {
            if b.kinds[i] != Kind::Values {
                if let Some((_, next)) = bases.next_if(|(from, _)| *from == i) {
                    c = (vec![0.0; next.m], vec![0.0; next.m]);
                    t = c.clone();
                    lc = c.clone();
                    basis = Some(next.clone());
                }
                let Some(basis) = basis.as_deref() else {
                    return Err("a modal step came without its basis".into());
                };
                let m = basis.m;
                if b.kinds[i] == Kind::Modal {
                    let x = &b.coefficients[at_coefficients..at_coefficients + 2 * m];
                    c.0.copy_from_slice(&x[..m]);
                    c.1.copy_from_slice(&x[m..]);
                    at_coefficients += 2 * m;
                } else {
                    basis.advance((&c.0, &c.1), (&mut t.0, &mut t.1));
                    std::mem::swap(&mut c, &mut t);
                }
                let ph = &b.phasors[b.shafts * at_modal..b.shafts * (at_modal + 1)];
                at_modal += 1;
                let lc = (&mut lc.0[..], &mut lc.1[..]);
                let out = (&mut s.u[..], &mut s.v[..], &mut s.a[..]);
                basis.expand_watched(w, (&c.0, &c.1), ph, lc, out);
            } else {
                let mut x = b.values[at_values..at_values + width].iter();
                at_values += width;
                for (dofs, out) in [(&w.u, &mut s.u), (&w.v, &mut s.v), (&w.a, &mut s.a)] {
                    for (&d, &val) in dofs.iter().zip(&mut x) {
                        out[d] = val;
                    }
                }
            }
            s.regimes.clear();
            s.regimes
                .extend_from_slice(&b.regimes[i * ne..(i + 1) * ne]);
            while s.impacts.len() < b.impacts_len[i] {
                match added.next() {
                    Some(ev) => s.impacts.push(*ev),
                    None => break,
                }
            }
            sink.step(*call, &s)?;
        }
        // the sender may have stopped: then the batch is dropped
        let _ = back.try_send(b);
    }
    Ok(())
}

/// A [`RunObserver`] that hands the recording to two more threads: the
/// acquisition ([`AcquireSink`]), then the truth and the writer
/// ([`RecordSink`]).
pub(super) struct Relay<'s, 'a> {
    /// The recording until the first step, then on the other threads.
    rec: Option<Box<Recording<'a>>>,
    progress: crate::progress::RunMeter,
    dofs: Watch,
    tx: Option<SyncSender<Msg<'a>>>,
    back: Receiver<Box<Batch>>,
    batch: Box<Batch>,
    impacts_sent: usize,
    /// The basis last sent with a modal step.
    basis: Option<Arc<ModalBasis>>,
    /// The step count of the last step copied as modal.
    last_modal: Option<u64>,
    threads: Option<Threads<'s, 'a>>,
    /// The threads' results, once joined.
    ended: Option<Ended<'a>>,
}

/// The recording thread's handle, and the acquisition thread's if the
/// acquisition has one of its own.
struct Threads<'s, 'a> {
    acquire: Option<std::thread::ScopedJoinHandle<'s, AcquireEnd>>,
    record: std::thread::ScopedJoinHandle<'s, RecordEnd<'a>>,
}

type AcquireEnd = (Option<Acquisition>, Result<(), String>);
type RecordEnd<'a> = (Option<Box<Recording<'a>>>, Result<(), String>);

/// What the joined threads gave back: the recording, the acquisition, and
/// the first error (the recording thread's before the acquisition's, whose
/// own is then only that the recording thread stopped).
struct Ended<'a> {
    rec: Option<Box<Recording<'a>>>,
    acq: Option<Acquisition>,
    error: Option<String>,
}

impl<'s, 'a: 's> Relay<'s, 'a> {
    /// Starts the recording thread in `scope`, and with `acquire_thread`
    /// the acquisition thread before it (none if a thread cannot be had:
    /// the recording then runs on the solver thread).
    pub(super) fn start(
        scope: &'s std::thread::Scope<'s, '_>,
        mut rec: Recording<'a>,
        model: &'a Model,
        acquire_thread: bool,
    ) -> Self {
        let off = crate::progress::RunMeter::new(crate::progress::ProgressMode::Off, 0.0, 0.0, 1.0);
        let progress = std::mem::replace(&mut rec.progress, off);
        let dofs = copied_dofs(&rec, model);
        let (tx, rx) = sync_channel(BATCHES_IN_FLIGHT);
        let (back_tx, back) = sync_channel(BATCHES_IN_FLIGHT + 1);
        let threads = if acquire_thread {
            Self::spawn_three(scope, model, &rec, &dofs, rx, back_tx)
        } else {
            // the recording thread replays the solver's batches itself
            Self::spawn_record(scope, model, dofs.clone(), rx, back_tx).map(|record| Threads {
                acquire: None,
                record,
            })
        };
        Self {
            rec: Some(Box::new(rec)),
            progress,
            dofs,
            tx: threads.is_some().then_some(tx),
            back,
            batch: Box::default(),
            impacts_sent: 0,
            basis: None,
            last_modal: None,
            threads,
            ended: None,
        }
    }

    /// The recording thread, replaying the batches of `rx` (the DOFs `w`)
    /// through the [`Recording`] ([`RecordSink`]).
    fn spawn_record(
        scope: &'s std::thread::Scope<'s, '_>,
        model: &'a Model,
        w: Watch,
        rx: Receiver<Msg<'a>>,
        back: SyncSender<Box<Batch>>,
    ) -> Option<std::thread::ScopedJoinHandle<'s, RecordEnd<'a>>> {
        std::thread::Builder::new()
            .name("rotordaq-record".into())
            .spawn_scoped(scope, move || {
                let mut sink = RecordSink { rec: None };
                let r = replay(model, &w, rx, back, &mut sink);
                (sink.rec, r)
            })
            .ok()
    }

    /// The acquisition thread replaying the solver's batches (`rx`, the
    /// DOFs `dofs`) and the recording thread replaying the acquisition's.
    fn spawn_three(
        scope: &'s std::thread::Scope<'s, '_>,
        model: &'a Model,
        rec: &Recording<'a>,
        dofs: &Watch,
        rx: Receiver<Msg<'a>>,
        back_tx: SyncSender<Box<Batch>>,
    ) -> Option<Threads<'s, 'a>> {
        let recorded = recorded_dofs(rec, model);
        let (tx3, rx3) = sync_channel(BATCHES_IN_FLIGHT);
        let (back3_tx, back3) = sync_channel(BATCHES_IN_FLIGHT + 1);
        let record = Self::spawn_record(scope, model, recorded.clone(), rx3, back3_tx)?;
        // without it the recording thread ends at once (no sender left)
        let acquire = std::thread::Builder::new()
            .name("rotordaq-acquire".into())
            .spawn_scoped(scope, {
                // what the replay writes is what this side copies
                let copied = dofs.clone();
                move || {
                    let mut sink = AcquireSink {
                        acq: None,
                        acquire: false,
                        steps: 0,
                        dofs: recorded,
                        out: Box::default(),
                        impacts_sent: 0,
                        tx: tx3,
                        back: back3,
                    };
                    let r =
                        replay(model, &copied, rx, back_tx, &mut sink).and_then(|()| sink.flush());
                    (sink.acq.take(), r)
                }
            })
            .ok()?;
        Some(Threads {
            acquire: Some(acquire),
            record,
        })
    }

    /// Copies one step; sends the batch when full.
    fn copy(&mut self, call: Call, it: &Integrator) -> Result<(), String> {
        if self.tx.is_none() {
            // recording on this thread (no second one)
            let rec = self.rec.as_mut().expect("kept without a thread");
            return match call {
                Call::RunIn(k, n) => rec.run_in_state(k, n, it),
                Call::Step(t) => rec.state(t, it),
            };
        }
        if let Some(rec) = self.rec.take() {
            self.batch.full = Some([it.u.clone(), it.v.clone(), it.a.clone()]);
            self.send(Msg::Start(rec))?;
        }
        let b = &mut self.batch;
        b.calls.push(call);
        match it.modal_state() {
            // the recording thread expands the watched DOFs
            Some(ms) => {
                let same = self
                    .basis
                    .as_ref()
                    .is_some_and(|p| Arc::ptr_eq(p, ms.basis));
                let plain = ms.plain && same && self.last_modal == ms.step.checked_sub(1);
                b.kinds.push(if plain { Kind::Plain } else { Kind::Modal });
                if !same {
                    self.basis = Some(ms.basis.clone());
                    b.bases.push((b.calls.len() - 1, ms.basis.clone()));
                }
                if !plain {
                    b.coefficients.extend_from_slice(ms.c_re);
                    b.coefficients.extend_from_slice(ms.c_im);
                }
                self.last_modal = Some(ms.step);
                b.shafts = ms.ph.len();
                b.phasors.extend_from_slice(ms.ph);
            }
            None => {
                self.last_modal = None;
                b.kinds.push(Kind::Values);
                b.values.extend(self.dofs.u.iter().map(|&d| it.u[d]));
                b.values.extend(self.dofs.v.iter().map(|&d| it.v[d]));
                b.values.extend(self.dofs.a.iter().map(|&d| it.a[d]));
            }
        }
        b.regimes.extend_from_slice(it.regimes());
        b.impacts_len.push(it.impacts.len());
        if it.impacts.len() > self.impacts_sent {
            b.impacts
                .extend_from_slice(&it.impacts[self.impacts_sent..]);
            self.impacts_sent = it.impacts.len();
        }
        if b.calls.len() >= BATCH_STEPS {
            self.flush()?;
        }
        Ok(())
    }

    fn flush(&mut self) -> Result<(), String> {
        if self.batch.calls.is_empty() && self.batch.full.is_none() {
            return Ok(());
        }
        let full = take_batch(&mut self.batch, &self.back);
        self.send(Msg::Steps(full))
    }

    fn send(&mut self, msg: Msg<'a>) -> Result<(), String> {
        let sent = self.tx.as_ref().map(|tx| tx.send(msg).is_ok());
        if sent == Some(false) {
            // a thread stopped on an error: report it
            self.join();
            return Err(self
                .ended
                .as_ref()
                .and_then(|e| e.error.clone())
                .unwrap_or_else(|| "the recording thread stopped".into()));
        }
        Ok(())
    }

    fn join(&mut self) {
        self.tx = None;
        let Some(th) = self.threads.take() else {
            return;
        };
        let failed = |what: &str, p: Box<dyn std::any::Any + Send>| {
            format!(
                "the {what} thread failed: {}",
                crate::panic_text(p.as_ref())
            )
        };
        // the acquisition thread ends first (its input is closed), then the
        // recording thread (the acquisition's output is)
        let (acq, acq_err) = match th.acquire.map(|h| h.join()) {
            None => (None, None),
            Some(Ok((acq, r))) => (acq, r.err()),
            Some(Err(p)) => (None, Some(failed("acquisition", p))),
        };
        let (rec, rec_err) = match th.record.join() {
            Ok((rec, r)) => (rec, r.err()),
            Err(p) => (None, Some(failed("recording", p))),
        };
        self.ended = Some(Ended {
            rec,
            acq,
            error: rec_err.or(acq_err),
        });
    }

    /// Waits for the threads; gives the recording back (with the
    /// acquisition's final state) and the first error they met (the run's
    /// output is then incomplete).
    pub(super) fn finish(mut self) -> Result<(Recording<'a>, Result<(), String>), String> {
        let sent = self.flush();
        self.join();
        if let Some(rec) = self.rec.take() {
            // never started (no step), or no threads
            let mut rec = *rec;
            rec.progress = self.progress;
            return Ok((rec, sent));
        }
        match self.ended.take() {
            // the acquisition comes back from its own thread, if it had one
            Some(Ended {
                rec: Some(rec),
                acq,
                error,
            }) if acq.is_some() || rec.drained.is_none() => {
                let mut rec = *rec;
                if let Some(acq) = acq {
                    rec.acq = acq;
                }
                rec.drained = None;
                rec.progress = self.progress;
                Ok((rec, error.map_or(Ok(()), Err).and(sent)))
            }
            other => Err(other
                .and_then(|e| e.error)
                .unwrap_or_else(|| "the recording thread stopped".into())),
        }
    }
}

impl<'s, 'a: 's> RunObserver for Relay<'s, 'a> {
    fn progress(&mut self, done: u64, _total: u64, run_in: bool) {
        self.progress.update(done, run_in);
    }
    /// Two threads or more were asked for.
    fn prebuild_bases(&self) -> bool {
        true
    }
    fn dofs(&self) -> Option<Watch> {
        // without a second thread the recording reads `u`, `v`, `a` here;
        // with one, that thread expands modal steps itself
        Some(match self.tx {
            Some(_) => Watch {
                without_edge_lifts: true,
                ..Watch::default()
            },
            None => self.dofs.clone(),
        })
    }
    fn run_in_from(&self, n: u64) -> Option<u64> {
        self.rec.as_ref().and_then(|r| r.run_in_from(n))
    }
    fn run_in_step(&mut self, k: u64, n: u64, it: &Integrator) -> Result<(), String> {
        self.copy(Call::RunIn(k, n), it)
    }
    fn step(&mut self, t: f64, it: &Integrator) -> Result<(), String> {
        self.copy(Call::Step(t), it)
    }
}
