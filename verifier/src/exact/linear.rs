//! Exact sparse solution of `x = A x + b` for a substochastic `A` whose chain leaves the
//! system almost surely (so `I - A` is invertible), by *state elimination*: a state is removed
//! by substituting its equation into those of its predecessors, which then jump straight to
//! its successors; back-substitution in reverse order gives every value. All entries stay
//! nonnegative (there is no cancellation).
//!
//! The elimination order is greedy Markowitz: the next state is the one whose
//! (predecessors × successors) product, the fill-in its removal can create, is smallest (ties by
//! index, so the order is deterministic). States without predecessors cost nothing, so chains
//! and the acyclic parts between strongly connected components are removed without any fill;
//! within a grid-like component the order approximates minimum degree.

use super::fast;
use super::rational::{bits, Rational};
use super::{Budget, ExactError};
use num_traits::{One, Zero};
use std::cmp::Reverse;
use std::collections::BinaryHeap;

/// One equation `x_i = diag x_i + Σ_j a_ij x_j + b`.
#[derive(Debug, Clone, Default)]
pub struct Row {
    /// The coefficient of the row's own unknown.
    pub diag: Rational,
    /// Off-diagonal coefficients `(j, a_ij)`, sorted by `j`, without duplicates or zeros.
    pub entries: Vec<(u32, Rational)>,
    /// The constant term.
    pub b: Rational,
}

/// The column index both eliminations keep: `cols[j]` lists the rows that (once) had an entry
/// in column `j` (stale ones, of eliminated rows, are skipped when read); `col_count[j]` counts
/// the live ones. `rows` yields each row's column indices, all `< n` (checked by the callers).
#[expect(clippy::indexing_slicing, reason = "column indices are checked to be below n by the callers")]
fn column_index<R: Iterator<Item = u32>>(rows: impl Iterator<Item = R>, n: usize) -> (Vec<Vec<u32>>, Vec<u64>) {
    let mut cols: Vec<Vec<u32>> = vec![Vec::new(); n];
    let mut col_count = vec![0u64; n];
    for (i, r) in rows.enumerate() {
        for j in r {
            // Row numbers fit u32 (callers index their unknowns by u32).
            #[expect(clippy::cast_possible_truncation, reason = "row numbers fit u32")]
            cols[j as usize].push(i as u32);
            col_count[j as usize] += 1;
        }
    }
    (cols, col_count)
}

/// Solve the system `rows` (row `i` is the equation of unknown `i`; every column index is a
/// row index). Charges `budget` for the arithmetic and fails with [`ExactError::Budget`] when
/// it runs out, or [`ExactError::Singular`] when a state returns to itself with probability 1
/// (the chain does not leave the system, a caller's bug).
#[expect(clippy::indexing_slicing, reason = "column indices are row indices (checked on entry); per-row vectors have one entry per row")]
pub fn solve(mut rows: Vec<Row>, budget: &mut Budget) -> Result<Vec<Rational>, ExactError> {
    let n = rows.len();
    if rows.iter().any(|r| r.entries.iter().any(|&(j, _)| j as usize >= n)) {
        return Err(ExactError::Internal("a column index outside the system".into()));
    }
    let (mut cols, mut col_count) = column_index(rows.iter().map(|r| r.entries.iter().map(|e| e.0)), n);
    let cost = |rows: &[Row], col_count: &[u64], k: usize| rows[k].entries.len() as u64 * col_count[k];
    let mut heap: BinaryHeap<Reverse<(u64, u32)>> = (0..n).map(|k| Reverse((cost(&rows, &col_count, k), k as u32))).collect();
    let mut eliminated = vec![false; n];
    let mut order: Vec<u32> = Vec::with_capacity(n);
    while let Some(Reverse((c, k))) = heap.pop() {
        let k = k as usize;
        if eliminated[k] || c != cost(&rows, &col_count, k) {
            continue;
        }
        // Normalise row k: x_k = (Σ a_kj x_j + b_k) / (1 - a_kk).
        let pivot = {
            let row = &mut rows[k];
            if !row.diag.is_zero() {
                let stay = Rational::one() - std::mem::take(&mut row.diag);
                if stay <= Rational::zero() {
                    return Err(ExactError::Singular);
                }
                let f = stay.recip();
                budget.charge(bits(&f) * (row.entries.len() as u64 + 1))?;
                for (_, a) in &mut row.entries {
                    *a = fast::mul(a, &f);
                }
                row.b = fast::mul(&row.b, &f);
            }
            std::mem::take(row)
        };
        eliminated[k] = true;
        order.push(k as u32);
        for &(j, _) in &pivot.entries {
            col_count[j as usize] -= 1;
        }
        let preds = std::mem::take(&mut cols[k]);
        let pivot_bits: u64 = pivot.entries.iter().map(|(_, a)| bits(a)).sum::<u64>() + bits(&pivot.b);
        for &i in &preds {
            let i = i as usize;
            if eliminated[i] {
                continue;
            }
            let row = std::mem::take(&mut rows[i]);
            let Ok(at) = row.entries.binary_search_by_key(&(k as u32), |&(j, _)| j) else {
                rows[i] = row;
                continue;
            };
            let mut entries = row.entries;
            let (_, c) = entries.remove(at);
            budget.charge((bits(&c) + 1) * (pivot.entries.len() as u64 + 1) + pivot_bits)?;
            let mut diag = row.diag;
            let b = fast::mul_add(&row.b, &c, &pivot.b);
            // Merge row i (without k) with c * row k.
            let mut merged = Vec::with_capacity(entries.len() + pivot.entries.len());
            let mut theirs = pivot.entries.iter().peekable();
            let mut mine = entries.into_iter().peekable();
            loop {
                let take_mine = match (mine.peek(), theirs.peek()) {
                    (None, None) => break,
                    (Some(_), None) => true,
                    (None, Some(_)) => false,
                    (Some((a, _)), Some((b, _))) => a <= b,
                };
                if take_mine {
                    if let Some((j, a)) = mine.next() {
                        if theirs.peek().is_some_and(|(t, _)| *t == j) {
                            if let Some((_, p)) = theirs.next() {
                                merged.push((j, fast::mul_add(&a, &c, p)));
                            }
                        } else {
                            merged.push((j, a));
                        }
                    }
                } else if let Some((j, p)) = theirs.next() {
                    let v = fast::mul(&c, p);
                    if *j as usize == i {
                        diag = fast::add(&diag, &v);
                    } else {
                        // New fill: row i now depends on column j.
                        cols[*j as usize].push(i as u32);
                        col_count[*j as usize] += 1;
                        merged.push((*j, v));
                    }
                }
            }
            rows[i] = Row { diag, entries: merged, b };
            heap.push(Reverse((cost(&rows, &col_count, i), i as u32)));
        }
        for &(j, _) in &pivot.entries {
            heap.push(Reverse((cost(&rows, &col_count, j as usize), j)));
        }
        rows[k] = pivot;
    }
    // Back-substitution: row k refers only to states eliminated after it.
    let mut x = vec![Rational::zero(); n];
    for &k in order.iter().rev() {
        let row = &rows[k as usize];
        let mut v = row.b.clone();
        for (j, a) in &row.entries {
            v = fast::mul_add(&v, a, &x[*j as usize]);
        }
        budget.charge(row.entries.iter().map(|(j, a)| bits(a) + bits(&x[*j as usize])).sum::<u64>() + 1)?;
        x[k as usize] = v;
    }
    Ok(x)
}

/// One equation of [`solve_f64`]: `x_i = diag x_i + Σ_j a_ij x_j + b` in floats.
#[derive(Debug, Clone, Default)]
pub struct RowF {
    /// The coefficient of the row's own unknown.
    pub diag: f64,
    /// Off-diagonal coefficients `(j, a_ij)`, sorted by `j`, without duplicates.
    pub entries: Vec<(u32, f64)>,
    /// The constant term.
    pub b: f64,
}

/// The same elimination as [`solve`] in floating point: an approximation (no bound on its
/// error), used only to pick a good first policy for the exact iteration. `None` when a row
/// returns to itself with probability (about) 1 or the fill-in exceeds `max_work` entry
/// updates.
#[expect(clippy::indexing_slicing, reason = "column indices are row indices (checked on entry); per-row vectors have one entry per row")]
pub fn solve_f64(mut rows: Vec<RowF>, max_work: u64) -> Option<Vec<f64>> {
    let n = rows.len();
    if rows.iter().any(|r| r.entries.iter().any(|&(j, _)| j as usize >= n)) {
        return None;
    }
    let (mut cols, mut col_count) = column_index(rows.iter().map(|r| r.entries.iter().map(|e| e.0)), n);
    let cost = |rows: &[RowF], col_count: &[u64], k: usize| rows[k].entries.len() as u64 * col_count[k];
    let mut heap: BinaryHeap<Reverse<(u64, u32)>> = (0..n).map(|k| Reverse((cost(&rows, &col_count, k), k as u32))).collect();
    let mut eliminated = vec![false; n];
    let mut order: Vec<u32> = Vec::with_capacity(n);
    let mut work = 0u64;
    while let Some(Reverse((c, k))) = heap.pop() {
        let k = k as usize;
        if eliminated[k] || c != cost(&rows, &col_count, k) {
            continue;
        }
        let pivot = {
            let row = &mut rows[k];
            let stay = 1.0 - std::mem::take(&mut row.diag);
            if stay <= 1e-300 || !stay.is_finite() {
                return None;
            }
            for (_, a) in &mut row.entries {
                *a /= stay;
            }
            row.b /= stay;
            std::mem::take(row)
        };
        eliminated[k] = true;
        order.push(k as u32);
        for &(j, _) in &pivot.entries {
            col_count[j as usize] -= 1;
        }
        let preds = std::mem::take(&mut cols[k]);
        for &i in &preds {
            let i = i as usize;
            if eliminated[i] {
                continue;
            }
            let row = std::mem::take(&mut rows[i]);
            let Ok(at) = row.entries.binary_search_by_key(&(k as u32), |&(j, _)| j) else {
                rows[i] = row;
                continue;
            };
            let mut entries = row.entries;
            let (_, c) = entries.remove(at);
            work += (entries.len() + pivot.entries.len()) as u64 + 1;
            if work > max_work {
                return None;
            }
            let mut diag = row.diag;
            let b = row.b + c * pivot.b;
            let mut merged = Vec::with_capacity(entries.len() + pivot.entries.len());
            let (mut a, mut p) = (0usize, 0usize);
            while a < entries.len() || p < pivot.entries.len() {
                let ja = entries.get(a).map_or(u32::MAX, |e| e.0);
                let jp = pivot.entries.get(p).map_or(u32::MAX, |e| e.0);
                if ja < jp {
                    merged.push(entries[a]);
                    a += 1;
                } else if ja == jp {
                    merged.push((ja, entries[a].1 + c * pivot.entries[p].1));
                    a += 1;
                    p += 1;
                } else {
                    let v = c * pivot.entries[p].1;
                    if jp as usize == i {
                        diag += v;
                    } else {
                        cols[jp as usize].push(i as u32);
                        col_count[jp as usize] += 1;
                        merged.push((jp, v));
                    }
                    p += 1;
                }
            }
            rows[i] = RowF { diag, entries: merged, b };
            heap.push(Reverse((cost(&rows, &col_count, i), i as u32)));
        }
        for &(j, _) in &pivot.entries {
            heap.push(Reverse((cost(&rows, &col_count, j as usize), j)));
        }
        rows[k] = pivot;
    }
    let mut x = vec![0.0; n];
    for &k in order.iter().rev() {
        let row = &rows[k as usize];
        x[k as usize] = row.b + row.entries.iter().map(|(j, a)| a * x[*j as usize]).sum::<f64>();
    }
    Some(x)
}

#[cfg(test)]
mod tests {
    use super::*;
    use num_bigint::BigInt;

    fn q(n: i64, d: i64) -> Rational {
        Rational::new(BigInt::from(n), BigInt::from(d))
    }

    fn row(diag: Rational, entries: Vec<(u32, Rational)>, b: Rational) -> Row {
        Row { diag, entries, b }
    }

    #[test]
    fn gamblers_ruin_by_hand() {
        // States 1..3 of a fair walk on 0..4 with target 4: x_i = i / 4.
        let h = q(1, 2);
        let rows = vec![
            row(q(0, 1), vec![(1, h.clone())], q(0, 1)),
            row(q(0, 1), vec![(0, h.clone()), (2, h.clone())], q(0, 1)),
            row(q(0, 1), vec![(1, h.clone())], h.clone()),
        ];
        let x = solve(rows, &mut Budget::new(u64::MAX)).unwrap();
        assert_eq!(x, vec![q(1, 4), q(1, 2), q(3, 4)]);
    }

    #[test]
    fn self_loops_and_a_cycle() {
        // x0 = 1/2 x0 + 1/4 x1 + 1/4; x1 = 1/3 x0 + 1/3: x0 = 4/9... solve by hand:
        // x0 (1/2) = 1/4 x1 + 1/4 -> x0 = x1/2 + 1/2; x1 = (x1/2 + 1/2)/3 + 1/3 = x1/6 + 1/2
        // -> x1 = 3/5, x0 = 4/5.
        let rows = vec![row(q(1, 2), vec![(1, q(1, 4))], q(1, 4)), row(q(0, 1), vec![(0, q(1, 3))], q(1, 3))];
        let x = solve(rows, &mut Budget::new(u64::MAX)).unwrap();
        assert_eq!(x, vec![q(4, 5), q(3, 5)]);
    }

    #[test]
    fn floats_agree_with_the_exact_solution() {
        let rows = vec![row(q(1, 2), vec![(1, q(1, 4))], q(1, 4)), row(q(0, 1), vec![(0, q(1, 3))], q(1, 3))];
        let rows_f =
            vec![RowF { diag: 0.5, entries: vec![(1, 0.25)], b: 0.25 }, RowF { diag: 0.0, entries: vec![(0, 1.0 / 3.0)], b: 1.0 / 3.0 }];
        let x = solve(rows, &mut Budget::new(u64::MAX)).unwrap();
        let xf = solve_f64(rows_f, u64::MAX).unwrap();
        for (a, b) in x.iter().zip(&xf) {
            assert!((super::super::rational::to_f64(a, super::super::rational::Round::Nearest) - b).abs() < 1e-15);
        }
        let closed = vec![RowF { diag: 0.0, entries: vec![(1, 1.0)], b: 0.0 }, RowF { diag: 0.0, entries: vec![(0, 1.0)], b: 0.0 }];
        assert!(solve_f64(closed, u64::MAX).is_none());
    }

    #[test]
    fn a_closed_loop_is_singular() {
        let rows = vec![row(q(0, 1), vec![(1, q(1, 1))], q(0, 1)), row(q(0, 1), vec![(0, q(1, 1))], q(0, 1))];
        assert!(matches!(solve(rows, &mut Budget::new(u64::MAX)), Err(ExactError::Singular)));
    }

    #[test]
    fn the_budget_stops_the_work() {
        let rows = vec![row(q(0, 1), vec![(1, q(1, 3))], q(1, 3)), row(q(0, 1), vec![(0, q(1, 3))], q(1, 3))];
        assert!(matches!(solve(rows, &mut Budget::new(3)), Err(ExactError::Budget { .. })));
    }
}
