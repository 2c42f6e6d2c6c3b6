//! Graph pre-computations: which states reach a target with probability 0 or 1 under some
//! or every scheduler (the Prob0/Prob1 algorithms of Baier & Katoen, ch. 10, and Forejt et al.,
//! "Automated verification techniques for probabilistic systems", 2011). They decide the
//! qualitative part exactly so that numerical iteration only runs on the undecided states.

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
    /// Build the predecessor lists of `mdp` (one entry per transition).
    pub fn new(mdp: &Mdp) -> Preds {
        let n = mdp.num_states();
        let mut count = vec![0u32; n + 1];
        for &t in &mdp.succ {
            if let Some(c) = count.get_mut(t as usize + 1) {
                *c += 1;
            }
        }
        for i in 0..n {
            let prev = count.get(i).copied().unwrap_or(0);
            if let Some(c) = count.get_mut(i + 1) {
                *c += prev;
            }
        }
        let mut fill = count.clone();
        let mut choice = vec![0u32; mdp.succ.len()];
        let mut owner = vec![0u32; mdp.num_choices()];
        for s in 0..n {
            for c in mdp.choices(s) {
                if let Some(o) = owner.get_mut(c) {
                    *o = u32::try_from(s).unwrap_or(u32::MAX);
                }
                for (t, _) in mdp.dist(c) {
                    if let Some(f) = fill.get_mut(t) {
                        if let Some(slot) = choice.get_mut(*f as usize) {
                            *slot = u32::try_from(c).unwrap_or(u32::MAX);
                        }
                        *f += 1;
                    }
                }
            }
        }
        Preds { start: count, choice, owner }
    }

    /// Choices with a transition into state `t` (a choice appears once per transition).
    pub fn into(&self, t: usize) -> &[u32] {
        let a = self.start.get(t).copied().unwrap_or(0) as usize;
        let b = self.start.get(t + 1).copied().unwrap_or(0) as usize;
        self.choice.get(a..b).unwrap_or(&[])
    }

    fn owner_of(&self, c: u32) -> usize {
        self.owner.get(c as usize).copied().unwrap_or(0) as usize
    }
}

fn get(v: &[bool], i: usize) -> bool {
    v.get(i).copied().unwrap_or(false)
}

fn set(v: &mut [bool], i: usize) {
    if let Some(x) = v.get_mut(i) {
        *x = true;
    }
}

/// States that must still "stay": in `stay` (all when `None`) and not in `target`.
fn transient(stay: Option<&[bool]>, target: &[bool], s: usize) -> bool {
    !get(target, s) && stay.is_none_or(|st| get(st, s))
}

/// States from which *some* scheduler reaches `target` with positive probability, moving only
/// through `stay` states (backward reachability). The complement has `Pmax = 0`.
pub fn exists_positive(mdp: &Mdp, preds: &Preds, stay: Option<&[bool]>, target: &[bool]) -> Vec<bool> {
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
pub fn forall_positive(mdp: &Mdp, preds: &Preds, stay: Option<&[bool]>, target: &[bool]) -> Vec<bool> {
    let n = mdp.num_states();
    let mut r = vec![false; n];
    let mut hit = vec![false; mdp.num_choices()];
    let mut missing: Vec<u32> = (0..n).map(|s| u32::try_from(mdp.choices(s).len()).unwrap_or(u32::MAX)).collect();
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
            if let Some(m) = missing.get_mut(s) {
                *m = m.saturating_sub(1);
                if *m == 0 {
                    set(&mut r, s);
                    queue.push(s);
                }
            }
        }
    }
    r
}

/// States from which some scheduler reaches `target` with probability 1 (`Pmax = 1`), staying
/// in `stay` until then: the greatest fixpoint of "can reach the target while never leaving".
pub fn exists_one(mdp: &Mdp, preds: &Preds, stay: Option<&[bool]>, target: &[bool]) -> Vec<bool> {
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
pub fn distance_to(mdp: &Mdp, preds: &Preds, target: &[bool]) -> Vec<u32> {
    let n = mdp.num_states();
    let mut d = vec![u32::MAX; n];
    let mut queue: Vec<usize> = (0..n).filter(|&s| get(target, s)).collect();
    for &s in &queue {
        if let Some(x) = d.get_mut(s) {
            *x = 0;
        }
    }
    let mut head = 0;
    while let Some(&t) = queue.get(head) {
        head += 1;
        let dt = d.get(t).copied().unwrap_or(0);
        for &c in preds.into(t) {
            let s = preds.owner_of(c);
            if let Some(x) = d.get_mut(s) {
                if *x == u32::MAX {
                    *x = dt.saturating_add(1);
                    queue.push(s);
                }
            }
        }
    }
    d
}
