//! The untyped syntax tree of a spec, exactly as written, with a span on every node.
#![expect(missing_docs, reason = "enum-variant fields are named after the syntax they hold; each variant's doc shows that syntax")]
//!
//! Spans are location metadata only: [`Span`] compares equal to every other span, so that `==`
//! on AST nodes is *structural* (this is what `parse(fmt(spec)) == parse(spec)` relies on).

use serde::Serialize;

/// A byte range in the source text.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct Span {
    /// Offset of the first byte.
    pub start: usize,
    /// Offset one past the last byte.
    pub end: usize,
}

impl PartialEq for Span {
    fn eq(&self, _other: &Self) -> bool {
        true
    }
}

impl Span {
    /// A span from `start` to `end` (byte offsets).
    pub fn new(start: usize, end: usize) -> Self {
        Span { start, end }
    }

    /// The smallest span covering both.
    pub fn join(self, other: Span) -> Span {
        Span { start: self.start.min(other.start), end: self.end.max(other.end) }
    }

    /// Length in bytes.
    pub fn len(&self) -> usize {
        self.end.saturating_sub(self.start)
    }

    /// True for an empty span.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

impl From<Span> for miette::SourceSpan {
    fn from(s: Span) -> Self {
        miette::SourceSpan::new(s.start.into(), s.len())
    }
}

/// An identifier with its location.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Ident {
    /// The name as written.
    pub name: String,
    /// Where it was written.
    pub span: Span,
}

impl Ident {
    /// An identifier without a meaningful location (for generated ASTs).
    pub fn synthetic(name: &str) -> Self {
        Ident { name: name.to_string(), span: Span::default() }
    }
}

/// A whole spec file.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Spec {
    /// The name after `spec`.
    pub name: Ident,
    /// Top-level items in source order.
    pub items: Vec<Item>,
}

/// One top-level declaration or block.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Item {
    /// What the item is.
    pub kind: ItemKind,
    /// The item's full extent.
    pub span: Span,
}

/// The kinds of top-level items.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub enum ItemKind {
    /// `const NAME [: type] = expr`
    Const { name: Ident, ty: Option<ScalarType>, value: Expr },
    /// `formula NAME = expr` — a macro over state variables.
    Formula { name: Ident, value: Expr },
    /// `state NAME: type [init expr] [unit "…"]`
    State { name: Ident, ty: VarType, init: Option<Expr>, unit: Option<String> },
    /// `action a, b, c` — discrete action labels.
    ActionLabels { names: Vec<Ident> },
    /// `action NAME: real in [lo, hi] [unit "…"]` — a continuous action variable.
    ActionVar { name: Ident, lo: Expr, hi: Expr, unit: Option<String> },
    /// `param NAME: real in [lo, hi] [true v] [unit "…"]` — an unknown simulator parameter.
    Param { name: Ident, lo: Expr, hi: Expr, true_value: Option<Expr>, unit: Option<String> },
    /// `delta expr` — the negligible-effect threshold.
    Delta { value: Expr },
    /// `transitions { [a] guard -> p: (x' = e) + … }`; `products` are synchronised products of
    /// commands that importers build (no surface syntax of their own: the text shows each as
    /// the commands it stands for, after `commands`, see [`Product::expand`]).
    Transitions { commands: Vec<Command>, products: Vec<Product> },
    /// `dynamics { x' = expr … }`
    Dynamics { assignments: Vec<Assignment> },
    /// `simulate SCENE { arg = expr, … }`
    Simulate { scene: Ident, args: Vec<Setting> },
    /// `reward [NAME:] expr` or `reward [NAME:] { [a] guard : value … }`
    Reward { name: Option<Ident>, body: RewardBody },
    /// `unsafe [NAME:] expr`
    Unsafe { name: Option<Ident>, pred: Expr },
    /// `goal [NAME:] expr`
    Goal { name: Option<Ident>, pred: Expr },
    /// `label NAME = expr`
    Label { name: Ident, pred: Expr },
    /// `safe NAME: expr` or `critical NAME: expr`: a declared class region, a claim the
    /// verifier checks against the derived classes.
    Region { class: RegionClass, name: Ident, pred: Expr },
    /// `ensemble { … }`
    Ensemble { items: Vec<EnsembleItem> },
    /// `classifier { key = value, … }`
    Classifier { settings: Vec<Setting> },
    /// `search { key = value, … }`
    Search { settings: Vec<Setting> },
    /// `policy tabular` or `policy { theta …; u = expr; noise u = σ }`
    Policy { body: PolicyBody },
    /// `objective minimize|maximize expr|return …`
    Objective { sense: Sense, body: ObjectiveBody },
    /// `start { x = 1.0, … }`
    Start { values: Vec<Setting> },
    /// `init { pred }`: the initial states are every valuation of the (discrete) state
    /// variables that satisfies `pred` (PRISM's `init … endinit`).
    Init { pred: Expr },
    /// `verify { name: property … }`
    Verify { properties: Vec<Property> },
    /// `shield { bound: b; kind: NAME; require [NAME:] property … }`: the shield a deployment
    /// uses and what must still hold under it.
    Shield { items: Vec<ShieldItem> },
    /// `verify under shield { name: property … }`: properties of the deployed system (the
    /// model restricted to the shield, and to the policy when one is given).
    VerifyUnderShield { properties: Vec<Property> },
}

/// One entry of a `shield { … }` block.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub enum ShieldItem {
    /// `bound: expr` — the bound on the worst-case `P(F unsafe)` under the shield.
    Bound { value: Expr, span: Span },
    /// `kind: NAME` — which shield (`most_permissive`, `goal_preserving`, …).
    Kind { name: Ident, span: Span },
    /// `require [NAME:] property` — a property that must hold under the shield.
    Require { property: Box<Property>, span: Span },
}

/// Scalar types for constants.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum ScalarType {
    /// Integer.
    Int,
    /// Real number.
    Real,
    /// Boolean.
    Bool,
}

/// The declared type of a state variable.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub enum VarType {
    /// `bool`
    Bool,
    /// `int in [lo, hi]`
    Int { lo: Expr, hi: Expr },
    /// `real in [lo, hi]`
    Real { lo: Expr, hi: Expr },
    /// `{a, b, c}`
    Enum { variants: Vec<Ident> },
}

/// A guarded command: `[action] guard -> branches`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Command {
    /// The action label, `None` for `[]`.
    pub action: Option<Ident>,
    /// When the command is enabled.
    pub guard: Expr,
    /// Probabilistic branches.
    pub branches: Vec<Branch>,
    /// The command's extent.
    pub span: Span,
}

/// The synchronous product of commands on one action (PRISM's parallel composition): every
/// choice of one command per part stands for one command labelled `action`, whose guard is
/// the conjunction of the chosen guards and whose branches are every combination of their
/// branches (probabilities multiplied, updates joined; the parts update disjoint variables).
/// The checker keeps the parts ([`crate::model::Product`]) so that an explicit build forms
/// only the combinations enabled in each state instead of all of them.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Product {
    /// The shared action label.
    pub action: Ident,
    /// Per synchronising component, its commands on `action` (each labelled `action`).
    pub parts: Vec<Vec<Command>>,
    /// The product's extent.
    pub span: Span,
}

impl Product {
    /// The number of commands the product stands for (saturating).
    pub fn len(&self) -> usize {
        self.parts.iter().fold(1usize, |n, p| n.saturating_mul(p.len()))
    }

    /// Whether the product stands for no command (a part without commands).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The commands the product stands for, the first part varying slowest; each command's
    /// branches likewise (the first part's branch varying slowest), probabilities multiplied
    /// left to right with omitted ones (probability 1) left out.
    pub fn expand(&self) -> Vec<Command> {
        let mut combos: Vec<Vec<&Command>> = vec![Vec::new()];
        for part in &self.parts {
            combos = combos.iter().flat_map(|c| part.iter().map(move |x| c.iter().copied().chain([x]).collect())).collect();
        }
        combos.into_iter().map(|combo| self.command(&combo)).collect()
    }

    fn command(&self, combo: &[&Command]) -> Command {
        let and = |a: Expr, b: &Expr| Expr::synthetic(ExprKind::Binary(BinOp::And, Box::new(a), Box::new(b.clone())));
        let guard = combo
            .iter()
            .skip(1)
            .fold(combo.first().map_or(Expr::synthetic(ExprKind::Bool(true)), |c| c.guard.clone()), |g, c| and(g, &c.guard));
        let mut branches = vec![Branch { prob: None, upper: None, updates: Vec::new(), span: Span::default() }];
        for c in combo {
            branches = branches
                .iter()
                .flat_map(|b| {
                    c.branches.iter().map(move |d| {
                        let prob = match (&b.prob, &d.prob) {
                            (None, x) | (x, None) => x.clone(),
                            (Some(p), Some(q)) => {
                                Some(Expr::synthetic(ExprKind::Binary(BinOp::Mul, Box::new(p.clone()), Box::new(q.clone()))))
                            }
                        };
                        let updates = b.updates.iter().chain(&d.updates).cloned().collect();
                        // Interval branches are refused in products by the checker.
                        Branch { prob, upper: None, updates, span: Span::default() }
                    })
                })
                .collect();
        }
        Command { action: Some(self.action.clone()), guard, branches, span: self.span }
    }
}

/// `p: (x' = e) & (y' = f)`; `prob` is `None` when omitted (probability 1). An interval
/// branch `[lo, hi]: …` has `prob = Some(lo)` and `upper = Some(hi)`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Branch {
    /// The branch probability (the lower end of an interval branch).
    pub prob: Option<Expr>,
    /// The upper end of an interval probability `[prob, upper]` (PRISM interval MDPs).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub upper: Option<Expr>,
    /// Assignments to next-state variables; empty means `true` (no change).
    pub updates: Vec<Assignment>,
    /// The branch's extent.
    pub span: Span,
}

/// `x' = expr`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Assignment {
    /// The primed variable.
    pub target: Ident,
    /// Its new value.
    pub value: Expr,
    /// The assignment's extent.
    pub span: Span,
}

/// `key = expr`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Setting {
    /// The key.
    pub key: Ident,
    /// The value.
    pub value: Expr,
}

/// The body of a reward declaration.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub enum RewardBody {
    /// A single expression over state, action, next state and parameters.
    Expr(Expr),
    /// A PRISM-like reward structure.
    Struct(Vec<RewardItem>),
}

/// `[a] guard : value`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RewardItem {
    /// `None`: a state reward; `Some(None)`: `[]`; `Some(Some(a))`: `[a]` transition reward.
    pub action: Option<Option<Ident>>,
    /// When the reward applies.
    pub guard: Expr,
    /// How much.
    pub value: Expr,
    /// The item's extent.
    pub span: Span,
}

/// One entry of an `ensemble` block.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub enum EnsembleItem {
    /// `p: grid 64`
    Sample { param: Ident, sampling: Sampling, span: Span },
    /// `verdict all | sound | fraction >= s`
    Verdict { verdict: VerdictSyntax, span: Span },
    /// `perturb N radius { x = r, … }`
    Perturb { count: Expr, radii: Vec<Setting>, span: Span },
    /// `observation_noise σ`
    ObservationNoise { value: Expr, span: Span },
    /// `seed n`
    Seed { value: Expr, span: Span },
}

/// Per-parameter sampling of the ensemble.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub enum Sampling {
    /// All 2^k corners of the box (here: both ends of the range).
    Corners,
    /// N evenly spaced values.
    Grid(Expr),
    /// N Latin-hypercube samples.
    Latin(Expr),
    /// N Sobol samples.
    Sobol(Expr),
}

/// The ensemble verdict as written.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub enum VerdictSyntax {
    /// Safe only if every instance is safe.
    All,
    /// Decided for every parameter value by interval arithmetic.
    Sound,
    /// Safe if at least this fraction of instances is safe.
    Fraction(Expr),
    /// `scenario eps ε confidence 1 − β`: safe only if every one of N i.i.d. instances is
    /// safe, N from the scenario bound.
    Scenario {
        /// The violation level ε.
        eps: Expr,
        /// The confidence 1 − β.
        confidence: Expr,
    },
}

/// The policy as written.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub enum PolicyBody {
    /// A state → action table (discrete specs).
    Tabular,
    /// Parameterised expressions.
    Params(Vec<PolicyItem>),
}

/// One entry of a policy block.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub enum PolicyItem {
    /// `theta a = 1, b = 2` — policy parameters with initial values.
    Theta(Vec<Setting>),
    /// `u = expr` — the action as a function of state and θ.
    Action(Setting),
    /// `noise u = σ` — Gaussian exploration noise.
    Noise(Setting),
}

/// The class a declared region claims for its states.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RegionClass {
    /// `safe NAME: pred`: every state of the region is derived safe.
    Safe,
    /// `critical NAME: pred`: every state of the region is derived critical or unsafe.
    Critical,
}

impl RegionClass {
    /// The keyword as written in a spec.
    pub fn keyword(self) -> &'static str {
        match self {
            RegionClass::Safe => "safe",
            RegionClass::Critical => "critical",
        }
    }
}

/// Minimise or maximise.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Sense {
    /// Smaller is better.
    Minimize,
    /// Larger is better.
    Maximize,
}

/// What the objective measures.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub enum ObjectiveBody {
    /// A closed-form expression over θ.
    Expr(Expr),
    /// Expected discounted return of rollouts.
    Return { horizon: Option<Expr>, discount: Option<Expr> },
}

/// A named verification property.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Property {
    /// Optional name.
    pub name: Option<Ident>,
    /// The property.
    pub kind: PropertyKind,
    /// The property's extent.
    pub span: Span,
}

/// The kinds of verification properties.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub enum PropertyKind {
    /// `Pmax(path) <= b`
    Prob { opt: Opt, path: PathFormula, cmp: Cmp, bound: Expr },
    /// `Rmin[name](F target) <= b`
    Reward { opt: Opt, reward: Option<Ident>, target: Expr, cmp: Cmp, bound: Expr },
    /// `heldout fn == 0 [grid N]`
    Heldout { cmp: Cmp, bound: Expr, grid: Option<Expr> },
    /// `policy safe [horizon N]`
    PolicySafe { horizon: Option<Expr> },
}

/// Max or min over schedulers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Opt {
    /// Worst/best case maximum.
    Max,
    /// Minimum.
    Min,
}

/// Path formulas for probability properties.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub enum PathFormula {
    /// `F [<= k] target`
    Eventually { bound: Option<Expr>, target: Expr },
    /// `stay U target`
    Until { stay: Expr, target: Expr },
}

/// Comparison operators in properties.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Cmp {
    /// `<`
    Lt,
    /// `<=`
    Le,
    /// `>`
    Gt,
    /// `>=`
    Ge,
    /// `==`
    Eq,
}

impl Cmp {
    /// The operator as written.
    pub fn as_str(self) -> &'static str {
        match self {
            Cmp::Lt => "<",
            Cmp::Le => "<=",
            Cmp::Gt => ">",
            Cmp::Ge => ">=",
            Cmp::Eq => "==",
        }
    }

    /// Whether `value cmp bound` holds.
    pub fn holds(self, value: f64, bound: f64) -> bool {
        match self {
            Cmp::Lt => value < bound,
            Cmp::Le => value <= bound,
            Cmp::Gt => value > bound,
            Cmp::Ge => value >= bound,
            Cmp::Eq => value == bound,
        }
    }
}

/// An expression with its location.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Expr {
    /// The expression.
    pub kind: ExprKind,
    /// Its extent.
    pub span: Span,
}

impl Expr {
    /// An expression without a meaningful location (for generated ASTs).
    pub fn synthetic(kind: ExprKind) -> Self {
        Expr { kind, span: Span::default() }
    }
}

/// Expression forms.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub enum ExprKind {
    /// A numeric literal; `text` is kept as written so that formatting never changes it.
    Number { text: String, value: f64, is_int: bool },
    /// `true` / `false`
    Bool(bool),
    /// A name.
    Var(String),
    /// `x'`
    Primed(String),
    /// The union of all `unsafe` predicates (properties only).
    UnsafeAtom,
    /// The union of all `goal` predicates (properties only).
    GoalAtom,
    /// `-e`, `!e`
    Unary(UnOp, Box<Expr>),
    /// `a op b`
    Binary(BinOp, Box<Expr>, Box<Expr>),
    /// `f(a, b)`
    Call(Ident, Vec<Expr>),
    /// `if c then a else b`
    If(Box<Expr>, Box<Expr>, Box<Expr>),
}

/// Unary operators.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum UnOp {
    /// Arithmetic negation.
    Neg,
    /// Logical not.
    Not,
}

/// Binary operators.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum BinOp {
    /// `=>`
    Implies,
    /// `|`
    Or,
    /// `&`
    And,
    /// `==`
    Eq,
    /// `!=`
    Ne,
    /// `<`
    Lt,
    /// `<=`
    Le,
    /// `>`
    Gt,
    /// `>=`
    Ge,
    /// `+`
    Add,
    /// `-`
    Sub,
    /// `*`
    Mul,
    /// `/`
    Div,
    /// `^`
    Pow,
}

impl BinOp {
    /// The operator as written.
    pub fn as_str(self) -> &'static str {
        match self {
            BinOp::Implies => "=>",
            BinOp::Or => "|",
            BinOp::And => "&",
            BinOp::Eq => "==",
            BinOp::Ne => "!=",
            BinOp::Lt => "<",
            BinOp::Le => "<=",
            BinOp::Gt => ">",
            BinOp::Ge => ">=",
            BinOp::Add => "+",
            BinOp::Sub => "-",
            BinOp::Mul => "*",
            BinOp::Div => "/",
            BinOp::Pow => "^",
        }
    }

    /// Binding strength (higher binds tighter); shared by the parser and the formatter.
    pub fn precedence(self) -> u8 {
        match self {
            BinOp::Implies => 1,
            BinOp::Or => 2,
            BinOp::And => 3,
            BinOp::Eq | BinOp::Ne | BinOp::Lt | BinOp::Le | BinOp::Gt | BinOp::Ge => 5,
            BinOp::Add | BinOp::Sub => 6,
            BinOp::Mul | BinOp::Div => 7,
            BinOp::Pow => 9,
        }
    }

    /// Right-associative operators (`=>`, `^`).
    pub fn right_assoc(self) -> bool {
        matches!(self, BinOp::Implies | BinOp::Pow)
    }
}

impl UnOp {
    /// Binding strength: `!` binds looser than comparisons, `-` looser than `^` only.
    pub fn precedence(self) -> u8 {
        match self {
            UnOp::Not => 4,
            UnOp::Neg => 8,
        }
    }
}
