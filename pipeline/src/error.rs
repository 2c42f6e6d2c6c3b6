//! The pipeline's one error type: every way a pipeline call can fail on its input (as opposed to
//! finding a violation, which is an outcome in a report). Each kind has a stable code; errors
//! with a place in a spec carry its file, line and column.

use safespec_lang::diagnostics::Diagnostic as SpecDiagnostic;

/// A spec that did not check: its diagnostics (rendered by the caller) and its source.
#[derive(Debug, Clone)]
pub struct SpecErrors {
    /// The file name the spec was read from.
    pub file: String,
    /// The spec's text.
    pub source: String,
    /// Every diagnostic of the file (errors and warnings).
    pub diagnostics: Vec<SpecDiagnostic>,
}

/// Why a pipeline call could not be carried out.
#[derive(Debug, thiserror::Error, miette::Diagnostic)]
pub enum Error {
    /// A file could not be read or is not UTF-8 text.
    #[error("{message}")]
    #[diagnostic(code(safespec::E0501), help("check the path and that the file is UTF-8 text"))]
    Read {
        /// The path (`-` for standard input).
        path: String,
        /// What went wrong, with the path.
        message: String,
    },
    /// An output file could not be written (nothing is left behind).
    #[error("cannot write `{path}`: {source}")]
    #[diagnostic(code(safespec::E0502), help("check that the directory exists and is writable"))]
    Write {
        /// The path.
        path: String,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// The spec has errors; its diagnostics say where.
    #[error("{}: the spec has errors", .0.file)]
    #[diagnostic(code(safespec::E0503), help("fix the diagnostics printed above"))]
    Spec(Box<SpecErrors>),
    /// The explicit MDP could not be built (an expression failed in a reachable state, a
    /// probability is out of range, the state space is too large).
    #[error("{}: error: {source}", located(file, *line_col))]
    #[diagnostic(code(safespec::E0504), help("the message names the state; check the guard and update there"))]
    Build {
        /// The spec file.
        file: String,
        /// Line and column of the offending expression, when known.
        line_col: Option<(usize, usize)>,
        /// The builder's error (boxed: it is large, and errors are the rare path).
        #[source]
        source: Box<safespec_compiler::mdp::BuildError>,
    },
    /// A compiled artifact was refused by the runtime's loader (format, version, hash, shape).
    #[error("{path}: {code}: {message}\n  help: {help}")]
    #[diagnostic(code(safespec::E0505))]
    Artifact {
        /// The artifact file.
        path: String,
        /// The runtime's stable code (`safespec::A0005` …).
        code: &'static str,
        /// The runtime's message.
        message: String,
        /// How to fix it.
        help: &'static str,
    },
    /// A simulator, ensemble or evaluation failed.
    #[error("{0}")]
    #[diagnostic(code(safespec::E0506))]
    Evaluation(String),
    /// A spec expression failed at run time (division by zero, a non-finite value), with its
    /// place in the spec.
    #[error("{file}:{line}:{column}: {message}")]
    #[diagnostic(code(safespec::E0508), help("guard the expression against this input, or narrow the declared ranges"))]
    EvaluationAt {
        /// The spec file.
        file: String,
        /// Line of the failing sub-expression.
        line: usize,
        /// Column of the failing sub-expression.
        column: usize,
        /// What failed.
        message: String,
    },
    /// The invariance analysis cannot run on this spec (a state that is not a bounded real, a
    /// discrete action label, no interval view of the dynamics, a grid too large).
    #[error("{0}")]
    #[diagnostic(code(safespec::E0560), help("the invariance analysis grids the declared real state box of a spec with expression dynamics; `--one-step` gives the one-step answer"))]
    Invariance(String),
    /// Any other invalid input or usage: a bad option value, a data file that does not match
    /// the spec, a spec kind the command does not take.
    #[error("{0}")]
    #[diagnostic(code(safespec::E0507))]
    Input(String),
    /// A PRISM model could not be parsed or translated; the place is in the PRISM file.
    #[error("{file}:{line}:{column}: error: {message}")]
    #[diagnostic(code(safespec::E0509), help("safespec imports PRISM DTMCs and MDPs; check the construct at this place"))]
    Prism {
        /// The PRISM file.
        file: String,
        /// Line (1-based).
        line: usize,
        /// Column (1-based).
        column: usize,
        /// What went wrong.
        message: String,
    },
    /// A PRISM property (`verify --prism --prop/--props`) that does not parse, is outside the
    /// supported subset, or names something the model does not have; the message starts with
    /// its own code (`safespec::E0580`–`E0589`) and the place is in the properties text.
    #[error("{file}:{line}:{column}: error: {message}")]
    #[diagnostic(code(safespec::E0580), help("safespec checks P and R operators over F, G and U with step bounds"))]
    Property {
        /// The properties file, or `--prop N` for the N-th `--prop`.
        file: String,
        /// Line (1-based).
        line: usize,
        /// Column (1-based).
        column: usize,
        /// What went wrong, with its code.
        message: String,
    },
    /// A PRISM model translated into a spec that does not check (an unsupported construct);
    /// the diagnostics are located in the translated text.
    #[error("{}: error: {}:", .0.file, .0.what)]
    #[diagnostic(code(safespec::E0510))]
    Imported(Box<ImportErrors>),
    /// A key file (`safespec keygen`) is missing, unreadable or malformed, or a key could not
    /// be generated.
    #[error("{path}: safespec::E0511: {message}\n  help: keys come from `safespec keygen --out DIR`: sign with `DIR/safespec.key`, trust `DIR/safespec.pub`")]
    #[diagnostic(code(safespec::E0511))]
    Key {
        /// The key file.
        path: String,
        /// What is wrong with it (never its contents).
        message: String,
    },
    /// `keygen` would replace an existing key file.
    #[error("{path}: safespec::E0512: a key file is already there; refusing to overwrite it\n  help: pass `--force` to replace the key pair (artifacts signed with the old key will not verify under the new public key)")]
    #[diagnostic(code(safespec::E0512))]
    KeyExists {
        /// The existing file.
        path: String,
    },
    /// A trusted key was given but the artifact has no signature file.
    #[error("{path}: safespec::E0513: no signature for `{artifact}`: with a trusted key only signed artifacts are accepted\n  help: sign it in CI with `safespec verify SPEC --artifact A --sign KEY` (writes `A.sig`), or name the signature with `--signature FILE`")]
    #[diagnostic(code(safespec::E0513))]
    SignatureMissing {
        /// Where the signature was looked for.
        path: String,
        /// The artifact it should sign.
        artifact: String,
    },
    /// A signature or public key was refused by the runtime's verifier (malformed, forged,
    /// another key's, or the artifact's bytes changed after signing).
    #[error("{path}: {code}: {message}\n  help: {help}")]
    #[diagnostic(code(safespec::E0514))]
    Signature {
        /// The signature file.
        path: String,
        /// The runtime's stable code (`safespec::A0009` … `A0011`).
        code: &'static str,
        /// The runtime's message.
        message: String,
        /// How to fix it.
        help: &'static str,
    },
    /// An artifact states something its spec determines differently (name, kind, variables):
    /// it was edited and re-sealed, or compiled from another spec version.
    #[error("{path}: safespec::E0515: the artifact does not match its spec: {what}\n  help: recompile it from this spec with `safespec compile`")]
    #[diagnostic(code(safespec::E0515))]
    ArtifactMismatch {
        /// The artifact file.
        path: String,
        /// What differs.
        what: String,
    },
    /// `--exact` was refused or stopped: too many undecided states, a probability that is not
    /// a fraction, or rational arithmetic past its budget (issue 17, `safespec_verifier::exact`).
    #[error("{file}: safespec::E0550: exact mode: {message}\n  help: drop `--exact` for sound float bounds, or shrink the model")]
    #[diagnostic(code(safespec::E0550))]
    Exact {
        /// The model file.
        file: String,
        /// What was refused and why.
        message: String,
    },
    /// Explicit-state building stopped at the state or memory limit (the default limits come
    /// from a fraction of physical memory, see `safespec_compiler::mdp::default_memory_budget`).
    #[error(
        "{file}: error: safespec::E0520: {source}\n  help: raise the limits with `--max-states N` and/or `--max-memory BYTES` \
         (suffixes K, M, G, T; the default is half of physical memory, at most 4G), or shrink the model (smaller constants or ranges)"
    )]
    #[diagnostic(code(safespec::E0520))]
    StateLimit {
        /// The spec or PRISM file.
        file: String,
        /// The builder's error ([`safespec_compiler::mdp::BuildError::TooManyStates`]).
        #[source]
        source: Box<safespec_compiler::mdp::BuildError>,
    },
    /// A size the user asked for (a flag, or a count declared in the spec) is past its limit:
    /// checked before anything is allocated or run, so that no input can exhaust memory or
    /// run for hours.
    #[error("safespec::E0530: {what} {value} exceeds the limit of {limit} ({why})\n  help: {help}")]
    #[diagnostic(code(safespec::E0530))]
    Limit {
        /// What was asked for, with its place: `--cells`, `specs/a.safe:3:12: ensemble grid` ….
        what: String,
        /// The value asked for.
        value: u128,
        /// The largest value allowed.
        limit: u128,
        /// Why the limit is there (the memory or time it stands for).
        why: String,
        /// How to get under it, or to raise it.
        help: String,
    },
    /// An output file is one of the command's own inputs (the same path, or the same file
    /// through a symbolic or hard link): nothing is written.
    #[error("safespec::E0531: `{output}` ({flag}) is the same file as `{input}` ({role}); refusing to write over it\n  help: write the output to another file")]
    #[diagnostic(code(safespec::E0531))]
    OutputIsInput {
        /// The output path.
        output: String,
        /// The flag that names it (`--out`, `-o`, `--svg` …).
        flag: String,
        /// The file it would replace.
        input: String,
        /// What that file is (`the spec`, `--observations`, or another output's flag).
        role: String,
    },
    /// A file to be rewritten in place (`fmt`) is read-only: it is left as it is.
    #[error("safespec::E0532: `{path}` is read-only; refusing to replace it\n  help: make it writable (`chmod u+w`), or print the result with `--stdout`")]
    #[diagnostic(code(safespec::E0532))]
    ReadOnly {
        /// The file.
        path: String,
    },
    /// The artifact's plausible parameter box is narrower than the spec declares, and the gate
    /// was not given observations that justify it: none, a file whose SHA-256 is not the one in
    /// the artifact's provenance, or one whose re-pruning gives a box the artifact's excludes.
    #[error("{path}: safespec::E0516: the plausible parameter box is not justified: {what}\n  help: {help}")]
    #[diagnostic(code(safespec::E0516))]
    PlausibleUnjustified {
        /// The artifact file.
        path: String,
        /// What is missing or disagrees.
        what: String,
        /// How to fix it.
        help: String,
    },
    /// `pareto` / constrained policies: an objective names a label the spec does not have.
    #[error("{file}: safespec::E0570: no label `{label}` in the spec (labels: {known})\n  help: name a declared `goal`/`unsafe` predicate or label, or `goal` / `unsafe` for all of them")]
    #[diagnostic(code(safespec::E0570))]
    ConstrainedLabel {
        /// The spec file.
        file: String,
        /// The missing label.
        label: String,
        /// The labels there are.
        known: String,
    },
    /// The constrained-optimal policy cannot be written as a policy table (it randomises
    /// between commands that share an action name).
    #[error("{file}: safespec::E0571: {message}")]
    #[diagnostic(code(safespec::E0571))]
    ConstrainedPolicy {
        /// The spec file.
        file: String,
        /// What cannot be expressed.
        message: String,
    },
    /// The constrained LP could not be solved (solver failure or numerical trouble).
    #[error("{file}: safespec::E0572: {message}\n  help: the model may be badly scaled (tiny probabilities next to large ones)")]
    #[diagnostic(code(safespec::E0572))]
    ConstrainedSolver {
        /// The spec file.
        file: String,
        /// The solver's message.
        message: String,
    },
    /// A bad constrained-policy option: a bound outside `[0, 1]`, too few Pareto points.
    #[error("{file}: safespec::E0573: {message}")]
    #[diagnostic(code(safespec::E0573))]
    ConstrainedInput {
        /// The spec file.
        file: String,
        /// What is wrong.
        message: String,
    },
    /// A policy that chooses an action the shield blocks, so there is no "shield + policy"
    /// system to judge deployed properties on.
    #[error("{policy}: safespec::E0600: the policy is not allowed by the shield of {file}: {message}\n  help: a deployed policy may only choose actions the shield allows (`safespec classes SPEC` lists them per state)")]
    #[diagnostic(code(safespec::E0600))]
    PolicyOutsideShield {
        /// The spec file.
        file: String,
        /// The policy file.
        policy: String,
        /// The first state where it leaves the shield.
        message: String,
    },
    /// A parametric discrete spec's interval MDP could not be built: a reachable state's
    /// parametric probabilities are not a distribution for every parameter value in the box
    /// (or a construct the interval builder does not take).
    #[error("{}: error: safespec::E0605: {source}\n  help: the probabilities of each command must lie in [0, 1] and sum to 1 for every parameter value in the declared box: narrow the box or correct the probabilities", located(file, *line_col))]
    #[diagnostic(code(safespec::E0605))]
    Robust {
        /// The spec file.
        file: String,
        /// Line and column of the offending command, when known.
        line_col: Option<(usize, usize)>,
        /// The interval builder's error.
        #[source]
        source: Box<safespec_compiler::mdp::interval::IntervalError>,
    },
    /// `regions --property NAME` names no property of the spec, or one that parameter
    /// regions cannot judge (not a probability bound).
    #[error("{file}: safespec::E0606: {message}\n  help: name a `Pmax`/`Pmin` property of the spec's `verify {{ … }}` block (`safespec verify SPEC` lists them)")]
    #[diagnostic(code(safespec::E0606))]
    RegionsProperty {
        /// The spec file.
        file: String,
        /// What is wrong.
        message: String,
    },
    /// A command that does not take parametric discrete specs yet (probabilities that depend
    /// on parameters or are intervals), or a robust option on a spec that is not parametric.
    #[error("{file}: safespec::E0607: {message}")]
    #[diagnostic(code(safespec::E0607))]
    Parametric {
        /// The spec file.
        file: String,
        /// What was refused and what to use instead.
        message: String,
    },
    /// A map shard document (`map --shard I/N`) that cannot be read as one: not JSON of the
    /// shard format, another version, or cells that do not fill the rows it claims.
    #[error("{path}: safespec::E0591: {message}\n  help: shard files are written by `safespec map SPEC --shard I/N --out FILE`")]
    #[diagnostic(code(safespec::E0591))]
    ShardFile {
        /// The shard file.
        path: String,
        /// What is wrong with it.
        message: String,
    },
    /// Map shards that do not put together into the map asked for: of another spec, grid or
    /// mode, of different shard counts, given twice, or missing.
    #[error("{path}: safespec::E0592: {message}\n  help: merge every shard 1/N … N/N of one `map SPEC --grid G [--true] --shard I/N` run, with the same spec, --grid and --true")]
    #[diagnostic(code(safespec::E0592))]
    ShardMismatch {
        /// The shard file (the first one when a shard is missing).
        path: String,
        /// What does not fit.
        message: String,
    },
    /// `import` would print a spec with more commands than it prints: a synchronised product
    /// stands for every combination of its parts' commands, and its text grows with them.
    #[error("{file}: safespec::E0619: the imported spec stands for {commands} commands, more than the {limit} `import` prints\n  help: check the model directly with `safespec verify --prism {file}` (its products are built state by state, never printed), or shrink the model's constants")]
    #[diagnostic(code(safespec::E0619))]
    ImportTooLarge {
        /// The PRISM file.
        file: String,
        /// Commands the printed spec would hold (saturating).
        commands: usize,
        /// Most commands `import` prints.
        limit: usize,
    },
    /// A parametric discrete spec asks `compile` / `run` for something robust artifacts do
    /// not provide yet (a `--policy` file, a shield `require`, `kind: best`).
    #[error("{file}: safespec::E0608: {message}")]
    #[diagnostic(code(safespec::E0608))]
    RobustArtifact {
        /// The spec file.
        file: String,
        /// What was refused and what to use instead.
        message: String,
    },
    /// A discrete observation file (`prune`, `run --observations`) that cannot be read: not
    /// `state…,action,next…` rows of the spec's variables, a state the model does not reach,
    /// an action not enabled there, or a successor it cannot reach.
    #[error("{path}: safespec::E0609: {message}\n  help: discrete observations are written by `safespec sample-observations SPEC`: a header `x,y,action,x_next,y_next` then one row per transition")]
    #[diagnostic(code(safespec::E0609))]
    DiscreteObservations {
        /// The observation file, with `:line` where known.
        path: String,
        /// What is wrong.
        message: String,
    },
    /// `prune --confidence` outside (0, 1).
    #[error("safespec::E0597: --confidence {value}: expected a number strictly between 0 and 1 (e.g. 0.99)")]
    #[diagnostic(code(safespec::E0597))]
    PruneConfidence {
        /// The value given.
        value: f64,
    },
    /// Discrete observations that no parameter value of the declared box explains at the
    /// stated confidence (the data contradict the model, or a rare chance at level 1 − confidence).
    #[error("{file}: safespec::E0598: {message}\n  help: check that the observations come from this system; a higher --confidence keeps more of the box")]
    #[diagnostic(code(safespec::E0598))]
    PruneEmpty {
        /// The spec file.
        file: String,
        /// What contradicts what.
        message: String,
    },
}

/// A translated PRISM model whose spec text does not check.
#[derive(Debug, Clone)]
pub struct ImportErrors {
    /// The PRISM file.
    pub file: String,
    /// What failed, e.g. `the imported spec does not check (unsupported construct?)`.
    pub what: &'static str,
    /// The translated spec text.
    pub text: String,
    /// Its diagnostics.
    pub diagnostics: Vec<SpecDiagnostic>,
}

/// `file:line:col` or `file`.
fn located(file: &str, line_col: Option<(usize, usize)>) -> String {
    match line_col {
        Some((l, c)) => format!("{file}:{l}:{c}"),
        None => file.to_string(),
    }
}

impl Error {
    /// An invalid-input error with a message.
    pub fn input(message: impl Into<String>) -> Self {
        Error::Input(message.into())
    }

    /// An evaluation error from anything displayable.
    pub fn eval(e: impl std::fmt::Display) -> Self {
        Error::Evaluation(e.to_string())
    }

    /// A simulator error located in `spec` when it carries a span.
    pub fn sim(spec: &crate::Spec, e: &safespec_compiler::sim::SimError) -> Self {
        match e.span() {
            Some(span) => {
                let (line, column) = spec.line_col(span.start);
                Error::EvaluationAt { file: spec.file.clone(), line, column, message: e.to_string() }
            }
            None => Error::eval(e),
        }
    }

    /// The same error with `prefix: ` in front of its message (the file it concerns); errors
    /// that already name their place are returned unchanged.
    #[must_use]
    pub fn context(self, prefix: &str) -> Self {
        match self {
            Error::Input(m) => Error::Input(format!("{prefix}: {m}")),
            Error::Evaluation(m) => Error::Evaluation(format!("{prefix}: {m}")),
            other => other,
        }
    }
}

/// The pipeline's result type.
pub type Result<T, E = Error> = std::result::Result<T, E>;
