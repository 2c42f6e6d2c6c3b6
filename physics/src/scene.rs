//! Binding a spec's `simulate SCENE { … }` block to a scene: each argument is an expression
//! over the state, the action and the unknown parameters, evaluated per episode.

use crate::step_descent::{self, Episode, StepParams};
use safespec_compiler::sim::{Outcome, SimError, Simulator};
use safespec_lang::eval::{eval, Env};
use safespec_lang::model::{Action, Dynamics, Expr, Model, Type, Value};
use thiserror::Error;

/// Why a model cannot be turned into a physics simulator.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum Error {
    /// The model's dynamics are not a physics scene.
    #[error("the model `{0}` has no `simulate` block (its dynamics are not a physics scene)")]
    NotAScene(String),
    /// The scene exists in the language but has no physics implementation yet.
    #[error("physics scene `{0}` is not implemented yet")]
    Unimplemented(String),
    /// The scene names an argument the physics does not know (a language/physics mismatch).
    #[error("scene `{scene}` has no argument `{arg}`")]
    UnknownArgument {
        /// The scene.
        scene: String,
        /// The argument.
        arg: String,
    },
    /// A map or ensemble cannot be built for this model.
    #[error("{0}")]
    Unsupported(String),
    /// A simulation failed.
    #[error("{0}")]
    Sim(#[from] SimError),
}

/// Which [`StepParams`] field an argument sets.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Field {
    Height,
    Flipper,
    RearFlipper,
    Mass,
    ComOffset,
    Friction,
    TorqueLimit,
    Speed,
    Duration,
    TargetX,
    Tolerance,
    FlipLimit,
}

impl Field {
    fn from_name(name: &str) -> Option<Field> {
        Some(match name {
            "height" => Field::Height,
            "flipper" => Field::Flipper,
            "rear_flipper" => Field::RearFlipper,
            "mass" => Field::Mass,
            "com_offset" => Field::ComOffset,
            "friction" => Field::Friction,
            "torque_limit" => Field::TorqueLimit,
            "speed" => Field::Speed,
            "duration" => Field::Duration,
            "target_x" => Field::TargetX,
            "tolerance" => Field::Tolerance,
            "flip_limit" => Field::FlipLimit,
            _ => return None,
        })
    }

    fn set(self, p: &mut StepParams, v: f64) {
        let slot = match self {
            Field::Height => &mut p.height,
            Field::Flipper => &mut p.flipper,
            Field::RearFlipper => &mut p.rear_flipper,
            Field::Mass => &mut p.mass,
            Field::ComOffset => &mut p.com_offset,
            Field::Friction => &mut p.friction,
            Field::TorqueLimit => &mut p.torque_limit,
            Field::Speed => &mut p.speed,
            Field::Duration => &mut p.duration,
            Field::TargetX => &mut p.target_x,
            Field::Tolerance => &mut p.tolerance,
            Field::FlipLimit => &mut p.flip_limit,
        };
        *slot = v;
    }
}

/// The `step_descent` scene as a [`Simulator`]: one `step` is one whole episode (drive down the
/// step); the next state is the state unchanged and the reward 0 (the scene defines safety,
/// not reward).
#[derive(Debug, Clone)]
pub struct StepDescentSim {
    state_names: Vec<String>,
    state_types: Vec<Type>,
    action_names: Vec<String>,
    param_names: Vec<String>,
    args: Vec<(Field, Expr)>,
    base: StepParams,
}

impl StepDescentSim {
    /// Bind a checked model whose dynamics are `simulate step_descent { … }`.
    pub fn from_model(model: &Model) -> Result<Self, Error> {
        let Dynamics::Scene(scene) = &model.dynamics else {
            return Err(Error::NotAScene(model.name.clone()));
        };
        if scene.name != "step_descent" {
            return Err(Error::Unimplemented(scene.name.clone()));
        }
        let mut args = Vec::new();
        for (name, expr) in &scene.args {
            let field = Field::from_name(name).ok_or_else(|| Error::UnknownArgument { scene: scene.name.clone(), arg: name.clone() })?;
            args.push((field, expr.clone()));
        }
        Ok(StepDescentSim {
            state_names: model.states.iter().map(|s| s.name.clone()).collect(),
            state_types: model.states.iter().map(|s| s.ty).collect(),
            action_names: model.actions.iter().filter(|a| matches!(a, Action::Var { .. })).map(|a| a.name().to_string()).collect(),
            param_names: model.params.iter().map(|p| p.name.clone()).collect(),
            args,
            base: StepParams::default(),
        })
    }

    /// The episode parameters for a (state, action, parameter instance).
    pub fn params_for(&self, state: &[f64], action: &[f64], params: &[f64]) -> Result<StepParams, SimError> {
        check_len("state", state, self.state_names.len())?;
        check_len("action", action, self.action_names.len())?;
        check_len("params", params, self.param_names.len())?;
        let mut values = Vec::with_capacity(state.len());
        for (&v, ty) in state.iter().zip(&self.state_types) {
            values.push(to_value(v, *ty)?);
        }
        let env = Env { state: &values, action, param: params, ..Env::default() };
        let mut p = self.base;
        for (field, expr) in &self.args {
            let v = eval(expr, &env).map_err(|e| SimError::Eval(e.to_string()))?;
            let v = v.as_f64().ok_or_else(|| SimError::Eval("scene argument is not a number".into()))?;
            field.set(&mut p, v);
        }
        Ok(p)
    }

    /// Run the episode for a (state, action, parameter instance), with its margins.
    pub fn episode(&self, state: &[f64], action: &[f64], params: &[f64]) -> Result<Episode, SimError> {
        step_descent::run(&self.params_for(state, action, params)?)
    }
}

fn check_len(what: &'static str, v: &[f64], want: usize) -> Result<(), SimError> {
    if v.len() == want {
        Ok(())
    } else {
        Err(SimError::Dimension { what, want, got: v.len() })
    }
}

fn to_value(v: f64, ty: Type) -> Result<Value, SimError> {
    if !v.is_finite() {
        return Err(SimError::Eval(format!("state value {v} is not finite")));
    }
    Ok(match ty {
        Type::Real => Value::Real(v),
        Type::Int => Value::Int(v.round() as i64),
        Type::Bool => Value::Bool(v != 0.0),
        Type::Enum(e) => Value::Enum(e, v.round().max(0.0) as usize),
    })
}

/// An episode as a simulator [`Outcome`].
pub fn outcome(state: &[f64], p: &StepParams, e: &Episode) -> Outcome {
    Outcome { next: state.to_vec(), reward: 0.0, violation: e.verdict.map(|v| v.reason()), margin: Some(e.margins.combined(p, e.verdict)) }
}

impl Simulator for StepDescentSim {
    fn state_names(&self) -> &[String] {
        &self.state_names
    }

    fn action_names(&self) -> &[String] {
        &self.action_names
    }

    fn param_names(&self) -> &[String] {
        &self.param_names
    }

    fn step(&self, state: &[f64], action: &[f64], params: &[f64]) -> Result<Outcome, SimError> {
        let p = self.params_for(state, action, params)?;
        let e = step_descent::run(&p)?;
        Ok(outcome(state, &p, &e))
    }
}

/// The simulator for a model whose dynamics are a physics scene (`simulate SCENE { … }`).
pub fn simulator_for_scene(model: &Model) -> Result<Box<dyn Simulator>, Error> {
    if matches!(&model.dynamics, Dynamics::Scene(s) if s.name == "traverse") {
        return Err(Error::Unsupported(
            "scene `traverse` is sequential (one flipper configuration per control period, see `safespec train`), not a one-step simulator"
                .into(),
        ));
    }
    Ok(Box::new(StepDescentSim::from_model(model)?))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_language_signature_and_the_physics_agree() {
        let sig = safespec_lang::scenes::scene("step_descent").unwrap();
        for arg in sig.args {
            let field = Field::from_name(arg.name).unwrap_or_else(|| panic!("physics lacks `{}`", arg.name));
            // A documented default is the physics' default.
            if let Some(rest) = arg.doc.split("(default ").nth(1) {
                let v: f64 = rest.split([')', ';']).next().unwrap().trim().parse().unwrap();
                let mut p = StepParams::default();
                field.set(&mut p, v);
                assert_eq!(p, StepParams::default(), "default of `{}`", arg.name);
            }
        }
    }
}
