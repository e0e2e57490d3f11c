//! The improvement loop: seeded reorderings of the parts, each packed greedily and kept only when
//! it uses fewer sheets (or packs the same sheets tighter), within an iteration and time budget.

use std::sync::atomic::AtomicUsize;
use std::time::Instant;

use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64;

use crate::Result;
use crate::layout::nest::{NestOrder, Nester, Outcome, SheetState};

/// Reorderings packed at once by the improvement loop.
const BATCH: usize = 2;

/// Greedy passes of `orders` (at most [`BATCH`]), on the forks side by side; a pass that needs
/// more sheets than `cap` is given up (`None`): it could not score better.
fn pack_batch(
    forks: &mut [Nester<'_>; BATCH],
    orders: &[Vec<usize>],
    n_interleave: usize,
    cap: &AtomicUsize,
) -> Result<Vec<Option<Vec<SheetState>>>> {
    let [a, b] = forks;
    match orders {
        [one] => Ok(vec![a.greedy_capped(one, n_interleave, Some(cap))?]),
        [o1, o2] => {
            let (r1, r2) = rayon::join(
                move || a.greedy_capped(o1, n_interleave, Some(cap)),
                move || b.greedy_capped(o2, n_interleave, Some(cap)),
            );
            Ok(vec![r1?, r2?])
        }
        _ => Ok(Vec::new()),
    }
}

impl Nester<'_> {
    /// Part indices by decreasing footprint, ties by index.
    pub(super) fn largest_first(&self) -> Vec<usize> {
        let mut order: Vec<usize> = (0..self.parts.len()).collect();
        order.sort_by(|&a, &b| {
            self.prepared[b]
                .footprint_mm2
                .total_cmp(&self.prepared[a].footprint_mm2)
                .then(a.cmp(&b))
        });
        order
    }

    /// The first greedy layout of `base_order`, and the number of sheets interleaved groups are
    /// spread over (0: sequential order).
    pub(super) fn first_layout(&self, base_order: &[usize]) -> Result<(Vec<SheetState>, usize)> {
        let mut n_interleave = 0;
        if self.opts.order == NestOrder::Interleave {
            // The sequential sheet count tells how many sheets the groups are spread over.
            n_interleave = self.greedy(base_order, 0)?.len().max(1);
        }
        let mut best = self.greedy(base_order, n_interleave)?;
        if n_interleave > 0 && best.len() > n_interleave {
            // Spreading over N sheets overflowed onto another: spreading over N + 1 from the start
            // uses no more sheets and keeps them balanced, which is what interleaving is for.
            let wider = self.greedy(base_order, n_interleave + 1)?;
            if wider.len() <= best.len() {
                best = wider;
                n_interleave += 1;
            }
        }
        Ok((best, n_interleave))
    }

    /// Reorders the parts starting from `base_order` and its layout `first`, keeping a reordering
    /// when it scores better, until `improve_iterations` ran, the sheets reach the lower bound,
    /// `improve_patience` tries in a row brought nothing, or the time budget since `start` is spent
    /// (checked between iterations).
    pub(super) fn improve(
        &self,
        base_order: Vec<usize>,
        first: Vec<SheetState>,
        n_interleave: usize,
        start: Instant,
        on_sheets: &dyn Fn(usize),
    ) -> Result<Outcome> {
        let mut best_order = base_order;
        let mut best = first;
        let mut best_score = self.score(&best);

        let mut rng = Pcg64::seed_from_u64(self.opts.seed);
        let mut iterations = 0;
        let mut budget_exhausted = false;
        let mut stale = 0;
        let n = self.parts.len();
        let bound = self.lower_bound();
        let mut forks = [self.fork(), self.fork()];
        // Stops by counts (the lower bound reached, or `improve_patience` tries in a row without a
        // better score) so that the result does not depend on the machine's speed.
        while iterations < self.opts.improve_iterations
            && n >= 2
            && best.len() > bound
            && stale < self.opts.improve_patience
        {
            if start.elapsed() >= self.opts.time_budget {
                budget_exhausted = true;
                break;
            }
            // A batch of reorderings of the same best, packed side by side: a fixed batch size,
            // whatever the core count, keeps the search the same on every machine.
            let k = BATCH.min(self.opts.improve_iterations - iterations);
            let orders: Vec<Vec<usize>> = (0..k)
                .map(|j| self.perturb(&best_order, &best, iterations + j == 0, &mut rng))
                .collect();
            iterations += k;
            // The cap is the best's sheet count when the batch starts, so what a pass is given up
            // on does not depend on which pass of the batch finishes first.
            let cap = AtomicUsize::new(best.len());
            let cands = pack_batch(&mut forks, &orders, n_interleave, &cap)?;
            for (order, cand) in orders.into_iter().zip(cands) {
                let Some(cand) = cand else {
                    stale += 1;
                    continue;
                };
                let s = self.score(&cand);
                if s < best_score {
                    best_score = s;
                    best = cand;
                    best_order = order;
                    stale = 0;
                    on_sheets(best.len());
                } else {
                    stale += 1;
                }
            }
        }
        Ok(Outcome {
            sheets: best,
            iterations,
            budget_exhausted,
        })
    }

    /// A perturbation of the best order. Emptying the last sheet is what saves a sheet, so most
    /// moves take a part from the last sheet to an earlier place in the order; the rest swap two
    /// parts.
    fn perturb(
        &self,
        best_order: &[usize],
        best: &[SheetState],
        first_try: bool,
        rng: &mut Pcg64,
    ) -> Vec<usize> {
        let n = self.parts.len();
        let mut order = best_order.to_vec();
        let last: Vec<usize> = best
            .last()
            .map(|s| s.placements.iter().map(|p| p.part).collect())
            .unwrap_or_default();
        if first_try && best.len() >= 2 {
            // First try: every part of the last sheet goes first, where room is plenty.
            order.retain(|q| !last.contains(q));
            let mut front = last.clone();
            front.sort_by_key(|q| best_order.iter().position(|x| x == q));
            front.extend(order);
            order = front;
        } else if best.len() >= 2 && !last.is_empty() && rng.random_range(0..4) != 0 {
            let part = last[rng.random_range(0..last.len())];
            let from = order.iter().position(|&q| q == part).unwrap_or(0);
            if from > 0 {
                let to = rng.random_range(0..from);
                let p = order.remove(from);
                order.insert(to, p);
            }
        } else {
            let i = rng.random_range(0..n);
            let j = rng.random_range(0..n);
            order.swap(i, j);
        }
        order
    }

    /// Lower is better: sheets used, then the negated sum of squared utilisations (favours emptying
    /// the last sheet).
    fn score(&self, sheets: &[SheetState]) -> (usize, f64) {
        let ua = self.usable_area();
        let sq: f64 = sheets
            .iter()
            .map(|s| {
                let a: f64 = s
                    .placements
                    .iter()
                    .map(|p| self.prepared[p.part].area_mm2)
                    .sum();
                (a / ua).powi(2)
            })
            .sum();
        (sheets.len(), -sq)
    }
}
