//! The recording on a thread of its own: the solver thread copies, at every
//! step, what the acquisition and the truth read (the watched DOFs, or,
//! under the modal method, the modal coefficients and shaft phasors from
//! which the recording thread expands most of them itself; the edges'
//! regimes, the impact count) into batches, and a second thread replays
//! them through the same [`Recording`] code. The file is bit-identical to
//! the one the solver thread writes by itself: the same computations run
//! in the same order, only elsewhere.

use super::Recording;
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
    }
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

/// The recording thread: replays every batch (`w`: the DOFs the solver
/// thread copies in Newmark steps and this thread expands in modal steps,
/// the [`Relay`]'s own); on an error it stops reading (the solver thread
/// then stops too) and keeps the message.
///
/// In modal steps the solver thread follows no DOF
/// ([`Watch::without_edge_lifts`]): the expansion of the watched DOFs at
/// every step is the modal method's largest cost after the step itself,
/// and all of it is done here. A row's value does not depend on the
/// thread or its neighbours, so the file is the same bit for bit as on
/// one thread.
fn replay<'a>(
    model: &'a Model,
    w: Watch,
    rx: Receiver<Msg<'a>>,
    back: SyncSender<Box<Batch>>,
) -> Option<(Box<Recording<'a>>, Result<(), String>)> {
    let Ok(Msg::Start(mut rec)) = rx.recv() else {
        return None;
    };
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
        let Msg::Steps(b) = msg else { continue };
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
                    return Some((rec, Err("a modal step came without its basis".into())));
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
                basis.expand_watched(&w, (&c.0, &c.1), ph, lc, out);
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
            let r = match *call {
                Call::RunIn(k, nn) => rec.run_in_state(k, nn, &s),
                Call::Step(t) => rec.state(t, &s),
            };
            if r.is_err() {
                return Some((rec, r));
            }
        }
        // the solver thread may have stopped: then the batch is dropped
        let _ = back.try_send(b);
    }
    Some((rec, Ok(())))
}

/// A [`RunObserver`] that hands the recording to a second thread.
pub(super) struct Relay<'s, 'a> {
    /// The recording until the first step, then on the other thread.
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
    thread: Option<std::thread::ScopedJoinHandle<'s, Option<ReplayEnd<'a>>>>,
    /// The recording thread's own result, once joined.
    ended: Option<ReplayEnd<'a>>,
    /// Why the recording thread ended without giving the recording back.
    lost: Option<String>,
}

type ReplayEnd<'a> = (Box<Recording<'a>>, Result<(), String>);

impl<'s, 'a: 's> Relay<'s, 'a> {
    /// Starts the recording thread in `scope`.
    pub(super) fn start(
        scope: &'s std::thread::Scope<'s, '_>,
        mut rec: Recording<'a>,
        model: &'a Model,
    ) -> Self {
        let off = crate::progress::RunMeter::new(crate::progress::ProgressMode::Off, 0.0, 0.0, 1.0);
        let progress = std::mem::replace(&mut rec.progress, off);
        let dofs = copied_dofs(&rec, model);
        let (tx, rx) = sync_channel(BATCHES_IN_FLIGHT);
        let (back_tx, back) = sync_channel(BATCHES_IN_FLIGHT + 1);
        let thread = std::thread::Builder::new()
            .name("rotordaq-record".into())
            .spawn_scoped(scope, {
                // what the replay writes is what this side copies
                let copied = dofs.clone();
                move || replay(model, copied, rx, back_tx)
            });
        let (rec, tx, thread) = match thread {
            Ok(h) => (Some(Box::new(rec)), Some(tx), Some(h)),
            // no thread to be had: record on this one (see `finish`)
            Err(_) => (Some(Box::new(rec)), None, None),
        };
        Self {
            rec,
            progress,
            dofs,
            tx,
            back,
            batch: Box::default(),
            impacts_sent: 0,
            basis: None,
            last_modal: None,
            thread,
            ended: None,
            lost: None,
        }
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
        // a returned batch keeps its capacity; a new one takes this one's
        let mut next = match self.back.try_recv() {
            Ok(b) => b,
            Err(_) => Box::new(self.batch.empty_like()),
        };
        next.clear();
        let full = std::mem::replace(&mut self.batch, next);
        self.send(Msg::Steps(full))
    }

    fn send(&mut self, msg: Msg<'a>) -> Result<(), String> {
        let sent = self.tx.as_ref().map(|tx| tx.send(msg).is_ok());
        if sent == Some(false) {
            // the recording thread stopped on an error: report it
            self.join();
            return Err(match (&self.ended, &self.lost) {
                (Some((_, Err(e))), _) | (_, Some(e)) => e.clone(),
                _ => "the recording thread stopped".into(),
            });
        }
        Ok(())
    }

    fn join(&mut self) {
        self.tx = None;
        if let Some(h) = self.thread.take() {
            match h.join() {
                Ok(end) => self.ended = end,
                Err(p) => {
                    self.lost = Some(format!(
                        "the recording thread failed: {}",
                        crate::panic_text(p.as_ref())
                    ))
                }
            }
        }
    }

    /// Waits for the recording thread; gives the recording back with the
    /// first error it met (the run's output is then incomplete).
    pub(super) fn finish(mut self) -> Result<(Recording<'a>, Result<(), String>), String> {
        let sent = self.flush();
        self.join();
        if let Some(rec) = self.rec.take() {
            // never started (no step), or no thread
            let mut rec = *rec;
            rec.progress = self.progress;
            return Ok((rec, sent));
        }
        match self.ended.take() {
            Some((rec, r)) => {
                let mut rec = *rec;
                rec.progress = self.progress;
                Ok((rec, r.and(sent)))
            }
            None => Err(self
                .lost
                .take()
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
