//! `safespec keygen` and `safespec verify --artifact --sign / --trusted-key`: keys are private,
//! only a holding artifact is signed, and a trusted key refuses every artifact whose signature
//! is missing, damaged, another key's, or over other bytes (exit 2 with a stable code).

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::indexing_slicing)]

use std::path::{Path, PathBuf};
use std::process::Command;

fn safespec(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_safespec")).args(args).current_dir(env!("CARGO_MANIFEST_DIR")).output().unwrap();
    (out.status.code().unwrap_or(-1), String::from_utf8_lossy(&out.stdout).into_owned(), String::from_utf8_lossy(&out.stderr).into_owned())
}

/// A fresh, empty directory for one test.
fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("safespec-sign-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn s(p: &Path) -> String {
    p.to_str().unwrap().to_string()
}

fn keygen(dir: &Path) -> (String, String) {
    let (code, out, err) = safespec(&["keygen", "--out", &s(dir)]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("fingerprint: "), "{out}");
    (s(&dir.join("safespec.key")), s(&dir.join("safespec.pub")))
}

fn compile(spec: &str, extra: &[&str], out: &Path) -> String {
    let out = s(out);
    let mut args = vec!["compile", spec, "--out", &out];
    args.extend_from_slice(extra);
    let (code, _, err) = safespec(&args);
    assert_eq!(code, 0, "{err}");
    out
}

/// The discrete cliff-grid spec: a shield artifact that compiles and verifies quickly.
const SPEC: &str = "specs/cliff_grid.safe";

#[test]
fn keygen_writes_a_private_key_and_refuses_to_overwrite_it() {
    let d = scratch("keygen");
    let (key, public) = keygen(&d.join("keys"));
    assert!(std::fs::read_to_string(&key).unwrap().starts_with("safespec-ed25519-secret-key\n"));
    assert!(std::fs::read_to_string(&public).unwrap().starts_with("safespec-ed25519-public-key\n"));
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        assert_eq!(std::fs::metadata(&key).unwrap().permissions().mode() & 0o777, 0o600);
    }
    let before = std::fs::read(&key).unwrap();
    let (code, _, err) = safespec(&["keygen", "--out", &s(&d.join("keys"))]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("safespec::E0512"), "{err}");
    assert_eq!(std::fs::read(&key).unwrap(), before, "the existing key is untouched");
    let (code, out, err) = safespec(&["keygen", "--out", &s(&d.join("keys")), "--force", "--format", "json"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["secret_key"], key.as_str());
    assert_ne!(std::fs::read(&key).unwrap(), before, "--force writes a new key");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_holding_artifact_is_signed_and_every_forgery_is_refused() {
    let d = scratch("holds");
    let (key, public) = keygen(&d.join("keys"));
    let (_, other_public) = keygen(&d.join("other"));
    let art = compile(SPEC, &[], &d.join("grid.json"));
    let sig = format!("{art}.sig");

    // Without --trusted-key the unsigned artifact verifies as before; with it, it is refused.
    let (code, _, err) = safespec(&["verify", SPEC, "--artifact", &art, "--trusted-key", &public]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("safespec::E0513"), "missing signature: {err}");

    let (code, out, err) = safespec(&["verify", SPEC, "--artifact", &art, "--sign", &key]);
    assert_eq!(code, 0, "{out}{err}");
    assert!(out.contains("verdict: holds"), "{out}");
    assert!(err.contains(&format!("signed: {sig}")), "{err}");
    let signature = std::fs::read_to_string(&sig).unwrap();
    assert!(signature.starts_with("safespec-ed25519-signature\n"), "{signature}");

    let (code, out, err) = safespec(&["verify", SPEC, "--artifact", &art, "--trusted-key", &public]);
    assert_eq!(code, 0, "{out}{err}");

    // Another key's public key.
    let (code, _, err) = safespec(&["verify", SPEC, "--artifact", &art, "--trusted-key", &other_public]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("safespec::A0011"), "another key: {err}");

    // A flipped byte in the artifact (the signature is checked before the artifact's own hash).
    let bytes = std::fs::read(&art).unwrap();
    let tampered = s(&d.join("tampered.json"));
    let mut t = bytes.clone();
    let i = t.len() / 2;
    t[i] ^= 0x01;
    std::fs::write(&tampered, &t).unwrap();
    let (code, _, err) = safespec(&["verify", SPEC, "--artifact", &tampered, "--trusted-key", &public, "--signature", &sig]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("safespec::A0011"), "flipped artifact byte: {err}");
    assert!(!err.contains("A0005") && !err.contains("A0006"), "the signature is checked first: {err}");

    // A flipped hex digit in the signature.
    let forged = s(&d.join("forged.sig"));
    let mut f = signature.clone().into_bytes();
    let j = "safespec-ed25519-signature\n".len() + 10;
    f[j] = if f[j] == b'0' { b'1' } else { b'0' };
    std::fs::write(&forged, &f).unwrap();
    let (code, _, err) = safespec(&["verify", SPEC, "--artifact", &art, "--trusted-key", &public, "--signature", &forged]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("safespec::A0011"), "flipped signature byte: {err}");

    // A truncated signature file.
    std::fs::write(&forged, &signature[..signature.len() - 5]).unwrap();
    let (code, _, err) = safespec(&["verify", SPEC, "--artifact", &art, "--trusted-key", &public, "--signature", &forged]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("safespec::A0009"), "malformed signature: {err}");

    // The signature of another (also holding) artifact: a signature covers exact bytes.
    let other_art = compile(SPEC, &[], &d.join("grid2.json"));
    assert_eq!(std::fs::read(&other_art).unwrap(), bytes, "same spec, same bytes");
    let (code, _, err) = safespec(&["verify", SPEC, "--artifact", &other_art, "--trusted-key", &public, "--signature", &sig]);
    assert_eq!(code, 0, "identical bytes carry the same signature: {err}");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_violated_artifact_is_never_signed_and_loses_a_stale_signature() {
    let d = scratch("violated");
    let (key, public) = keygen(&d.join("keys"));
    let policy = s(&d.join("pushy.json"));
    std::fs::write(&policy, r#"{"theta": {"th0": 3, "th1": 0}}"#).unwrap();
    let art = compile("specs/egg_curling.safe", &["--policy", &policy], &d.join("egg.json"));
    let sig = format!("{art}.sig");
    let (code, out, err) = safespec(&["verify", "specs/egg_curling.safe", "--artifact", &art, "--sign", &key]);
    assert_eq!(code, 1, "{out}{err}");
    assert!(out.contains("VIOLATED"), "{out}");
    assert!(err.contains("not signed"), "{err}");
    assert!(!Path::new(&sig).exists(), "a violated artifact gets no signature");

    // A signature of these very bytes from elsewhere is removed by a failing signing run.
    let good = compile(SPEC, &[], &d.join("grid.json"));
    let (code, _, err) = safespec(&["verify", SPEC, "--artifact", &good, "--sign", &key]);
    assert_eq!(code, 0, "{err}");
    let stale = std::fs::read(format!("{good}.sig")).unwrap();
    // Sign the violated artifact's bytes directly with the library, as a careless script might.
    let k = safespec_pipeline::sign::read_secret_key(&key).unwrap();
    std::fs::write(&sig, safespec_pipeline::sign::sign_bytes(&k, &std::fs::read(&art).unwrap())).unwrap();
    let (code, _, err) = safespec(&["verify", "specs/egg_curling.safe", "--artifact", &art, "--sign", &key]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("removed the stale signature"), "{err}");
    assert!(!Path::new(&sig).exists(), "no signature file vouches for a refused artifact");
    assert_eq!(std::fs::read(format!("{good}.sig")).unwrap(), stale, "other signatures are untouched");

    // --trusted-key still refuses the unsigned violated artifact before checking it.
    let (code, _, err) = safespec(&["verify", "specs/egg_curling.safe", "--artifact", &art, "--trusted-key", &public]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("safespec::E0513"), "{err}");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn input_errors_sign_nothing() {
    let d = scratch("inputs");
    let (key, public) = keygen(&d.join("keys"));
    let art = compile(SPEC, &[], &d.join("grid.json"));
    let sig = format!("{art}.sig");

    // A tampered (re-hashed or not) artifact is exit 2 and is not signed.
    let text = std::fs::read_to_string(&art).unwrap();
    let tampered = s(&d.join("tampered.json"));
    std::fs::write(&tampered, text.replacen("\"bound\": ", "\"bound\":  ", 1)).unwrap();
    let (code, _, err) = safespec(&["verify", SPEC, "--artifact", &tampered, "--sign", &key]);
    assert_eq!(code, 2, "{err}");
    assert!(!Path::new(&format!("{tampered}.sig")).exists());

    // The public key given as the signing key, a malformed key, a missing key: exit 2 before the gate.
    for (bad, code_str) in [(public.clone(), "safespec::E0511"), (s(&d.join("nope.key")), "safespec::E0511")] {
        let (code, out, err) = safespec(&["verify", SPEC, "--artifact", &art, "--sign", &bad]);
        assert_eq!(code, 2, "{err}");
        assert!(err.contains(code_str), "{err}");
        assert!(out.is_empty(), "no report before the key is read: {out}");
        assert!(!Path::new(&sig).exists());
    }
    let junk = s(&d.join("junk.pub"));
    std::fs::write(&junk, "safespec-ed25519-public-key\nnot-hex\n").unwrap();
    let (code, _, err) = safespec(&["verify", SPEC, "--artifact", &art, "--trusted-key", &junk]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("safespec::E0511") && err.contains("malformed public key"), "{err}");

    // The signature may not overwrite an input (the spec, the artifact, the key).
    let spec_path = Path::new(env!("CARGO_MANIFEST_DIR")).join(SPEC);
    let spec_before = std::fs::read(&spec_path).unwrap();
    for target in [SPEC, art.as_str(), key.as_str()] {
        let (code, _, err) = safespec(&["verify", SPEC, "--artifact", &art, "--sign", &key, "--signature", target]);
        assert_eq!(code, 2, "{target}: {err}");
        assert!(err.contains("is the input"), "{err}");
    }
    assert_eq!(std::fs::read(&spec_path).unwrap(), spec_before);
    assert!(std::fs::read_to_string(&key).unwrap().starts_with("safespec-ed25519-secret-key"));
    assert!(!Path::new(&sig).exists());
    let _ = std::fs::remove_dir_all(&d);
}
