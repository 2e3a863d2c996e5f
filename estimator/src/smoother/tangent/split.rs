//! [`run_split`]: the tangent recursion with its directions carried by two threads, and the
//! relay that joins the halves' blocks back into those of one run. Only the threading is here;
//! each half is an ordinary [`Tangent`] run over its columns.

use telemark_models::Model;

use super::{Tangent, TangentVisitor, directions};
use crate::smoother::{Estimate, Problem, SmootherError};

/// Fewer directions than this are not split: each half evaluates the model's second
/// derivatives again, which does not shrink with the directions, and the halves' blocks are
/// copied and joined. Measured: a simulated camp of jumps (about 20 directions) runs no faster
/// split; a BROAD trial with `imu_9d` (32 directions) 1.3× faster.
pub(crate) const SPLIT_MIN_DIRECTIONS: usize = 24;
/// Visits sent from a half to the merging thread at a time. At 256, the chunks in flight (up
/// to six a half) held 24 MB of `imu_9d_nav`'s peak on a BROAD trial; at 64 the pass takes
/// the same time.
const CHUNK: usize = 64;

/// Which [`TangentVisitor`] method a visit is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum VisitKind {
    Innovation,
    ForwardDone,
    Smoothed,
}

/// Visits of one half, handed over together: per visit its kind, sample and the lengths of
/// its two blocks, whose entries follow one another in `data`. The merging thread hands each
/// chunk back, so that after the first few the pass allocates nothing per sample.
#[derive(Default)]
struct Chunk {
    visits: Vec<(VisitKind, usize, usize, usize)>,
    data: Vec<f64>,
}

/// Sends the visits of one half in chunks, reusing those the merging thread hands back.
struct Relay {
    chunk: Chunk,
    to: std::sync::mpsc::SyncSender<Chunk>,
    spare: std::sync::mpsc::Receiver<Chunk>,
}

impl Relay {
    fn push(&mut self, kind: VisitKind, k: usize, first: &[f64], second: &[f64]) {
        self.chunk.visits.push((kind, k, first.len(), second.len()));
        self.chunk.data.extend_from_slice(first);
        self.chunk.data.extend_from_slice(second);
        if self.chunk.visits.len() == CHUNK {
            self.flush();
        }
    }

    /// A merging thread that has stopped (the other half failed) receives nothing more.
    fn flush(&mut self) {
        let next = self.spare.try_recv().unwrap_or_default();
        let _ = self.to.send(std::mem::replace(&mut self.chunk, next));
    }
}

impl TangentVisitor for Relay {
    fn innovation(&mut self, k: usize, dnu: &[f64], ds: &[f64]) {
        self.push(VisitKind::Innovation, k, dnu, ds);
    }

    fn forward_done(&mut self) {
        self.push(VisitKind::ForwardDone, 0, &[], &[]);
    }

    fn smoothed(&mut self, k: usize, dxs: &[f64], dres: &[f64]) {
        self.push(VisitKind::Smoothed, k, dxs, dres);
    }
}

/// `out` = the rows of `a` (`wa` columns each) followed column-wise by those of `b` (`wb`).
fn join_columns(a: &[f64], b: &[f64], wa: usize, wb: usize, out: &mut Vec<f64>) {
    out.clear();
    for (ra, rb) in a.chunks_exact(wa).zip(b.chunks_exact(wb)) {
        out.extend_from_slice(ra);
        out.extend_from_slice(rb);
    }
}

/// As [`Tangent::run`], with the directions split between two threads, each with its own
/// workspace of `halves`, and their blocks joined on this thread for `visit`, in the order
/// [`Tangent::run`] visits them. The directions are independent in the recursion, so the
/// joined blocks are those of one run, to the bit. With fewer than `split_from` directions,
/// or on a thread of a rayon pool (a batch, whose other recordings keep the cores busy), it
/// is one run.
pub(crate) fn run_split<M: Model + ?Sized>(
    halves: &mut [Tangent; 2],
    split_from: usize,
    model: &M,
    pr: &Problem,
    est: &Estimate,
    backward: bool,
    visit: &mut dyn TangentVisitor,
) -> Result<(), SmootherError> {
    let nt = directions(model, pr);
    if nt < split_from.max(2) || rayon::current_thread_index().is_some() {
        return halves[0].run(model, pr, est, backward, visit);
    }
    let mid = nt / 2;
    let (wa, wb) = (mid, nt - mid);
    let [first, second] = halves;
    std::thread::scope(|scope| {
        let (to_a, from_a) = std::sync::mpsc::sync_channel::<Chunk>(4);
        let (to_b, from_b) = std::sync::mpsc::sync_channel::<Chunk>(4);
        let (back_a, spare_a) = std::sync::mpsc::channel::<Chunk>();
        let (back_b, spare_b) = std::sync::mpsc::channel::<Chunk>();
        let handles: Vec<_> = [
            (first, 0..mid, to_a, spare_a),
            (second, mid..nt, to_b, spare_b),
        ]
        .into_iter()
        .map(|(tangent, columns, to, spare)| {
            scope.spawn(move || {
                let mut relay = Relay {
                    chunk: Chunk::default(),
                    to,
                    spare,
                };
                let result = tangent.run_columns(model, pr, est, backward, columns, &mut relay);
                relay.flush();
                result
            })
        })
        .collect();
        let (mut block, mut second_block) = (Vec::new(), Vec::new());
        while let (Ok(mut chunk_a), Ok(mut chunk_b)) = (from_a.recv(), from_b.recv()) {
            let (mut at_a, mut at_b) = (0, 0);
            for (&(kind, k, a0, a1), &(kind_b, k_b, b0, b1)) in
                chunk_a.visits.iter().zip(&chunk_b.visits)
            {
                debug_assert!(
                    kind == kind_b && k == k_b,
                    "both halves visit the same samples in the same order"
                );
                let (a, b) = (&chunk_a.data[at_a..], &chunk_b.data[at_b..]);
                join_columns(&a[..a0], &b[..b0], wa, wb, &mut block);
                join_columns(&a[a0..a0 + a1], &b[b0..b0 + b1], wa, wb, &mut second_block);
                (at_a, at_b) = (at_a + a0 + a1, at_b + b0 + b1);
                match kind {
                    VisitKind::Innovation => visit.innovation(k, &block, &second_block),
                    VisitKind::ForwardDone => visit.forward_done(),
                    VisitKind::Smoothed => visit.smoothed(k, &block, &second_block),
                }
            }
            for (chunk, back) in [(&mut chunk_a, &back_a), (&mut chunk_b, &back_b)] {
                chunk.visits.clear();
                chunk.data.clear();
                let _ = back.send(std::mem::take(chunk));
            }
        }
        drop((from_a, from_b));
        handles
            .into_iter()
            .try_for_each(|h| h.join().expect("a tangent half does not panic"))
    })
}
