//! The parameter instances a map runs: the compiler's ensemble sampling over the declared
//! parameter box (so the map and `simulate` / `safe-actions` agree on the instances), or the
//! parameters' true values; and the verdict rule that combines instance verdicts.

use crate::scene::Error;
use safespec_compiler::ensemble::{self, sampling};
use safespec_lang::model::{Model, Verdict};

/// Every parameter instance of the model's ensemble, in the compiler's instance order.
pub fn instances(model: &Model) -> Result<Vec<Vec<f64>>, Error> {
    sampling::model_instances(&model.ensemble, &ensemble::model_bounds(model))
        .map_err(|e| Error::Unsupported(format!("ensemble sampling: {e}")))
}

/// The parameters' `true` values (the "real" system), in model order.
pub fn true_values(model: &Model) -> Result<Vec<f64>, Error> {
    model
        .params
        .iter()
        .map(|p| p.true_value.ok_or_else(|| Error::Unsupported(format!("parameter `{}` has no `true` value", p.name))))
        .collect()
}

/// Combine instance verdicts (`true` = safe) under the spec's verdict rule. No instances is
/// unsafe; `sound` is refused, since sampled physics cannot prove safety for the whole box.
pub fn combine(verdict: Verdict, safe: &[bool]) -> Result<bool, Error> {
    if verdict == Verdict::Sound {
        return Err(Error::Unsupported(
            "verdict `sound` needs a proof for every parameter value, which a sampled physics scene cannot give".into(),
        ));
    }
    let n_safe = safe.iter().filter(|&&s| s).count();
    Ok(!safe.is_empty() && ensemble::combine(verdict, n_safe, safe.len()))
}
