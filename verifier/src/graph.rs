//! Graph pre-computations: which states reach a target with probability 0 or 1 under some
//! or every scheduler (the Prob0/Prob1 algorithms of Baier & Katoen, ch. 10, and Forejt et al.,
//! "Automated verification techniques for probabilistic systems", 2011). They decide the
//! qualitative part exactly so that numerical iteration only runs on the undecided states.

use crate::invariant::{self, IndexError};
use safespec_compiler::mdp::Mdp;

/// Predecessor structure: for each state, the choices that can move into it.
#[derive(Debug, Clone)]
pub struct Preds {
    start: Vec<u32>,
    choice: Vec<u32>,
    /// The state each choice belongs to.
    pub owner: Vec<u32>,
}

impl Preds {
    /// Build the predecessor lists of `mdp` (one entry per transition). The MDP must be valid
    /// ([`Mdp::validate`]); the result is checked against it ([`Preds::validate`]) in debug
    /// builds.
    #[expect(clippy::indexing_slicing, reason = "successors < n and choice offsets validated by Mdp::validate")]
    pub fn new(mdp: &Mdp) -> Preds {
        debug_assert_eq!(mdp.validate(), Ok(()));
        let n = mdp.num_states();
        let mut count = vec![0u32; n + 1];
        for &t in &mdp.succ {
            count[t as usize + 1] += 1;
        }
        for i in 0..n {
            count[i + 1] += count[i];
        }
        let mut fill = count.clone();
        let mut choice = vec![0u32; mdp.succ.len()];
        let mut owner = vec![0u32; mdp.num_choices()];
        // State and choice numbers fit `u32` (the MDP's offsets are `u32`).
        for s in 0..n {
            for c in mdp.choices(s) {
                owner[c] = s as u32;
                for (t, _) in mdp.dist(c) {
                    choice[fill[t] as usize] = c as u32;
                    fill[t] += 1;
                }
            }
        }
        let preds = Preds { start: count, choice, owner };
        debug_assert_eq!(preds.validate(mdp), Ok(()));
        preds
    }

    /// Check the structure against `mdp`: one offset per state plus one, from 0,
    /// non-decreasing, ending at one entry per transition; every entry a choice; one owner
    /// per choice, each a state.
    pub fn validate(&self, mdp: &Mdp) -> Result<(), IndexError> {
        const S: &str = "predecessor lists";
        invariant::offsets(S, "start", &self.start, mdp.num_states(), mdp.num_transitions())?;
        invariant::length(S, "choice", self.choice.len(), mdp.num_transitions())?;
        invariant::indices(S, "choice", &self.choice, mdp.num_choices())?;
        invariant::length(S, "owner", self.owner.len(), mdp.num_choices())?;
        invariant::indices(S, "owner", &self.owner, mdp.num_states())
    }

    /// Choices with a transition into state `t` (a choice appears once per transition).
    #[expect(clippy::indexing_slicing, reason = "offsets checked by Preds::validate; t < num_states")]
    pub fn into(&self, t: usize) -> &[u32] {
        &self.choice[self.start[t] as usize..self.start[t + 1] as usize]
    }

    #[expect(clippy::indexing_slicing, reason = "one owner per choice (Preds::validate)")]
    fn owner_of(&self, c: u32) -> usize {
        self.owner[c as usize] as usize
    }
}

#[expect(clippy::indexing_slicing, reason = "state sets have one flag per state (checked at each entry point)")]
fn get(v: &[bool], i: usize) -> bool {
    v[i]
}

#[expect(clippy::indexing_slicing, reason = "state sets have one flag per state (checked at each entry point)")]
fn set(v: &mut [bool], i: usize) {
    v[i] = true;
}

/// Debug check of the caller's state sets: one flag per state.
fn check_sets(mdp: &Mdp, stay: Option<&[bool]>, target: &[bool]) {
    debug_assert_eq!(target.len(), mdp.num_states(), "target set");
    debug_assert!(stay.is_none_or(|st| st.len() == mdp.num_states()), "stay set");
}

/// States that must still "stay": in `stay` (all when `None`) and not in `target`.
fn transient(stay: Option<&[bool]>, target: &[bool], s: usize) -> bool {
    !get(target, s) && stay.is_none_or(|st| get(st, s))
}

/// States from which *some* scheduler reaches `target` with positive probability, moving only
/// through `stay` states (backward reachability). The complement has `Pmax = 0`.
pub fn exists_positive(mdp: &Mdp, preds: &Preds, stay: Option<&[bool]>, target: &[bool]) -> Vec<bool> {
    check_sets(mdp, stay, target);
    let n = mdp.num_states();
    let mut r = vec![false; n];
    let mut queue: Vec<usize> = (0..n).filter(|&s| get(target, s)).collect();
    for &s in &queue {
        set(&mut r, s);
    }
    let mut head = 0;
    while let Some(&t) = queue.get(head) {
        head += 1;
        for &c in preds.into(t) {
            let s = preds.owner_of(c);
            if !get(&r, s) && transient(stay, target, s) {
                set(&mut r, s);
                queue.push(s);
            }
        }
    }
    r
}

/// States from which *every* scheduler reaches `target` with positive probability. The
/// complement has `Pmin = 0`.
#[expect(clippy::indexing_slicing, reason = "s < num_states = missing.len()")]
pub fn forall_positive(mdp: &Mdp, preds: &Preds, stay: Option<&[bool]>, target: &[bool]) -> Vec<bool> {
    check_sets(mdp, stay, target);
    let n = mdp.num_states();
    let mut r = vec![false; n];
    let mut hit = vec![false; mdp.num_choices()];
    // Choice counts fit `u32` (the MDP's offsets are `u32`).
    let mut missing: Vec<u32> = (0..n).map(|s| mdp.choices(s).len() as u32).collect();
    let mut queue: Vec<usize> = (0..n).filter(|&s| get(target, s)).collect();
    for &s in &queue {
        set(&mut r, s);
    }
    let mut head = 0;
    while let Some(&t) = queue.get(head) {
        head += 1;
        for &c in preds.into(t) {
            let s = preds.owner_of(c);
            if get(&r, s) || !transient(stay, target, s) || get(&hit, c as usize) {
                continue;
            }
            set(&mut hit, c as usize);
            let m = &mut missing[s];
            *m = m.saturating_sub(1);
            if *m == 0 {
                set(&mut r, s);
                queue.push(s);
            }
        }
    }
    r
}

/// States from which some scheduler reaches `target` with probability 1 (`Pmax = 1`), staying
/// in `stay` until then: the greatest fixpoint of "can reach the target while never leaving".
pub fn exists_one(mdp: &Mdp, preds: &Preds, stay: Option<&[bool]>, target: &[bool]) -> Vec<bool> {
    check_sets(mdp, stay, target);
    let n = mdp.num_states();
    let mut u = vec![true; n];
    loop {
        let ok: Vec<bool> = (0..mdp.num_choices()).map(|c| mdp.dist(c).all(|(t, _)| get(&u, t))).collect();
        let mut r = vec![false; n];
        let mut queue: Vec<usize> = (0..n).filter(|&s| get(target, s)).collect();
        for &s in &queue {
            set(&mut r, s);
        }
        let mut head = 0;
        while let Some(&t) = queue.get(head) {
            head += 1;
            for &c in preds.into(t) {
                let s = preds.owner_of(c);
                if !get(&r, s) && get(&u, s) && transient(stay, target, s) && get(&ok, c as usize) {
                    set(&mut r, s);
                    queue.push(s);
                }
            }
        }
        if r == u {
            return r;
        }
        u = r;
    }
}

/// States from which every scheduler reaches `target` with probability 1 (`Pmin = 1`): those
/// that cannot reach, under any scheduler and through transient states, a state with `Pmin = 0`.
/// `min_positive` is the result of [`forall_positive`].
pub fn forall_one(mdp: &Mdp, preds: &Preds, stay: Option<&[bool]>, target: &[bool], min_positive: &[bool]) -> Vec<bool> {
    check_sets(mdp, stay, target);
    let n = mdp.num_states();
    let mut bad = vec![false; n];
    let mut queue: Vec<usize> = (0..n).filter(|&s| !get(min_positive, s)).collect();
    for &s in &queue {
        set(&mut bad, s);
    }
    let mut head = 0;
    while let Some(&t) = queue.get(head) {
        head += 1;
        for &c in preds.into(t) {
            let s = preds.owner_of(c);
            if !get(&bad, s) && transient(stay, target, s) {
                set(&mut bad, s);
                queue.push(s);
            }
        }
    }
    bad.iter().map(|b| !b).collect()
}

/// Backward breadth-first distance (in steps) from `target` through any transition; unreached
/// states get `u32::MAX`. Used to order Gauss–Seidel sweeps so values flow from the target.
#[expect(clippy::indexing_slicing, reason = "states < num_states = d.len()")]
pub fn distance_to(mdp: &Mdp, preds: &Preds, target: &[bool]) -> Vec<u32> {
    check_sets(mdp, None, target);
    let n = mdp.num_states();
    let mut d = vec![u32::MAX; n];
    let mut queue: Vec<usize> = (0..n).filter(|&s| get(target, s)).collect();
    for &s in &queue {
        d[s] = 0;
    }
    let mut head = 0;
    while let Some(&t) = queue.get(head) {
        head += 1;
        let dt = d[t];
        for &c in preds.into(t) {
            let s = preds.owner_of(c);
            if d[s] == u32::MAX {
                d[s] = dt.saturating_add(1);
                queue.push(s);
            }
        }
    }
    d
}
