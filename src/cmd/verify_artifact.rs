//! `safespec verify SPEC --artifact A`: the CI gate ([`safespec_pipeline::gate`]) rendered as
//! text, JSON or JUnit XML; exit 0 all hold, 1 a property is violated or undecided, 2 invalid
//! input (including a tampered artifact). With `--trusted-key` the artifact's signature is
//! checked first; with `--sign` a holding artifact is signed ([`safespec_pipeline::sign`]).

use super::cautious::{to_json, Failure};
use super::io;
use super::verify::{Args, VerifyFormat as Format};
use safespec::exit;
use safespec_pipeline::gate::{self, GateReport, Outcome, Settings, Verdict};
use safespec_pipeline::sign::{self, SignOutcome};
use safespec_pipeline::Spec;

/// Run the artifact verification of `spec` against the artifact at `path`.
pub fn run(args: &Args, path: &str, spec: &Spec) -> u8 {
    Failure::exit_code(go(args, path, spec))
}

fn go(args: &Args, path: &str, spec: &Spec) -> Result<u8, Failure> {
    // One read: the bytes whose signature is checked are the bytes gated and signed.
    let bytes = safespec_pipeline::io::read_bytes(path)?;
    let signature = match (&args.sign, &args.trusted_key) {
        (None, None) => None,
        _ => {
            let inputs: Vec<&str> = [Some(spec.file.as_str()), args.heldout.as_deref(), args.sign.as_deref(), args.trusted_key.as_deref()]
                .into_iter()
                .flatten()
                .collect();
            Some(sign::signature_target(path, args.signature.as_deref(), &inputs)?)
        }
    };
    if let (Some(trusted), Some(sig)) = (&args.trusted_key, &signature) {
        sign::check_signature(sig, path, &bytes, &sign::read_public_key(trusted)?)?;
    }
    // Read the secret key before the gate runs: a bad key is exit 2 without a long check first.
    let key = args.sign.as_deref().map(sign::read_secret_key).transpose()?;
    let text = safespec_pipeline::io::utf8(path, &bytes)?;
    let settings =
        Settings { heldout: args.heldout.clone(), heldout_grid: args.heldout_grid, epsilon: args.epsilon, falsify: args.falsify };
    let report = gate::gate(spec, path, text, &settings)?;
    match args.format {
        Format::Json => io::stdout(&to_json(&report)),
        Format::Junit => io::stdout(&junit(&report)),
        Format::Text => io::stdout(&text_report(spec, &report)),
    }
    let holds = report.verdict == Verdict::Holds;
    if let (Some(key), Some(sig)) = (&key, &signature) {
        match sign::sign_if_holds(holds, key, sig, &bytes)? {
            SignOutcome::Signed { path: p } => io::stderr(&format!("signed: {p} (public key {})\n", key.public_key().hex())),
            SignOutcome::Refused { path: p, removed_stale } => io::stderr(&format!(
                "not signed: the verdict is {}, not holds{}\n",
                report.verdict.as_str(),
                if removed_stale { format!(" (removed the stale signature {p})") } else { String::new() }
            )),
        }
    }
    Ok(if holds { exit::OK } else { exit::VIOLATED })
}

/// An outcome's figures as `key=value` pairs, keys sorted (as in the JSON).
fn figures(o: &Outcome) -> Vec<String> {
    match serde_json::to_value(&o.figures) {
        Ok(serde_json::Value::Object(m)) => m.iter().map(|(k, v)| format!("{k}={v}")).collect(),
        _ => Vec::new(),
    }
}

fn text_report(spec: &Spec, r: &GateReport) -> String {
    let mut s = format!("verify {} against {} (sha256 {})\n", spec.file, r.artifact, r.content_sha256);
    for o in &r.properties {
        let status = match o.holds {
            Some(true) => "holds",
            Some(false) => "VIOLATED",
            None => "UNKNOWN",
        };
        s.push_str(&format!("  {:<24} {:<9} {} {}\n", o.name, status, figures(o).join(" "), o.note));
        if let Some(c) = &o.counterexample {
            let c = serde_json::to_value(c).unwrap_or_default();
            s.push_str(&format!("    counterexample: {c}\n"));
        }
    }
    s.push_str(&format!("verdict: {}\n", r.verdict.as_str()));
    s
}

/// JUnit XML: one test case per property; violated and unknown ones are failures.
fn junit(r: &GateReport) -> String {
    let (spec, outcomes) = (&r.spec, &r.properties);
    let failures = outcomes.iter().filter(|o| o.holds != Some(true)).count();
    let mut s = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    s.push_str(&format!(
        "<testsuites name=\"safespec verify\" tests=\"{}\" failures=\"{failures}\">\n  <testsuite name=\"{}\" tests=\"{}\" failures=\"{failures}\" errors=\"0\">\n",
        outcomes.len(),
        xml(spec),
        outcomes.len()
    ));
    for o in outcomes {
        s.push_str(&format!("    <testcase classname=\"safespec.{}\" name=\"{}\"", xml(spec), xml(&o.name)));
        match o.holds {
            Some(true) => s.push_str("/>\n"),
            h => {
                let what = if h == Some(false) { "violated" } else { "unknown (not proven)" };
                s.push_str(&format!(
                    ">\n      <failure message=\"{}: {what}\" type=\"{}\">{}</failure>\n    </testcase>\n",
                    xml(&o.name),
                    o.kind.as_str(),
                    xml(&to_json(o))
                ));
            }
        }
    }
    s.push_str("  </testsuite>\n</testsuites>\n");
    s
}

fn xml(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;").replace('\'', "&apos;")
}
