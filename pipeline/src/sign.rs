//! Signing artifacts that passed the gate: Ed25519 key pairs, detached signatures over an
//! artifact file's exact bytes, and checking them against a trusted public key.
//!
//! The flow: `safespec keygen --out DIR` once ([`keygen`]); in CI, `safespec verify SPEC
//! --artifact A --sign DIR/safespec.key` runs the gate and, only when its verdict is `holds`,
//! writes `A.sig` ([`sign_bytes`], [`write_signature`]); the robot loads `A` with
//! `safespec_runtime::query::Runtime::from_signed` and the public key `DIR/safespec.pub`, so it
//! runs nothing the gate did not pass. `verify … --trusted-key PUB` checks the signature first
//! ([`check_signature`]).
//!
//! Secret keys live only here (the runtime crate verifies, it never signs). The secret key file
//! is the tagged-hex format of [`safespec_runtime::signed`] with the header
//! [`SECRET_KEY_HEADER`] and the 32-byte Ed25519 seed:
//!
//! ```text
//! safespec-ed25519-secret-key
//! <64 hex digits>
//! ```
//!
//! It is written with mode 0600 (on Unix), atomically (a private temporary sibling, synced, then
//! linked into place) and never over an existing key unless asked to.

use crate::error::{Error, Result};
use ed25519_dalek::{Signer, SigningKey, VerifyingKey};
use safespec_runtime::signed;
use std::io::Write;
use std::path::{Path, PathBuf};

/// First line of a secret key file.
pub const SECRET_KEY_HEADER: &str = "safespec-ed25519-secret-key";

/// File name of the secret key that [`keygen`] writes.
pub const SECRET_KEY_FILE: &str = "safespec.key";

/// File name of the public key that [`keygen`] writes.
pub const PUBLIC_KEY_FILE: &str = "safespec.pub";

/// An Ed25519 signing key. Its `Debug` shows only the public half.
pub struct SecretKey(SigningKey);

impl std::fmt::Debug for SecretKey {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "SecretKey(public {})", self.public_key().hex())
    }
}

impl SecretKey {
    /// A fresh key from the operating system's random source.
    pub fn generate() -> Result<SecretKey> {
        let mut seed = [0_u8; 32];
        getrandom::fill(&mut seed)
            .map_err(|e| Error::Key { path: "(random source)".into(), message: format!("cannot get random bytes for a key: {e}") })?;
        let key = SecretKey::from_seed(&seed);
        seed.fill(0);
        Ok(key)
    }

    /// The key with this 32-byte seed (for tests and key files).
    pub fn from_seed(seed: &[u8; 32]) -> SecretKey {
        SecretKey(SigningKey::from_bytes(seed))
    }

    /// Its public key.
    pub fn public_key(&self) -> PublicKey {
        PublicKey(self.0.verifying_key())
    }

    /// The text of its key file.
    fn file_text(&self) -> String {
        format!("{SECRET_KEY_HEADER}\n{}\n", signed::to_hex(self.0.as_bytes()))
    }
}

/// An Ed25519 public key, trusted to sign artifacts.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PublicKey(VerifyingKey);

impl PublicKey {
    /// The key's 32 bytes in lower-case hex (its fingerprint in messages).
    pub fn hex(&self) -> String {
        signed::to_hex(self.0.as_bytes())
    }

    /// The text of its key file (see [`safespec_runtime::signed`]).
    pub fn file_text(&self) -> String {
        signed::public_key_file_text(&self.0)
    }

    /// The raw 32 bytes.
    pub fn as_bytes(&self) -> &[u8; 32] {
        self.0.as_bytes()
    }
}

/// What [`keygen`] wrote.
#[derive(Debug, Clone, serde::Serialize)]
pub struct KeygenReport {
    /// Path of the secret key (mode 0600).
    pub secret_key: String,
    /// Path of the public key.
    pub public_key: String,
    /// The public key in hex.
    pub public_key_hex: String,
}

/// Generate a key pair and write `dir/safespec.key` and `dir/safespec.pub` (creating `dir`).
/// Refuses to replace an existing key file unless `force`.
pub fn keygen(dir: &Path, force: bool) -> Result<KeygenReport> {
    write_key_pair(dir, &SecretKey::generate()?, force)
}

/// Write `key` as `dir/safespec.key` (mode 0600) and its public key as `dir/safespec.pub`.
/// Without `force` neither file may exist yet, and the secret key is linked into place so that
/// a key appearing meanwhile is not replaced either.
pub fn write_key_pair(dir: &Path, key: &SecretKey, force: bool) -> Result<KeygenReport> {
    let secret = dir.join(SECRET_KEY_FILE);
    let public = dir.join(PUBLIC_KEY_FILE);
    if !force {
        for p in [&secret, &public] {
            if p.symlink_metadata().is_ok() {
                return Err(Error::KeyExists { path: p.display().to_string() });
            }
        }
    }
    std::fs::create_dir_all(dir).map_err(|source| Error::Write { path: dir.display().to_string(), source })?;
    write_private(&secret, key.file_text().as_bytes(), force)?;
    let public_key = key.public_key();
    crate::io::write_atomic(&public, public_key.file_text().as_bytes())?;
    Ok(KeygenReport {
        secret_key: secret.display().to_string(),
        public_key: public.display().to_string(),
        public_key_hex: public_key.hex(),
    })
}

/// Write a secret file atomically with mode 0600 from the start: a new temporary sibling
/// (never an existing file or link), synced, then renamed over `path` (`overwrite`) or
/// hard-linked to it (fails if `path` exists).
fn write_private(path: &Path, contents: &[u8], overwrite: bool) -> Result<()> {
    let dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "key".into());
    let tmp: PathBuf = dir.join(format!(".{name}.safespec-tmp-{}", std::process::id()));
    let _ = std::fs::remove_file(&tmp);
    let written = create_private(&tmp).and_then(|mut f| {
        f.write_all(contents)?;
        f.sync_all()
    });
    let placed = written.and_then(|()| {
        if overwrite {
            std::fs::rename(&tmp, path)
        } else {
            std::fs::hard_link(&tmp, path).and_then(|()| std::fs::remove_file(&tmp))
        }
    });
    match placed {
        Ok(()) => Ok(()),
        Err(source) => {
            let _ = std::fs::remove_file(&tmp);
            if source.kind() == std::io::ErrorKind::AlreadyExists {
                return Err(Error::KeyExists { path: path.display().to_string() });
            }
            Err(Error::Write { path: path.display().to_string(), source })
        }
    }
}

#[cfg(unix)]
fn create_private(path: &Path) -> std::io::Result<std::fs::File> {
    use std::os::unix::fs::{OpenOptionsExt, PermissionsExt};
    let f = std::fs::OpenOptions::new().write(true).create_new(true).mode(0o600).open(path)?;
    // The umask can only remove bits; set the mode exactly anyway.
    f.set_permissions(std::fs::Permissions::from_mode(0o600))?;
    Ok(f)
}

#[cfg(not(unix))]
fn create_private(path: &Path) -> std::io::Result<std::fs::File> {
    std::fs::OpenOptions::new().write(true).create_new(true).open(path)
}

/// Read a file's bytes, with a [`Error::Key`] naming the path on failure.
fn read_key_file(path: &str) -> Result<Vec<u8>> {
    std::fs::read(path).map_err(|e| Error::Key { path: path.into(), message: format!("cannot read the key file: {e}") })
}

/// Read a secret key file written by [`keygen`].
pub fn read_secret_key(path: &str) -> Result<SecretKey> {
    let bytes = read_key_file(path)?;
    let seed = signed::parse_tagged_hex(&bytes, SECRET_KEY_HEADER, 32).map_err(|m| {
        let hint = if bytes.starts_with(signed::PUBLIC_KEY_HEADER.as_bytes()) {
            " (this is a public key; sign with the secret `safespec.key`)"
        } else {
            ""
        };
        Error::Key { path: path.into(), message: format!("not a secret key: {m}{hint}") }
    })?;
    let seed: [u8; 32] = seed.try_into().map_err(|_| Error::Key { path: path.into(), message: "a secret key has 32 bytes".into() })?;
    Ok(SecretKey::from_seed(&seed))
}

/// Read a public key file written by [`keygen`] (see [`safespec_runtime::signed`]).
pub fn read_public_key(path: &str) -> Result<PublicKey> {
    let bytes = read_key_file(path)?;
    if bytes.starts_with(SECRET_KEY_HEADER.as_bytes()) {
        return Err(Error::Key {
            path: path.into(),
            message: "this is a secret key; trust the public `safespec.pub` (and keep the secret key out of the repository)".into(),
        });
    }
    signed::parse_public_key(&bytes).map(PublicKey).map_err(|e| Error::Key { path: path.into(), message: e.to_string() })
}

/// Where the signature of the artifact at `artifact` lives by default: `artifact.sig`.
pub fn signature_path(artifact: &str) -> String {
    format!("{artifact}.sig")
}

/// The signature file text of `bytes` (an artifact file's exact contents) under `key`.
pub fn sign_bytes(key: &SecretKey, bytes: &[u8]) -> String {
    signed::signature_file_text(&key.0.sign(bytes))
}

/// Sign `bytes` and write the signature file to `path` atomically.
pub fn write_signature(path: &str, key: &SecretKey, bytes: &[u8]) -> Result<()> {
    crate::io::write_atomic(Path::new(path), sign_bytes(key, bytes).as_bytes())
}

/// Check that the signature file at `signature` is a valid signature of `bytes` (the file at
/// `artifact`) by `key`: [`Error::SignatureMissing`] when there is no such file,
/// [`Error::Signature`] with the runtime's code when it is malformed or does not verify.
pub fn check_signature(signature: &str, artifact: &str, bytes: &[u8], key: &PublicKey) -> Result<()> {
    let sig = match std::fs::read(signature) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            return Err(Error::SignatureMissing { path: signature.into(), artifact: artifact.into() })
        }
        Err(e) => return Err(Error::Read { path: signature.into(), message: format!("cannot read `{signature}`: {e}") }),
    };
    signed::verify_signature(bytes, &sig, key.as_bytes()).map_err(|e| Error::Signature {
        path: signature.into(),
        code: e.code(),
        message: e.to_string(),
        help: e.help(),
    })
}

/// The signature file of the artifact at `artifact`: `explicit` (`--signature`) or
/// `artifact.sig`. It may not be the artifact itself or one of the command's other `inputs`
/// (a signature is never written over an input), and standard input (`-`) has no default.
pub fn signature_target(artifact: &str, explicit: Option<&str>, inputs: &[&str]) -> Result<String> {
    let target = match explicit {
        Some(p) => p.to_string(),
        None if artifact == "-" => {
            return Err(Error::input("the artifact comes from standard input: name its signature file with `--signature FILE`"))
        }
        None => signature_path(artifact),
    };
    let same =
        |other: &str| other == target || matches!((std::fs::canonicalize(other), std::fs::canonicalize(&target)), (Ok(a), Ok(b)) if a == b);
    if let Some(clash) = std::iter::once(artifact).chain(inputs.iter().copied()).find(|p| *p != "-" && same(p)) {
        return Err(Error::input(format!("the signature file `{target}` is the input `{clash}`; name another with `--signature FILE`")));
    }
    Ok(target)
}

/// What the signing step after the gate did.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
#[serde(tag = "signature", rename_all = "snake_case")]
pub enum SignOutcome {
    /// The verdict was `holds`: the signature was written.
    Signed {
        /// The signature file.
        path: String,
    },
    /// The verdict was not `holds`: nothing was signed, and a signature file already at the
    /// path (of an earlier run) was removed when `removed_stale`.
    Refused {
        /// The signature file that was not written.
        path: String,
        /// Whether an old signature file there was removed.
        removed_stale: bool,
    },
}

/// The signing step of the gate: sign `bytes` (the artifact exactly as checked) into `path`
/// when `holds`; otherwise write nothing and remove any signature already at `path`, so that no
/// signature file vouches for an artifact the gate refuses.
pub fn sign_if_holds(holds: bool, key: &SecretKey, path: &str, bytes: &[u8]) -> Result<SignOutcome> {
    if holds {
        write_signature(path, key, bytes)?;
        return Ok(SignOutcome::Signed { path: path.into() });
    }
    let removed_stale = match std::fs::remove_file(path) {
        Ok(()) => true,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => false,
        Err(source) => return Err(Error::Write { path: path.into(), source }),
    };
    Ok(SignOutcome::Refused { path: path.into(), removed_stale })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("safespec-sign-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    #[test]
    fn keygen_writes_a_private_key_that_reads_back_and_refuses_to_overwrite() {
        let d = dir("keygen");
        let r = keygen(&d, false).unwrap();
        let key = read_secret_key(&r.secret_key).unwrap();
        let public = read_public_key(&r.public_key).unwrap();
        assert_eq!(key.public_key(), public);
        assert_eq!(public.hex(), r.public_key_hex);
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let mode = std::fs::metadata(&r.secret_key).unwrap().permissions().mode() & 0o777;
            assert_eq!(mode, 0o600);
        }
        let before = std::fs::read(&r.secret_key).unwrap();
        assert!(matches!(keygen(&d, false), Err(Error::KeyExists { .. })));
        assert_eq!(std::fs::read(&r.secret_key).unwrap(), before, "the old key is untouched");
        let again = keygen(&d, true).unwrap();
        assert_ne!(again.public_key_hex, r.public_key_hex, "a fresh key");
        assert_eq!(read_secret_key(&again.secret_key).unwrap().public_key().hex(), again.public_key_hex);
        let leftovers: Vec<_> = std::fs::read_dir(&d).unwrap().filter_map(|e| e.ok()).map(|e| e.file_name()).collect();
        assert_eq!(leftovers.len(), 2, "no temporary files left: {leftovers:?}");
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn a_signature_verifies_only_for_its_bytes_and_key() {
        let d = dir("sig");
        std::fs::create_dir_all(&d).unwrap();
        let sig = d.join("a.sig").display().to_string();
        let k = SecretKey::from_seed(&[5; 32]);
        write_signature(&sig, &k, b"artifact bytes").unwrap();
        check_signature(&sig, "a", b"artifact bytes", &k.public_key()).unwrap();
        let e = check_signature(&sig, "a", b"artifact bytez", &k.public_key()).unwrap_err();
        assert!(matches!(e, Error::Signature { code: "safespec::A0011", .. }), "{e}");
        let other = SecretKey::from_seed(&[6; 32]).public_key();
        assert!(matches!(check_signature(&sig, "a", b"artifact bytes", &other), Err(Error::Signature { code: "safespec::A0011", .. })));
        let missing = d.join("none.sig").display().to_string();
        assert!(matches!(check_signature(&missing, "a", b"x", &other), Err(Error::SignatureMissing { .. })));
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn only_a_holding_verdict_is_signed_and_a_stale_signature_goes() {
        let d = dir("step");
        std::fs::create_dir_all(&d).unwrap();
        let sig = d.join("a.sig").display().to_string();
        let k = SecretKey::from_seed(&[7; 32]);
        assert_eq!(sign_if_holds(true, &k, &sig, b"a").unwrap(), SignOutcome::Signed { path: sig.clone() });
        check_signature(&sig, "a", b"a", &k.public_key()).unwrap();
        assert_eq!(sign_if_holds(false, &k, &sig, b"a").unwrap(), SignOutcome::Refused { path: sig.clone(), removed_stale: true });
        assert!(!Path::new(&sig).exists());
        assert_eq!(sign_if_holds(false, &k, &sig, b"a").unwrap(), SignOutcome::Refused { path: sig.clone(), removed_stale: false });
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn a_signature_never_targets_an_input() {
        assert_eq!(signature_target("x/a.json", None, &["s.safe"]).unwrap(), "x/a.json.sig");
        assert!(signature_target("-", None, &[]).is_err());
        assert_eq!(signature_target("-", Some("a.sig"), &["s.safe"]).unwrap(), "a.sig");
        assert!(signature_target("a.json", Some("a.json"), &[]).is_err());
        assert!(signature_target("a.json", Some("s.safe"), &["s.safe"]).is_err());
        let here = std::env::current_dir().unwrap().join("Cargo.toml").display().to_string();
        assert!(signature_target("a.json", Some(&here), &["Cargo.toml"]).is_err(), "the same file by another name");
    }

    #[test]
    fn key_files_of_the_wrong_kind_or_shape_are_key_errors() {
        let d = dir("bad");
        let r = write_key_pair(&d, &SecretKey::from_seed(&[8; 32]), false).unwrap();
        let msg = |e: Error| e.to_string();
        assert!(msg(read_secret_key(&r.public_key).unwrap_err()).contains("this is a public key"));
        assert!(msg(read_public_key(&r.secret_key).unwrap_err()).contains("this is a secret key"));
        let junk = d.join("junk").display().to_string();
        std::fs::write(&junk, "safespec-ed25519-secret-key\n00\n").unwrap();
        let e = read_secret_key(&junk).unwrap_err();
        assert!(e.to_string().contains("safespec::E0511"), "{e}");
        assert!(!e.to_string().contains("00\n"), "the message does not echo key material");
        assert!(matches!(read_public_key(&d.join("nope").display().to_string()), Err(Error::Key { .. })));
        let _ = std::fs::remove_dir_all(&d);
    }
}
