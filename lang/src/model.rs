//! The checked model: names resolved to indices, types known, constants folded, settings
//! evaluated with their defaults. This is what every later stage consumes.
//!
//! Every expression carries its [`Type`] and the [`Span`] it came from, so later stages can
//! still point at the source when something goes wrong at run time.

use crate::ast::{BinOp, Cmp, Opt, RegionClass, Sense, Span, UnOp};
use serde::Serialize;

/// The type of an expression or variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Type {
    /// Boolean.
    Bool,
    /// Integer.
    Int,
    /// Real number.
    Real,
    /// A value of the enum with this index in [`Model::enums`].
    Enum(usize),
}

/// A constant value.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub enum Value {
    /// Boolean.
    Bool(bool),
    /// Integer.
    Int(i64),
    /// Real.
    Real(f64),
    /// Enum `(enum index, variant index)`.
    Enum(usize, usize),
}

impl Value {
    /// The value as a real number, if numeric (ints widen).
    pub fn as_f64(self) -> Option<f64> {
        match self {
            Value::Int(i) => Some(i as f64),
            Value::Real(r) => Some(r),
            _ => None,
        }
    }

    /// The value as a boolean.
    pub fn as_bool(self) -> Option<bool> {
        match self {
            Value::Bool(b) => Some(b),
            _ => None,
        }
    }

    /// The value's type.
    pub fn ty(self) -> Type {
        match self {
            Value::Bool(_) => Type::Bool,
            Value::Int(_) => Type::Int,
            Value::Real(_) => Type::Real,
            Value::Enum(e, _) => Type::Enum(e),
        }
    }
}

/// Built-in functions.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Func {
    /// `min(a, b, …)`
    Min,
    /// `max(a, b, …)`
    Max,
    /// `abs(a)`
    Abs,
    /// `ln(a)` natural logarithm
    Ln,
    /// `exp(a)`
    Exp,
    /// `sqrt(a)`
    Sqrt,
    /// `sin(a)`
    Sin,
    /// `cos(a)`
    Cos,
    /// `floor(a)` → int
    Floor,
    /// `ceil(a)` → int
    Ceil,
    /// `pow(a, b)`
    Pow,
    /// `mod(a, b)` on ints
    Mod,
}

impl Func {
    /// Every built-in with its name, in a stable order.
    pub const ALL: [(Func, &'static str); 12] = [
        (Func::Min, "min"),
        (Func::Max, "max"),
        (Func::Abs, "abs"),
        (Func::Ln, "ln"),
        (Func::Exp, "exp"),
        (Func::Sqrt, "sqrt"),
        (Func::Sin, "sin"),
        (Func::Cos, "cos"),
        (Func::Floor, "floor"),
        (Func::Ceil, "ceil"),
        (Func::Pow, "pow"),
        (Func::Mod, "mod"),
    ];

    /// Look a built-in up by name.
    pub fn from_name(name: &str) -> Option<Func> {
        Func::ALL.iter().find(|(_, n)| *n == name).map(|(f, _)| *f)
    }

    /// The built-in's name.
    pub fn name(self) -> &'static str {
        Func::ALL.iter().find(|(f, _)| *f == self).map(|(_, n)| *n).unwrap_or("?")
    }

    /// Allowed argument counts `(min, max)`; `max = None` is variadic.
    pub fn arity(self) -> (usize, Option<usize>) {
        match self {
            Func::Min | Func::Max => (2, None),
            Func::Pow | Func::Mod => (2, Some(2)),
            _ => (1, Some(1)),
        }
    }
}

/// A typed expression.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Expr {
    /// The expression.
    pub kind: ExprKind,
    /// Its type.
    pub ty: Type,
    /// Where it came from.
    pub span: Span,
}

impl Expr {
    /// Whether the expression reads the state (current or next values).
    pub fn mentions_state(&self) -> bool {
        match &self.kind {
            ExprKind::State(_) | ExprKind::Next(_) => true,
            ExprKind::Lit(_) | ExprKind::Param(_) | ExprKind::Action(_) | ExprKind::Theta(_) => false,
            ExprKind::Unary(_, a) => a.mentions_state(),
            ExprKind::Binary(_, a, b) => a.mentions_state() || b.mentions_state(),
            ExprKind::If(c, a, b) => c.mentions_state() || a.mentions_state() || b.mentions_state(),
            ExprKind::Call(_, args) => args.iter().any(Expr::mentions_state),
        }
    }

    /// Whether the expression refers to an unknown parameter anywhere (its value then depends
    /// on the plausible box, not on the state alone).
    pub fn mentions_param(&self) -> bool {
        match &self.kind {
            ExprKind::Param(_) => true,
            ExprKind::Lit(_) | ExprKind::State(_) | ExprKind::Next(_) | ExprKind::Action(_) | ExprKind::Theta(_) => false,
            ExprKind::Unary(_, a) => a.mentions_param(),
            ExprKind::Binary(_, a, b) => a.mentions_param() || b.mentions_param(),
            ExprKind::If(c, a, b) => c.mentions_param() || a.mentions_param() || b.mentions_param(),
            ExprKind::Call(_, args) => args.iter().any(Expr::mentions_param),
        }
    }
}

/// Typed expression forms. Constants, formulas and labels are already substituted.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub enum ExprKind {
    /// A literal (constants are folded into literals).
    Lit(Value),
    /// Current value of state variable `i` (index into [`Model::states`]).
    State(usize),
    /// Next value `x'` of state variable `i` (in rewards of continuous specs).
    Next(usize),
    /// Continuous action variable `i` (index into [`Model::actions`]).
    Action(usize),
    /// Unknown parameter `i` (index into [`Model::params`]).
    Param(usize),
    /// Policy parameter θ `i` (index into [`Policy::Expr::theta`]).
    Theta(usize),
    /// Unary operation.
    Unary(UnOp, Box<Expr>),
    /// Binary operation; numeric operands are promoted to real where types differ.
    Binary(BinOp, Box<Expr>, Box<Expr>),
    /// Built-in call.
    Call(Func, Vec<Expr>),
    /// `if c then a else b`.
    If(Box<Expr>, Box<Expr>, Box<Expr>),
}

/// Discrete or continuous: decided by `transitions` versus `dynamics` / `simulate`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum ModelKind {
    /// Finite state space, guarded commands.
    Discrete,
    /// Real-valued state and action vectors.
    Continuous,
}

/// An enum type declared inline in a state variable.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EnumType {
    /// The variable that declared it.
    pub name: String,
    /// Variant names in declaration order (variant index = position).
    pub variants: Vec<String>,
}

/// The domain of a state variable.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub enum Domain {
    /// `bool`
    Bool,
    /// `int in [lo, hi]`
    Int {
        /// Lower bound (inclusive).
        lo: i64,
        /// Upper bound (inclusive).
        hi: i64,
    },
    /// `real in [lo, hi]`
    Real {
        /// Lower bound.
        lo: f64,
        /// Upper bound.
        hi: f64,
    },
    /// An enum from [`Model::enums`].
    Enum(usize),
}

/// A state variable.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StateVar {
    /// Its name.
    pub name: String,
    /// Its domain.
    pub domain: Domain,
    /// Its type (derived from the domain).
    pub ty: Type,
    /// The initial value. Discrete variables always have one (PRISM's default: the lower
    /// bound, `false`, or the first variant); continuous ones only if written.
    pub init: Option<Value>,
    /// Unit annotation, if any.
    pub unit: Option<String>,
    /// The declaration's location.
    pub span: Span,
}

/// An action: a discrete label or a continuous variable.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub enum Action {
    /// A discrete action label.
    Label {
        /// The label.
        name: String,
        /// Where it was declared.
        span: Span,
    },
    /// A continuous action variable.
    Var {
        /// Its name.
        name: String,
        /// Lower bound.
        lo: f64,
        /// Upper bound.
        hi: f64,
        /// Unit annotation, if any.
        unit: Option<String>,
        /// Where it was declared.
        span: Span,
    },
}

impl Action {
    /// The action's name.
    pub fn name(&self) -> &str {
        match self {
            Action::Label { name, .. } | Action::Var { name, .. } => name,
        }
    }
}

/// An unknown simulator parameter.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Param {
    /// Its name.
    pub name: String,
    /// Lower bound of the plausible range.
    pub lo: f64,
    /// Upper bound of the plausible range.
    pub hi: f64,
    /// The value the "real" system uses (evaluation only).
    pub true_value: Option<f64>,
    /// Unit annotation, if any.
    pub unit: Option<String>,
    /// Where it was declared.
    pub span: Span,
}

/// A guarded command.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Command {
    /// Index into [`Model::actions`], `None` for an unlabelled command.
    pub action: Option<usize>,
    /// Enabling condition (bool).
    pub guard: Expr,
    /// Branches; their probabilities sum to 1 (checked where constant).
    pub branches: Vec<Branch>,
    /// Where it was written.
    pub span: Span,
}

/// A synchronous product of commands on one action ([`crate::ast::Product`], checked): every
/// choice of one command per part is a command labelled `action` whose guard is the
/// conjunction of the chosen guards and whose branches are every combination of their
/// branches (probabilities multiplied left to right, updates joined), the first part varying
/// slowest in both. Builders form the combinations enabled in a state while exploring it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Product {
    /// Index into [`Model::actions`].
    pub action: Option<usize>,
    /// Per synchronising component, its commands on `action`; no two commands of different
    /// parts update the same variable.
    pub parts: Vec<Vec<Command>>,
    /// Where it was written.
    pub span: Span,
}

/// One probabilistic branch of a command.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Branch {
    /// Probability (real; may depend on state and parameters); the lower end of an interval
    /// branch.
    pub prob: Expr,
    /// The upper end of an interval probability `[prob, upper]` (PRISM interval MDPs): nature
    /// picks the branch's probability inside the interval at every step.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub upper: Option<Expr>,
    /// `(state index, new value)`; variables not listed keep their value.
    pub updates: Vec<(usize, Expr)>,
    /// Where it was written.
    pub span: Span,
}

/// How the next state is produced in a continuous model.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub enum Dynamics {
    /// Discrete models have none.
    None,
    /// `next[i]` is the expression for `states[i]'`.
    Expr(Vec<Expr>),
    /// A built-in physics scene with its arguments.
    Scene(Scene),
}

/// A physics scene instance.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Scene {
    /// The scene's name (one of [`crate::scenes::SCENES`]).
    pub name: String,
    /// `(argument name, value)` in declaration order.
    pub args: Vec<(String, Expr)>,
    /// Where it was written.
    pub span: Span,
}

/// A reward declaration.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Reward {
    /// Optional name (for `Rmin[name]`).
    pub name: Option<String>,
    /// Its body.
    pub body: RewardKind,
    /// Where it was written.
    pub span: Span,
}

/// Reward forms.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub enum RewardKind {
    /// An expression (real) over state, action, next state and parameters.
    Expr(Expr),
    /// A PRISM-like structure of guarded items.
    Struct(Vec<RewardItem>),
}

/// One guarded reward item.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RewardItem {
    /// `None`: state reward. `Some(None)`: any action. `Some(Some(i))`: action `i` only.
    pub action: Option<Option<usize>>,
    /// When the reward applies (bool).
    pub guard: Expr,
    /// How much (real).
    pub value: Expr,
}

/// A named predicate over the state (unsafe, goal or label).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Predicate {
    /// The name (generated as `unsafe_1`, `goal_1`, … when not written).
    pub name: String,
    /// The predicate (bool).
    pub expr: Expr,
    /// Where it was written.
    pub span: Span,
}

/// A declared class region: `safe NAME: pred` or `critical NAME: pred`. A claim about the
/// derived classes, which the verifier checks: every state of a `safe` region is derived safe,
/// every state of a `critical` region derived critical or unsafe.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Region {
    /// The class claimed.
    pub class: RegionClass,
    /// The region's name.
    pub name: String,
    /// The predicate (bool, over state variables and constants).
    pub expr: Expr,
    /// Where it was written.
    pub span: Span,
}

/// Per-parameter sampling of the ensemble.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Sampling {
    /// Both ends of the range (the box's corners over all parameters).
    Corners,
    /// N evenly spaced values including both ends.
    Grid(u32),
    /// N Latin-hypercube samples (seeded).
    Latin(u32),
    /// N Sobol samples.
    Sobol(u32),
}

/// How instance verdicts combine.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub enum Verdict {
    /// Safe only if every instance is safe.
    All,
    /// Safe if at least this fraction of instances is safe.
    Fraction(f64),
    /// Safe only if proven safe for every parameter value in the box.
    Sound,
}

/// Ensemble settings with defaults applied.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Ensemble {
    /// Sampling per parameter, parallel to [`Model::params`]. Default: `grid 16`.
    pub sampling: Vec<Sampling>,
    /// Default: `all`.
    pub verdict: Verdict,
    /// Perturbations per real state. Default: 0.
    pub perturb_count: u32,
    /// Perturbation radius per state variable, parallel to [`Model::states`]. Default: 0.
    pub perturb_radius: Vec<f64>,
    /// Observation noise: an instance is ruled out when its prediction misses an observed
    /// next state by more than this (per state variable, absolute). Default: 0.
    pub observation_noise: f64,
    /// Seed for every random choice. Default: 0.
    pub seed: u64,
    /// A scenario certificate (`verdict scenario eps ε confidence 1 − β`): the instances are
    /// `instances` i.i.d. uniform draws from the box instead of the per-parameter sampling, and
    /// the verdict is [`Verdict::All`]. `None`: the per-parameter sampling, no certificate.
    pub scenario: Option<Scenario>,
}

/// The largest instance count a scenario certificate may ask for.
pub const SCENARIO_MAX_INSTANCES: u64 = 1 << 20;

/// A scenario certificate's parameters.
///
/// For one fixed yes/no decision approved on all N i.i.d. instances, the probability that its
/// violation probability exceeds ε is at most (1 − ε)^N ≤ e^(−εN), so N ≥ ln(1/β)/ε gives
/// confidence 1 − β (the zero-violation case of Campi & Garatti 2008, "The exact feasibility
/// of randomized solutions of uncertain convex programs"). With d decision variables chosen
/// from the same instances, N ≥ (2/ε)(ln(1/β) + d) (Calafiore & Campi 2006, "The scenario
/// approach to robust control design").
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Scenario {
    /// The violation level ε in (0, 1).
    pub eps: f64,
    /// The confidence 1 − β in (0, 1).
    pub confidence: f64,
    /// The instance count N = [`scenario_count`]`(eps, confidence, 0)`.
    pub instances: u64,
}

impl Scenario {
    /// β = 1 − confidence.
    pub fn beta(&self) -> f64 {
        1.0 - self.confidence
    }

    /// The certificate a decision approved on all of `used` instances (drawn i.i.d. as
    /// declared) carries: β as declared, N = `used`, and ε = ln(1/β)/N, the smallest level the
    /// zero-violation bound gives for that N (the declared ε when `used` = N; larger when
    /// observations pruned instances away, since the kept draws are still i.i.d. uniform on
    /// the consistent part of the box).
    pub fn certificate(&self, used: usize) -> Certificate {
        #[expect(clippy::cast_precision_loss, reason = "instance counts are far below 2^52")]
        let n = used as f64;
        let eps = if used == 0 { 1.0 } else { (-(self.beta().ln()) / n).min(1.0) };
        Certificate { eps, beta: self.beta(), instances: used, declared_eps: self.eps }
    }
}

/// The guarantee of a decision approved on all N i.i.d. instances: with confidence 1 − β its
/// violation probability over the box's (uniform) distribution is at most ε.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
pub struct Certificate {
    /// The violation level ε the N instances give (ln(1/β)/N).
    pub eps: f64,
    /// β: the certificate fails with probability at most β.
    pub beta: f64,
    /// N: the instances the decision was approved on.
    pub instances: usize,
    /// The ε the spec asked for.
    pub declared_eps: f64,
}

impl std::fmt::Display for Certificate {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "scenario certificate: eps = {}, beta = {}, N = {} (a decision approved on all N i.i.d. uniform instances of the box is unsafe for at most eps of it with confidence 1 - beta; N >= ln(1/beta)/eps, Campi & Garatti 2008)",
            short(self.eps),
            short(self.beta),
            self.instances
        )
    }
}

/// A number with at most 6 significant digits, trailing zeros dropped.
fn short(v: f64) -> String {
    let s = format!("{v:.6}");
    let s = if v != 0.0 && v.abs() < 1e-3 { format!("{v:.3e}") } else { s };
    if s.contains('e') {
        return s;
    }
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// The smallest N with N ≥ ln(1/β)/ε (d = 0: one yes/no decision) or N ≥ (2/ε)(ln(1/β) + d)
/// (d > 0 decision variables), β = 1 − confidence. `eps` and `confidence` must lie in (0, 1);
/// otherwise, or when N would not fit a `u64`, `None`.
pub fn scenario_count(eps: f64, confidence: f64, d: u32) -> Option<u64> {
    let ok = |v: f64| v > 0.0 && v < 1.0;
    if !ok(eps) || !ok(confidence) {
        return None;
    }
    let ln_inv_beta = -(1.0 - confidence).ln();
    let n = if d == 0 { ln_inv_beta / eps } else { 2.0 / eps * (ln_inv_beta + f64::from(d)) };
    let n = n.ceil().max(1.0);
    #[expect(clippy::cast_possible_truncation, clippy::cast_sign_loss, reason = "finite, positive and below 2^63 (checked)")]
    (n.is_finite() && n < 9.0e18).then_some(n as u64)
}

/// Classifier kernels.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub enum Kernel {
    /// Radial basis function; `gamma` on standardised features, `None` = automatic.
    Rbf {
        /// Kernel width parameter.
        gamma: Option<f64>,
    },
    /// Linear kernel.
    Linear,
}

/// Classifier settings with defaults applied.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Classifier {
    /// Default: RBF with automatic γ.
    pub kernel: Kernel,
    /// Cost of misclassifying an unsafe point (C+). Default: 50.
    pub c_unsafe: f64,
    /// Cost of misclassifying a safe point (C−). Default: 1.
    pub c_safe: f64,
    /// Allowed false-negative rate. Default: 0.
    pub fn_target: f64,
    /// Simulated points closer than this (standardised units) to a real point are dropped.
    /// Default: 0.
    pub exclusion_radius: f64,
    /// Fraction of data held out to calibrate the FN = 0 threshold. Default: 0.2.
    pub calibration: f64,
}

/// Policy-search settings with defaults applied.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Search {
    /// Iterations. Default: 10.
    pub iterations: u32,
    /// Trust-region radius r on ‖Δθ‖. Default: 0.5.
    pub trust_region: f64,
    /// Step regularisation λ. Default: 1.
    pub regularization: f64,
    /// Required linearised safety margin m. Default: 0.
    pub margin: f64,
    /// States sampled per iteration. Default: 32.
    pub samples: u32,
}

/// A policy.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub enum Policy {
    /// A state → action table (discrete specs).
    Tabular,
    /// Expressions of state and θ.
    Expr {
        /// θ names with initial values.
        theta: Vec<(String, f64)>,
        /// `(action index, expression)` for each continuous action.
        actions: Vec<(usize, Expr)>,
        /// `(action index, σ)` Gaussian exploration noise.
        noise: Vec<(usize, f64)>,
    },
}

/// The search objective.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Objective {
    /// Minimise or maximise.
    pub sense: Sense,
    /// What is measured.
    pub kind: ObjectiveKind,
}

/// Objective forms.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub enum ObjectiveKind {
    /// Closed form over θ (real).
    Expr(Expr),
    /// Expected discounted return of rollouts from the start states.
    Return {
        /// Steps per rollout. Default: 1.
        horizon: u32,
        /// Discount factor in (0, 1]. Default: 1.
        discount: f64,
    },
}

/// A verification property.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Property {
    /// Its name (generated as `property_N` when not written).
    pub name: String,
    /// What to check.
    pub kind: PropertyKind,
    /// Where it was written.
    pub span: Span,
}

/// Property forms.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub enum PropertyKind {
    /// `Pmax/Pmin(path) cmp bound`.
    Prob {
        /// Max or min over schedulers.
        opt: Opt,
        /// The path formula.
        path: Path,
        /// Comparison.
        cmp: Cmp,
        /// Bound in [0, 1].
        bound: f64,
    },
    /// `Rmax/Rmin[reward](F target) cmp bound`.
    Reward {
        /// Max or min over schedulers.
        opt: Opt,
        /// Index into [`Model::rewards`].
        reward: usize,
        /// Target predicate.
        target: Expr,
        /// Comparison.
        cmp: Cmp,
        /// Bound.
        bound: f64,
    },
    /// False negatives of the safety function on held-out states.
    Heldout {
        /// Comparison.
        cmp: Cmp,
        /// Bound on the FN count.
        bound: f64,
        /// Held-out grid resolution per axis, if given.
        grid: Option<u32>,
    },
    /// The policy stays safe from every start state.
    PolicySafe {
        /// Steps to check; `None` = the objective's horizon.
        horizon: Option<u32>,
    },
    /// `policy safe horizon inf` (continuous models): the policy's closed loop stays safe
    /// forever — every start state lies in a set that the policy maps into itself for every
    /// plausible parameter and that holds no unsafe state.
    PolicySafeForever,
}

/// Path formulas.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub enum Path {
    /// `F [<= k] target`.
    Eventually {
        /// Step bound.
        bound: Option<u32>,
        /// Target predicate.
        target: Expr,
    },
    /// `stay U target`.
    Until {
        /// Must hold until the target.
        stay: Expr,
        /// Target predicate.
        target: Expr,
    },
}

/// Which shield a `shield { kind: … }` block asks for: the verifier's shields by name, or the
/// constrained-optimal policy's support.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum ShieldKind {
    /// The largest threshold relaxation whose verified worst case meets the bound.
    MostPermissive,
    /// Actions that keep the best reach-avoid value `Pmax(!unsafe U goal)` (needs a goal).
    GoalPreserving,
    /// Actions that do not raise `Pmin(F unsafe)`.
    ValuePreserving,
    /// Actions entering an unsafe-class state with probability at most δ.
    OneStep,
    /// Actions whose expected `Pmin(F unsafe)` after them is at most the bound.
    QminOneStep,
    /// "Best for this objective": the actions of the constrained-optimal policy (maximise
    /// `P(!unsafe U goal)` subject to `P(F unsafe) <= bound`, the occupancy LP).
    Best,
}

impl ShieldKind {
    /// Every kind, in the order the docs list them.
    pub const ALL: [ShieldKind; 6] = [
        ShieldKind::MostPermissive,
        ShieldKind::GoalPreserving,
        ShieldKind::ValuePreserving,
        ShieldKind::OneStep,
        ShieldKind::QminOneStep,
        ShieldKind::Best,
    ];

    /// The name as written in a spec (and as the verifier names its shields).
    pub fn name(self) -> &'static str {
        match self {
            ShieldKind::MostPermissive => "most_permissive",
            ShieldKind::GoalPreserving => "goal_preserving",
            ShieldKind::ValuePreserving => "value_preserving",
            ShieldKind::OneStep => "one_step",
            ShieldKind::QminOneStep => "qmin_one_step",
            ShieldKind::Best => "best",
        }
    }

    /// The kind named `name`, if any.
    pub fn from_name(name: &str) -> Option<ShieldKind> {
        ShieldKind::ALL.into_iter().find(|k| k.name() == name)
    }
}

/// A checked `shield { … }` block.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Shield {
    /// `bound: b`, the bound on the worst-case `P(F unsafe)` under the shield, if given.
    pub bound: Option<f64>,
    /// `kind: NAME`, if given (otherwise the recommended shield: the best reach-avoid value
    /// among the shields meeting the bound).
    pub kind: Option<ShieldKind>,
    /// `require …`: properties that must hold under the shield.
    pub require: Vec<Property>,
    /// Where the block was written.
    pub span: Span,
}

/// A checked spec.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Model {
    /// The spec's name.
    pub name: String,
    /// Discrete or continuous.
    pub kind: ModelKind,
    /// Negligible-effect threshold δ in (0, 1). Default: 1e-6.
    pub delta: f64,
    /// Named constants with their values (already folded into expressions).
    pub consts: Vec<(String, Value)>,
    /// Enum types.
    pub enums: Vec<EnumType>,
    /// State variables in declaration order.
    pub states: Vec<StateVar>,
    /// Actions in declaration order.
    pub actions: Vec<Action>,
    /// Unknown parameters.
    pub params: Vec<Param>,
    /// Guarded commands (discrete models).
    pub commands: Vec<Command>,
    /// Synchronised products of commands (imported models); their combinations are choices
    /// after those of [`Model::commands`], in this order.
    pub products: Vec<Product>,
    /// Next-state computation (continuous models).
    pub dynamics: Dynamics,
    /// Reward declarations.
    pub rewards: Vec<Reward>,
    /// Unsafe predicates: a state satisfying any of them is unsafe.
    pub unsafe_preds: Vec<Predicate>,
    /// Goal predicates.
    pub goals: Vec<Predicate>,
    /// Other labels.
    pub labels: Vec<Predicate>,
    /// Declared class regions (`safe NAME: …`, `critical NAME: …`) in declaration order.
    pub regions: Vec<Region>,
    /// Ensemble settings.
    pub ensemble: Ensemble,
    /// Classifier settings.
    pub classifier: Classifier,
    /// Policy-search settings.
    pub search: Search,
    /// The policy, if declared.
    pub policy: Option<Policy>,
    /// The objective, if declared.
    pub objective: Option<Objective>,
    /// Declared start states: `(state index, value)` lists (missing variables use `init`).
    pub starts: Vec<Vec<(usize, f64)>>,
    /// `init { pred }`: besides the start states (or instead of the `init` values), every
    /// valuation of the state variables satisfying this predicate is an initial state.
    pub init_pred: Option<Expr>,
    /// Verification properties of the open model (`verify { … }`).
    pub properties: Vec<Property>,
    /// The `shield { … }` block, if any.
    pub shield: Option<Shield>,
    /// Properties of the deployed system (`verify under shield { … }`): judged on the model
    /// restricted to the shield (and to the policy when one is given).
    pub deployed_properties: Vec<Property>,
}

impl Model {
    /// Index of the state variable with this name.
    pub fn state_index(&self, name: &str) -> Option<usize> {
        self.states.iter().position(|s| s.name == name)
    }

    /// Index of the action with this name.
    pub fn action_index(&self, name: &str) -> Option<usize> {
        self.actions.iter().position(|a| a.name() == name)
    }

    /// Index of the parameter with this name.
    pub fn param_index(&self, name: &str) -> Option<usize> {
        self.params.iter().position(|p| p.name == name)
    }

    /// The disjunction of all unsafe predicates (`false` when there are none).
    pub fn unsafe_expr(&self) -> Expr {
        disjunction(self.unsafe_preds.iter().map(|p| p.expr.clone()))
    }

    /// The disjunction of all goal predicates (`false` when there are none).
    pub fn goal_expr(&self) -> Expr {
        disjunction(self.goals.iter().map(|p| p.expr.clone()))
    }
}

/// `a | b | …`, or the literal `false` for no operands.
///
/// The operands are combined as a balanced tree (`(a | b) | (c | d)`), so that a spec with
/// thousands of `unsafe` declarations gives a tree only logarithmically deeper than its deepest
/// operand (every stage that consumes the tree recurses on it).
pub fn disjunction(exprs: impl IntoIterator<Item = Expr>) -> Expr {
    let mut level: Vec<Expr> = exprs.into_iter().collect();
    while level.len() > 1 {
        let mut next = Vec::with_capacity(level.len().div_ceil(2));
        let mut it = level.into_iter();
        while let Some(a) = it.next() {
            next.push(match it.next() {
                Some(b) => {
                    let span = a.span.join(b.span);
                    Expr { kind: ExprKind::Binary(BinOp::Or, Box::new(a), Box::new(b)), ty: Type::Bool, span }
                }
                None => a,
            });
        }
        level = next;
    }
    level.pop().unwrap_or(Expr { kind: ExprKind::Lit(Value::Bool(false)), ty: Type::Bool, span: Span::default() })
}
