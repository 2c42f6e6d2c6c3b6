//! Binding a spec whose dynamics are `simulate traverse { … }` to the learning task.
//!
//! * **State variables** are either *observables* the scene fills after each control period
//!   ([`OBSERVABLES`]; the reward and the fixed rule read them) or *course variables* (any other
//!   name): a training episode draws each course variable uniformly from its declared range,
//!   and every `start { … }` block is one held-out course.
//! * **Scene arguments** are evaluated per episode from the course variables and the
//!   parameters; the robot arguments (`mass`, `com_offset`, `friction`) once per ensemble
//!   instance for the shield and at the parameters' `true` values for the "real" robot. Course
//!   arguments may not depend on unknown parameters (the shield re-parameterises the robot of
//!   the one terrain it sees).
//! * **Rewards**: each `reward NAME: expr` over the observables' next values (`abs_pitch'`, …)
//!   is one weighting; **the fixed rule** is the `policy { c = … }` expression over the
//!   observables; **learner and shield settings** are the scene arguments `backup`,
//!   `shield_horizon`, `q_alpha`, `q_epsilon`, `q_gamma` and `mode_damping`.

use crate::instances;
use crate::rl::shield::Shield;
use crate::scene::Error;
use crate::traverse::{Course, RobotParams, Strictness, TraverseParams, N_CONFIGS};
use safespec_lang::eval::{eval, Env};
use safespec_lang::model::{Domain, Dynamics, Expr, ExprKind, Model, Policy, RewardKind, Type, Value, Verdict};

/// State variable names the scene fills (after each control period).
pub const OBSERVABLES: [&str; 10] = ["pitch", "abs_pitch", "roll", "speed", "changed", "roughness", "danger", "rise", "drop", "config"];

/// Observable values in [`OBSERVABLES`] order.
pub type Observed = [f64; OBSERVABLES.len()];

#[derive(Debug, Clone, Copy, PartialEq)]
enum Role {
    Observable(usize),
    Course { lo: f64, hi: f64 },
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Field {
    Config,
    Course,
    Scale,
    StepUp,
    StepDown,
    Pallet,
    Log,
    Ramp,
    Mass,
    ComOffset,
    Friction,
    Speed,
    Period,
    FlipLimit,
    Backup,
    Horizon,
    Alpha,
    Epsilon,
    Gamma,
    Damping,
}

impl Field {
    fn from_name(name: &str) -> Option<Field> {
        Some(match name {
            "config" => Field::Config,
            "course" => Field::Course,
            "obstacle_scale" => Field::Scale,
            "step_up" => Field::StepUp,
            "step_down" => Field::StepDown,
            "pallet" => Field::Pallet,
            "log" => Field::Log,
            "ramp" => Field::Ramp,
            "mass" => Field::Mass,
            "com_offset" => Field::ComOffset,
            "friction" => Field::Friction,
            "speed" => Field::Speed,
            "period" => Field::Period,
            "flip_limit" => Field::FlipLimit,
            "backup" => Field::Backup,
            "shield_horizon" => Field::Horizon,
            "q_alpha" => Field::Alpha,
            "q_epsilon" => Field::Epsilon,
            "q_gamma" => Field::Gamma,
            "mode_damping" => Field::Damping,
            _ => return None,
        })
    }

    fn robot(self) -> bool {
        matches!(self, Field::Mass | Field::ComOffset | Field::Friction)
    }

    /// Arguments that are settings of the learner or the shield, not of an episode.
    fn setting(self) -> bool {
        matches!(self, Field::Config | Field::Backup | Field::Horizon | Field::Alpha | Field::Epsilon | Field::Gamma | Field::Damping)
    }
}

/// Q-learning settings (the spec's scene arguments, with defaults).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QSettings {
    /// Step size α (split over the active tiles). Default 0.1.
    pub alpha: f64,
    /// ε-greedy exploration rate. Default 0.15.
    pub epsilon: f64,
    /// Discount per control period. Default 0.9.
    pub gamma: f64,
    /// Mode-change damping: switching must beat staying by this much. Default 0.
    pub damping: f64,
}

/// A traverse spec, bound.
#[derive(Debug, Clone)]
pub struct Task {
    roles: Vec<Role>,
    types: Vec<Type>,
    args: Vec<(Field, Expr)>,
    true_params: Vec<f64>,
    /// The reward weightings: `(name, expression)`.
    pub rewards: Vec<(String, Expr)>,
    rule: Option<Expr>,
    /// Q-learning settings.
    pub settings: QSettings,
    /// The shield built from the spec's ensemble.
    pub shield: Shield,
    /// Held-out courses: course-variable assignments (full state vectors, observables 0).
    pub heldout: Vec<Vec<f64>>,
}

fn unsupported(msg: impl Into<String>) -> Error {
    Error::Unsupported(msg.into())
}

fn uses_param(e: &Expr) -> bool {
    match &e.kind {
        ExprKind::Param(_) => true,
        ExprKind::Lit(_) | ExprKind::State(_) | ExprKind::Next(_) | ExprKind::Action(_) | ExprKind::Theta(_) => false,
        ExprKind::Unary(_, a) => uses_param(a),
        ExprKind::Binary(_, a, b) => uses_param(a) || uses_param(b),
        ExprKind::Call(_, args) => args.iter().any(uses_param),
        ExprKind::If(c, a, b) => uses_param(c) || uses_param(a) || uses_param(b),
    }
}

fn to_value(v: f64, ty: Type) -> Value {
    match ty {
        Type::Real => Value::Real(v),
        Type::Int => Value::Int(v.round() as i64),
        Type::Bool => Value::Bool(v != 0.0),
        Type::Enum(e) => Value::Enum(e, v.round().max(0.0) as usize),
    }
}

impl Task {
    /// Bind a checked model whose dynamics are `simulate traverse { … }`.
    pub fn from_model(model: &Model) -> Result<Task, Error> {
        let Dynamics::Scene(scene) = &model.dynamics else {
            return Err(Error::NotAScene(model.name.clone()));
        };
        if scene.name != "traverse" {
            return Err(unsupported(format!("`safespec train` needs `simulate traverse`, not `{}`", scene.name)));
        }
        let mut roles = Vec::new();
        for s in &model.states {
            let role = match OBSERVABLES.iter().position(|&o| o == s.name) {
                Some(k) => Role::Observable(k),
                None => match s.domain {
                    Domain::Real { lo, hi } => Role::Course { lo, hi },
                    Domain::Int { lo, hi } => Role::Course { lo: lo as f64, hi: hi as f64 },
                    _ => return Err(unsupported(format!("course variable `{}` must be a real or int range", s.name))),
                },
            };
            roles.push(role);
        }
        let mut args = Vec::new();
        for (name, expr) in &scene.args {
            let field = Field::from_name(name).ok_or_else(|| Error::UnknownArgument { scene: scene.name.clone(), arg: name.clone() })?;
            if !field.robot() && uses_param(expr) {
                return Err(unsupported(format!(
                    "scene argument `{name}` depends on an unknown parameter; only `mass`, `com_offset` and `friction` may (the shield re-parameterises the robot, not the terrain)"
                )));
            }
            args.push((field, expr.clone()));
        }
        let rewards: Vec<(String, Expr)> = model
            .rewards
            .iter()
            .enumerate()
            .map(|(i, r)| match &r.body {
                RewardKind::Expr(e) => Ok((r.name.clone().unwrap_or_else(|| format!("reward_{}", i + 1)), e.clone())),
                RewardKind::Struct(_) => Err(unsupported("a traverse reward must be an expression, not a `{ … }` structure")),
            })
            .collect::<Result<_, _>>()?;
        if rewards.is_empty() {
            return Err(unsupported("the spec declares no `reward` (the Q-learner needs one)"));
        }
        let rule = match &model.policy {
            Some(Policy::Expr { actions, .. }) => actions.first().map(|(_, e)| e.clone()),
            _ => None,
        };
        if model.ensemble.verdict == Verdict::Sound {
            return Err(unsupported("verdict `sound` needs a proof for every parameter value, which a sampled physics scene cannot give"));
        }
        let true_params = instances::true_values(model)?;
        let mut task = Task {
            roles,
            types: model.states.iter().map(|s| s.ty).collect(),
            args,
            true_params,
            rewards,
            rule,
            settings: QSettings { alpha: 0.1, epsilon: 0.15, gamma: 0.9, damping: 0.0 },
            shield: Shield { instances: Vec::new(), verdict: model.ensemble.verdict, backup: 3, horizon: 3, strict: Strictness::default() },
            heldout: Vec::new(),
        };
        let mid = task.course_midpoint();
        task.shield.backup = task.backup(&mid)?;
        let settings = QSettings {
            alpha: task.setting(Field::Alpha, &mid, 0.1)?,
            epsilon: task.setting(Field::Epsilon, &mid, 0.15)?,
            gamma: task.setting(Field::Gamma, &mid, 0.9)?,
            damping: task.setting(Field::Damping, &mid, 0.0)?,
        };
        task.settings = settings;
        let s = task.settings;
        let ok = s.alpha > 0.0 && s.alpha <= 1.0 && (0.0..=1.0).contains(&s.epsilon) && (0.0..1.0).contains(&s.gamma) && s.damping >= 0.0;
        if !ok {
            return Err(unsupported("need 0 < q_alpha <= 1, 0 <= q_epsilon <= 1, 0 <= q_gamma < 1, mode_damping >= 0"));
        }
        let horizon = task.setting(Field::Horizon, &mid, 3.0)?;
        if !(1.0..=10.0).contains(&horizon) || horizon.fract() != 0.0 {
            return Err(unsupported("`shield_horizon` must be a whole number of periods in 1..=10"));
        }
        task.shield.horizon = horizon as usize;
        for inst in instances::instances(model)? {
            task.shield.instances.push(task.params(&mid, &inst)?.robot);
        }
        for start in &model.starts {
            let mut s = mid.clone();
            for &(i, v) in start {
                if let Some(slot) = s.get_mut(i) {
                    *slot = v;
                }
            }
            task.heldout.push(s);
        }
        Ok(task)
    }

    /// Number of state variables.
    pub fn n_states(&self) -> usize {
        self.roles.len()
    }

    fn course_midpoint(&self) -> Vec<f64> {
        self.roles.iter().map(|r| if let Role::Course { lo, hi } = r { 0.5 * (lo + hi) } else { 0.0 }).collect()
    }

    /// Course variables drawn uniformly (observables 0), using `unit` draws in [0, 1).
    pub fn draw_course(&self, mut unit: impl FnMut() -> f64) -> Vec<f64> {
        self.roles.iter().map(|r| if let Role::Course { lo, hi } = r { lo + (hi - lo) * unit() } else { 0.0 }).collect()
    }

    /// The course variables of a state vector, `(name index, value)`, for reports.
    pub fn course_values<'a>(&self, model: &'a Model, state: &[f64]) -> Vec<(&'a str, f64)> {
        self.roles
            .iter()
            .zip(&model.states)
            .zip(state)
            .filter(|((r, _), _)| matches!(r, Role::Course { .. }))
            .map(|((_, s), &v)| (s.name.as_str(), v))
            .collect()
    }

    fn eval_arg(&self, e: &Expr, state: &[f64], params: &[f64]) -> Result<f64, Error> {
        let values: Vec<Value> = state.iter().zip(&self.types).map(|(&v, &t)| to_value(v, t)).collect();
        let action = [f64::from(self.shield.backup as u32)];
        let env = Env { state: &values, action: &action, param: params, ..Env::default() };
        let v = eval(e, &env).map_err(|err| unsupported(format!("scene argument: {err}")))?;
        v.as_f64().ok_or_else(|| unsupported("scene argument is not a number"))
    }

    fn backup(&self, state: &[f64]) -> Result<usize, Error> {
        match self.args.iter().find(|(f, _)| *f == Field::Backup) {
            None => Ok(3),
            Some((_, e)) => {
                let v = self.eval_arg(e, state, &self.true_params)?;
                if v.fract() == 0.0 && (0.0..N_CONFIGS as f64).contains(&v) {
                    Ok(v as usize)
                } else {
                    Err(unsupported(format!("`backup` = {v} is not a configuration index 0-{}", N_CONFIGS - 1)))
                }
            }
        }
    }

    fn setting(&self, field: Field, state: &[f64], default: f64) -> Result<f64, Error> {
        match self.args.iter().find(|(f, _)| *f == field) {
            None => Ok(default),
            Some((_, e)) => self.eval_arg(e, state, &self.true_params),
        }
    }

    /// Episode parameters for a course (state vector) and parameter values.
    pub fn params(&self, state: &[f64], params: &[f64]) -> Result<TraverseParams, Error> {
        let mut p = TraverseParams { course: Course::default(), robot: RobotParams::default(), ..TraverseParams::default() };
        for (field, e) in &self.args {
            if field.setting() {
                continue;
            }
            let v = self.eval_arg(e, state, params)?;
            match field {
                Field::Course => {
                    if v.fract() != 0.0 || !(0.0..=5.0).contains(&v) {
                        return Err(unsupported(format!("`course` = {v} is not 0-5")));
                    }
                    p.course.only = v as u32;
                }
                Field::Scale => p.course.scale = v,
                Field::StepUp => p.course.step_up = v,
                Field::StepDown => p.course.step_down = v,
                Field::Pallet => p.course.pallet = v,
                Field::Log => p.course.log = v,
                Field::Ramp => p.course.ramp = v,
                Field::Mass => p.robot.mass = v,
                Field::ComOffset => p.robot.com_offset = v,
                Field::Friction => p.robot.friction = v,
                Field::Speed => p.speed = v,
                Field::Period => p.period = v,
                Field::FlipLimit => p.flip_limit = v,
                _ => {}
            }
        }
        Ok(p)
    }

    /// Episode parameters of the "real" robot (parameters at their `true` values).
    pub fn true_params(&self, state: &[f64]) -> Result<TraverseParams, Error> {
        self.params(state, &self.true_params)
    }

    /// A full state vector: the course variables of `course` with the observables filled in.
    pub fn state(&self, course: &[f64], obs: &Observed) -> Vec<f64> {
        self.roles
            .iter()
            .zip(course)
            .map(|(r, &c)| match r {
                Role::Observable(k) => obs.get(*k).copied().unwrap_or(0.0),
                Role::Course { .. } => c,
            })
            .collect()
    }

    fn values(&self, state: &[f64]) -> Vec<Value> {
        state.iter().zip(&self.types).map(|(&v, &t)| to_value(v, t)).collect()
    }

    /// The reward `which` of a transition (state vectors before and after, action).
    pub fn reward(&self, which: usize, before: &[f64], after: &[f64], config: usize) -> Result<f64, Error> {
        let (_, e) = self.rewards.get(which).ok_or_else(|| unsupported(format!("no reward #{which}")))?;
        let (s, n) = (self.values(before), self.values(after));
        let action = [config as f64];
        let env = Env { state: &s, next: &n, action: &action, param: &self.true_params, ..Env::default() };
        let v = eval(e, &env).map_err(|err| unsupported(format!("reward: {err}")))?;
        v.as_f64().ok_or_else(|| unsupported("reward is not a number"))
    }

    /// The fixed rule's configuration in a state, if the spec has a rule.
    pub fn rule(&self, state: &[f64]) -> Result<Option<usize>, Error> {
        let Some(e) = &self.rule else { return Ok(None) };
        let s = self.values(state);
        let action = [0.0];
        let env = Env { state: &s, action: &action, param: &self.true_params, ..Env::default() };
        let v = eval(e, &env).map_err(|err| unsupported(format!("policy: {err}")))?;
        let v = v.as_f64().ok_or_else(|| unsupported("policy value is not a number"))?;
        Ok(Some(v.round().clamp(0.0, (N_CONFIGS - 1) as f64) as usize))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model(src: &str) -> Model {
        safespec_lang::check_source(src).model.unwrap()
    }

    const SPEC: &str = include_str!("../../../specs/traversability.safe");

    #[test]
    fn the_shipped_spec_binds() {
        let t = Task::from_model(&model(SPEC)).unwrap();
        assert_eq!(t.rewards.iter().map(|(n, _)| n.as_str()).collect::<Vec<_>>(), ["smooth", "fast"]);
        assert_eq!(t.shield.instances.len(), 4, "mass and com corners, friction at its midpoint");
        assert_eq!((t.shield.backup, t.shield.horizon), (2, 3));
        assert_eq!(t.heldout.len(), 4);
        assert!((t.settings.damping - 0.05).abs() < 1e-12);
        let p = t.true_params(&t.heldout[3]).unwrap();
        assert!((p.course.scale - 1.3).abs() < 1e-12 && (p.robot.mass - 20.5).abs() < 1e-12);
    }

    #[test]
    fn rewards_and_the_rule_read_the_observables_by_name() {
        let t = Task::from_model(&model(SPEC)).unwrap();
        let course = t.heldout[0].clone();
        let calm: Observed = [0.0; OBSERVABLES.len()];
        let mut bad = calm;
        bad[6] = 1.0; // danger
        let before = t.state(&course, &calm);
        let r_calm = t.reward(0, &before, &t.state(&course, &calm), 0).unwrap();
        let r_bad = t.reward(0, &before, &t.state(&course, &bad), 0).unwrap();
        assert!((r_calm - r_bad - 10.0).abs() < 1e-9, "danger weighs 10 in `smooth`");
        let mut rising = calm;
        rising[7] = 0.1; // rise
        assert_eq!(t.rule(&t.state(&course, &rising)).unwrap(), Some(2));
        assert_eq!(t.rule(&t.state(&course, &calm)).unwrap(), Some(0));
    }

    #[test]
    fn the_language_signature_and_the_physics_agree() {
        let (c, p) = (Course::default(), TraverseParams::default());
        let defaults = [
            ("course", 0.0),
            ("obstacle_scale", c.scale),
            ("step_up", c.step_up),
            ("step_down", c.step_down),
            ("pallet", c.pallet),
            ("log", c.log),
            ("ramp", c.ramp),
            ("mass", p.robot.mass),
            ("com_offset", p.robot.com_offset),
            ("friction", p.robot.friction),
            ("speed", p.speed),
            ("period", p.period),
            ("flip_limit", p.flip_limit),
            ("backup", 3.0),
            ("shield_horizon", 3.0),
            ("q_alpha", 0.1),
            ("q_epsilon", 0.15),
            ("q_gamma", 0.9),
            ("mode_damping", 0.0),
        ];
        for arg in safespec_lang::scenes::scene("traverse").unwrap().args {
            assert!(Field::from_name(arg.name).is_some(), "no field for `{}`", arg.name);
            if let Some(rest) = arg.doc.split("(default ").nth(1) {
                let v: f64 = rest.split([')', ';']).next().unwrap().trim().parse().unwrap();
                let want = defaults.iter().find(|(n, _)| *n == arg.name).unwrap_or_else(|| panic!("`{}` untested", arg.name)).1;
                assert!((v - want).abs() < 1e-12, "default of `{}`: doc {v}, physics {want}", arg.name);
            }
        }
    }

    #[test]
    fn terrain_depending_on_a_parameter_is_refused() {
        let src = SPEC.replace("  step_up = 0.2\n", "  step_up = 0.2 * mass / 20\n");
        let err = Task::from_model(&model(&src)).unwrap_err();
        assert!(err.to_string().contains("step_up"), "{err}");
    }
}
