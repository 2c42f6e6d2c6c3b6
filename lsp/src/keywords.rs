//! The language's keywords with one line of documentation each (hover and completion).

/// `(keyword, one line of documentation)`; top-level item keywords first.
pub const KEYWORDS: &[(&str, &str)] = &[
    ("spec", "`spec NAME`: the header naming the spec; the first line of every file."),
    ("const", "`const NAME [: int|real|bool] = expr`: a named constant, folded at check time."),
    ("formula", "`formula NAME = expr`: a macro over state variables, inlined where used."),
    ("state", "`state NAME: bool | int in [lo, hi] | real in [lo, hi] | {a, b} [init v] [unit \"…\"]`: a state variable."),
    ("action", "`action a, b` (discrete labels) or `action NAME: real in [lo, hi] [unit \"…\"]` (a continuous action)."),
    ("param", "`param NAME: real in [lo, hi] [true v] [unit \"…\"]`: an unknown simulator parameter; the ensemble covers its range."),
    ("delta", "`delta expr`: effects rarer than this probability are negligible (default 1e-6)."),
    ("transitions", "`transitions { [a] guard -> p: (x' = e) + … }`: the guarded commands of a discrete MDP."),
    ("dynamics", "`dynamics { x' = expr … }`: the next state of a continuous model as expressions."),
    ("simulate", "`simulate SCENE { arg = expr, … }`: a built-in physics scene as the simulator."),
    ("reward", "`reward [NAME:] expr` or `reward [NAME:] { [a] guard : value … }`: a reward structure."),
    ("unsafe", "`unsafe [NAME:] pred`: states to keep out of; in properties, the union of all unsafe predicates."),
    ("goal", "`goal [NAME:] pred`: states to reach; in properties, the union of all goal predicates."),
    ("label", "`label NAME = pred`: a named state predicate."),
    ("safe", "`safe NAME: pred`: a claim that every state of the region is derived safe (the verifier checks it)."),
    ("critical", "`critical NAME: pred`: a claim that every state of the region is derived critical or unsafe."),
    (
        "ensemble",
        "`ensemble { p: grid N; verdict all|sound|fraction >= s; perturb …; observation_noise σ; seed n }`: the cautious ensemble.",
    ),
    ("classifier", "`classifier { kernel = rbf, gamma = …, fn_target = 0, … }`: settings of the Neyman-Pearson safety classifier."),
    ("search", "`search { iterations = N, trust_region = r, … }`: settings of the safe policy search."),
    ("policy", "`policy tabular` or `policy { theta a = 1; u = expr; noise u = σ }`; in properties, `policy safe`."),
    ("objective", "`objective minimize|maximize expr|return [horizon N] [discount g]`: what the policy search optimises."),
    ("start", "`start { x = v, … }`: the start state of rollouts (continuous specs)."),
    ("init", "`init { pred }`: every valuation satisfying the predicate is an initial state; after a state type, its initial value."),
    ("shield", "`shield { bound: b; kind: NAME; require [NAME:] property }`: the shield a deployment uses."),
    ("verify", "`verify { NAME: property … }`; `verify under shield { … }` judges the deployed system."),
    ("in", "`int in [lo, hi]`, `real in [lo, hi]`: a range."),
    ("real", "The real number type: `real in [lo, hi]`."),
    ("int", "The integer type: `int in [lo, hi]`."),
    ("bool", "The boolean type."),
    ("true", "The boolean `true`; after a parameter's range, `true v` is the value the real system uses."),
    ("false", "The boolean `false`."),
    ("if", "`if c then a else b`: a conditional expression."),
    ("then", "`if c then a else b`: a conditional expression."),
    ("else", "`if c then a else b`: a conditional expression."),
    ("unit", "`unit \"m/s\"`: a unit annotation (documentation only)."),
    ("theta", "`theta a = 1, b = 2`: policy parameters with initial values."),
    ("noise", "`noise u = σ`: Gaussian exploration noise on action `u`."),
    ("tabular", "`policy tabular`: a state → action table (discrete specs)."),
    ("minimize", "`objective minimize …`: smaller is better."),
    ("maximize", "`objective maximize …`: larger is better."),
    ("return", "`objective maximize return [horizon N] [discount g]`: the expected discounted return of rollouts."),
    ("horizon", "`horizon N`: a number of steps."),
    ("discount", "`discount g`: the per-step discount factor."),
    ("grid", "`p: grid N`: N evenly spaced values of the parameter, both ends included; `heldout … grid N`."),
    ("corners", "`p: corners`: both ends of the parameter's range."),
    ("latin", "`p: latin N`: N Latin-hypercube samples (seeded)."),
    ("sobol", "`p: sobol N`: N Sobol samples."),
    ("verdict", "`verdict all | sound | fraction >= s`: how instance verdicts combine."),
    ("all", "`verdict all`: safe only if every ensemble instance is safe."),
    ("sound", "`verdict sound`: decided for every parameter value by interval arithmetic."),
    ("fraction", "`verdict fraction >= s`: safe if at least this fraction of instances is safe."),
    ("perturb", "`perturb N radius { x = r }`: N perturbed copies of each state."),
    ("radius", "`perturb N radius { x = r }`: the perturbation radius per state variable."),
    ("observation_noise", "`observation_noise σ`: an instance is ruled out when it misses an observation by more."),
    ("seed", "`seed n`: the seed of every random choice."),
    ("Pmax", "`Pmax(path) cmp b`: the largest probability of the path over all schedulers."),
    ("Pmin", "`Pmin(path) cmp b`: the smallest probability of the path over all schedulers."),
    ("Rmax", "`Rmax[name](F target) cmp b`: the largest expected reward until the target."),
    ("Rmin", "`Rmin[name](F target) cmp b`: the smallest expected reward until the target."),
    ("F", "`F [<= k] target`: eventually (within k steps)."),
    ("U", "`stay U target`: `stay` holds until `target` does."),
    ("heldout", "`heldout fn == 0 [grid N]`: held-out false negatives of the safety function."),
    ("fn", "`heldout fn == 0`: the number of held-out false negatives."),
    ("under", "`verify under shield { … }`: properties of the deployed (shielded) system."),
    ("bound", "`bound: b`: the bound on the worst-case P(F unsafe) under the shield."),
    ("kind", "`kind: most_permissive | goal_preserving | value_preserving | one_step | qmin_one_step | best`: which shield."),
    ("require", "`require [NAME:] property`: a property that must still hold under the shield."),
];

/// The keywords that start a top-level item.
pub const ITEM_KEYWORDS: &[&str] = &[
    "const",
    "formula",
    "state",
    "action",
    "param",
    "delta",
    "transitions",
    "dynamics",
    "simulate",
    "reward",
    "unsafe",
    "goal",
    "label",
    "safe",
    "critical",
    "ensemble",
    "classifier",
    "search",
    "policy",
    "objective",
    "start",
    "init",
    "shield",
    "verify",
];

/// Words that may start or continue a property.
pub const PROPERTY_WORDS: &[&str] = &["Pmax", "Pmin", "Rmax", "Rmin", "F", "U", "heldout", "fn", "policy", "safe", "horizon", "grid"];

/// The documentation of keyword `word`.
pub fn doc(word: &str) -> Option<&'static str> {
    KEYWORDS.iter().find(|(k, _)| *k == word).map(|(_, d)| *d)
}

/// Reserved words (never names): the grammar's `keyword` rule, as `lang` lists it.
pub use safespec_lang::parser::KEYWORDS as RESERVED;

/// One line on each `classifier` and `search` setting.
pub const SETTINGS: &[(&str, &str)] = &[
    ("kernel", "`rbf` (default) or `linear`."),
    ("gamma", "the RBF kernel width γ on standardised features (default: automatic)."),
    ("c_unsafe", "the cost of misclassifying an unsafe point, C+ (default 50)."),
    ("c_safe", "the cost of misclassifying a safe point, C− (default 1)."),
    ("fn_target", "the allowed false-negative rate, in [0, 1) (default 0)."),
    ("exclusion_radius", "simulated points closer than this (standardised units) to a real point are dropped (default 0)."),
    ("calibration", "the share of data held out to calibrate the FN = 0 threshold, in (0, 1) (default 0.2)."),
    ("iterations", "the number of QP steps of the search (default 10)."),
    ("trust_region", "the trust-region radius r on ‖Δθ‖ (default 0.5)."),
    ("regularization", "the step regularisation λ (default 1)."),
    ("margin", "the required linearised safety margin m (default 0)."),
    ("samples", "states sampled per iteration (default 32)."),
];

/// The documentation of setting `key`.
pub fn setting_doc(key: &str) -> Option<&'static str> {
    SETTINGS.iter().find(|(k, _)| *k == key).map(|(_, d)| *d)
}

/// One line on each built-in function.
pub const BUILTINS: &[(&str, &str)] = &[
    ("min", "`min(a, b, …)`, the smallest argument."),
    ("max", "`max(a, b, …)`, the largest argument."),
    ("abs", "`abs(a)`, the absolute value."),
    ("ln", "`ln(a)`, the natural logarithm."),
    ("exp", "`exp(a)`, e to the power a."),
    ("sqrt", "`sqrt(a)`, the square root."),
    ("sin", "`sin(a)`, the sine (radians)."),
    ("cos", "`cos(a)`, the cosine (radians)."),
    ("floor", "`floor(a)`, the largest integer not above a (an int)."),
    ("ceil", "`ceil(a)`, the smallest integer not below a (an int)."),
    ("pow", "`pow(a, b)`, a to the power b."),
    ("mod", "`mod(a, b)`, the remainder of integer division."),
];

/// The documentation of built-in function `name`.
pub fn builtin_doc(name: &str) -> Option<&'static str> {
    BUILTINS.iter().find(|(k, _)| *k == name).map(|(_, d)| *d)
}
