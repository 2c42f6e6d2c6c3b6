//! Signed artifacts: an Ed25519 signature over the artifact file's exact bytes, checked before
//! anything in the file is parsed.
//!
//! The content hash ([`crate::artifact::Artifact::content_sha256`]) is public and reproducible:
//! anyone can recompute it, so it shows integrity but not who made the file. Authenticity comes
//! only from the detached signature that `safespec verify SPEC --artifact A --sign KEY` writes
//! next to the artifact (`A.sig`) once every check of the CI gate holds. A robot that loads
//! artifacts with [`Runtime::from_signed`] therefore runs only what passed the gate.
//!
//! # File formats
//!
//! Both are UTF-8 text: a header line, then the bytes in hex (upper- or lower-case) on one
//! line; surrounding whitespace is ignored and nothing else may follow.
//!
//! ```text
//! safespec-ed25519-public-key
//! <64 hex digits: the 32-byte Ed25519 public key>
//! ```
//!
//! ```text
//! safespec-ed25519-signature
//! <128 hex digits: the 64-byte Ed25519 signature>
//! ```
//!
//! The raw forms (exactly 32 key bytes, exactly 64 signature bytes) are accepted too, for keys
//! compiled into the robot's binary. Signatures are checked with
//! [`ed25519_dalek::VerifyingKey::verify_strict`], which also rejects weak keys and
//! non-canonical signatures.

use crate::artifact::ArtifactError;
use crate::query::Runtime;
use ed25519_dalek::{Signature, VerifyingKey};

/// First line of a public key file.
pub const PUBLIC_KEY_HEADER: &str = "safespec-ed25519-public-key";

/// First line of a detached signature file.
pub const SIGNATURE_HEADER: &str = "safespec-ed25519-signature";

/// Length of an Ed25519 public key in bytes.
pub const PUBLIC_KEY_LEN: usize = 32;

/// Length of an Ed25519 signature in bytes.
pub const SIGNATURE_LEN: usize = 64;

impl Runtime {
    /// Load an artifact only if `signature` is a valid Ed25519 signature of exactly `bytes`
    /// by `public_key`; the signature is checked before a byte of the artifact is parsed, then
    /// the artifact is loaded as by [`Runtime::from_json`].
    ///
    /// `signature` and `public_key` are the contents of the `.sig` and `.pub` files (or their
    /// raw 64 and 32 bytes, see the [module docs](self)).
    ///
    /// ```
    /// use safespec_runtime::{artifact::ArtifactError, query::Runtime};
    ///
    /// // A signature of other bytes is refused before the artifact is even read.
    /// let key = [0x2a_u8; 32];
    /// let err = Runtime::from_signed(b"{}", &[0_u8; 64], &key).err();
    /// assert!(err.is_some());
    /// ```
    pub fn from_signed(bytes: &[u8], signature: &[u8], public_key: &[u8]) -> Result<Runtime, ArtifactError> {
        verify_signature(bytes, signature, public_key)?;
        let text = std::str::from_utf8(bytes).map_err(|e| {
            let valid = bytes.get(..e.valid_up_to()).unwrap_or_default();
            let line = 1 + valid.iter().filter(|b| **b == b'\n').count();
            let column = 1 + valid.iter().rev().take_while(|b| **b != b'\n').count();
            ArtifactError::Json { message: "the artifact is not UTF-8 text".into(), line, column }
        })?;
        Runtime::from_json(text)
    }
}

/// Check that `signature` is a valid signature of exactly `bytes` by `public_key` (both as
/// file contents or raw bytes, see the [module docs](self)).
pub fn verify_signature(bytes: &[u8], signature: &[u8], public_key: &[u8]) -> Result<(), ArtifactError> {
    let key = parse_public_key(public_key)?;
    let sig = parse_signature(signature)?;
    key.verify_strict(bytes, &sig).map_err(|_| ArtifactError::SignatureInvalid)
}

/// Parse a public key: a [`PUBLIC_KEY_HEADER`] file or the raw 32 bytes.
pub fn parse_public_key(bytes: &[u8]) -> Result<VerifyingKey, ArtifactError> {
    let raw = if bytes.len() == PUBLIC_KEY_LEN {
        bytes.to_vec()
    } else {
        parse_tagged_hex(bytes, PUBLIC_KEY_HEADER, PUBLIC_KEY_LEN).map_err(|e| ArtifactError::PublicKeyMalformed(e.to_string()))?
    };
    let arr: [u8; PUBLIC_KEY_LEN] =
        raw.try_into().map_err(|_| ArtifactError::PublicKeyMalformed(format!("a public key has {PUBLIC_KEY_LEN} bytes")))?;
    VerifyingKey::from_bytes(&arr).map_err(|_| ArtifactError::PublicKeyMalformed("the bytes are not an Ed25519 public key".into()))
}

/// Parse a signature: a [`SIGNATURE_HEADER`] file or the raw 64 bytes.
pub fn parse_signature(bytes: &[u8]) -> Result<Signature, ArtifactError> {
    let raw = if bytes.len() == SIGNATURE_LEN {
        bytes.to_vec()
    } else {
        parse_tagged_hex(bytes, SIGNATURE_HEADER, SIGNATURE_LEN).map_err(|e| ArtifactError::SignatureMalformed(e.to_string()))?
    };
    let arr: [u8; SIGNATURE_LEN] =
        raw.try_into().map_err(|_| ArtifactError::SignatureMalformed(format!("a signature has {SIGNATURE_LEN} bytes")))?;
    Ok(Signature::from_bytes(&arr))
}

/// The text of a signature file for `signature`.
pub fn signature_file_text(signature: &Signature) -> String {
    format!("{SIGNATURE_HEADER}\n{}\n", to_hex(&signature.to_bytes()))
}

/// The text of a public key file for `key`.
pub fn public_key_file_text(key: &VerifyingKey) -> String {
    format!("{PUBLIC_KEY_HEADER}\n{}\n", to_hex(key.as_bytes()))
}

/// Lower-case hex of `bytes`.
pub fn to_hex(bytes: &[u8]) -> String {
    const DIGITS: &[u8; 16] = b"0123456789abcdef";
    let mut s = String::with_capacity(2 * bytes.len());
    for b in bytes {
        for nibble in [b >> 4, b & 0xf] {
            s.push(char::from(DIGITS.get(usize::from(nibble)).copied().unwrap_or(b'0')));
        }
    }
    s
}

/// What is wrong with a tagged-hex key or signature file (never its contents).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TaggedHexError(String);

impl TaggedHexError {
    fn new(message: impl Into<String>) -> Self {
        TaggedHexError(message.into())
    }
}

impl std::fmt::Display for TaggedHexError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for TaggedHexError {}

/// Decode the tagged-hex text format shared by key and signature files: `header`, then exactly
/// `len` bytes as hex, separated and surrounded by whitespace only. The error says what is
/// wrong, without echoing the hex (it may be a secret key).
pub fn parse_tagged_hex(bytes: &[u8], header: &str, len: usize) -> Result<Vec<u8>, TaggedHexError> {
    let text = std::str::from_utf8(bytes).map_err(|_| TaggedHexError::new(format!("not a `{header}` file (not UTF-8 text)")))?;
    let mut words = text.split_whitespace();
    match words.next() {
        Some(h) if h == header => {}
        Some(_) => return Err(TaggedHexError::new(format!("the first line is not `{header}`"))),
        None => return Err(TaggedHexError::new(format!("the file is empty (expected a `{header}` file)"))),
    }
    let Some(hex) = words.next() else { return Err(TaggedHexError::new(format!("no hex digits after the `{header}` line"))) };
    if words.next().is_some() {
        return Err(TaggedHexError::new("unexpected text after the hex line"));
    }
    if hex.len() != 2 * len {
        return Err(TaggedHexError::new(format!("expected {} hex digits ({len} bytes), found {}", 2 * len, hex.len())));
    }
    let digit = |c: u8| char::from(c).to_digit(16).and_then(|d| u8::try_from(d).ok());
    hex.as_bytes()
        .chunks(2)
        .map(|pair| match pair {
            [hi, lo] => digit(*hi).zip(digit(*lo)).map(|(h, l)| (h << 4) | l),
            _ => None,
        })
        .collect::<Option<Vec<u8>>>()
        .ok_or_else(|| TaggedHexError::new("the hex line has a character that is not a hex digit"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use ed25519_dalek::{Signer, SigningKey};

    const EGG: &str = include_str!("../../examples/ci/egg_curling.artifact.json");

    fn key(seed: u8) -> SigningKey {
        SigningKey::from_bytes(&[seed; 32])
    }

    fn signed(bytes: &[u8], k: &SigningKey) -> (String, String) {
        (signature_file_text(&k.sign(bytes)), public_key_file_text(&k.verifying_key()))
    }

    #[test]
    fn a_signed_artifact_loads_in_file_and_raw_form() {
        let k = key(7);
        let (sig, pk) = signed(EGG.as_bytes(), &k);
        let rt = Runtime::from_signed(EGG.as_bytes(), sig.as_bytes(), pk.as_bytes()).unwrap();
        assert_eq!(rt.artifact(), Runtime::from_json(EGG).unwrap().artifact());
        let raw_sig = k.sign(EGG.as_bytes()).to_bytes();
        assert!(Runtime::from_signed(EGG.as_bytes(), &raw_sig, k.verifying_key().as_bytes()).is_ok());
    }

    #[test]
    fn every_flipped_byte_of_artifact_or_signature_is_refused_as_invalid() {
        let k = key(9);
        let bytes = EGG.as_bytes();
        let sig = k.sign(bytes).to_bytes();
        let pk = k.verifying_key().to_bytes();
        // Every 97th byte of the artifact (and the last), every byte of the raw signature.
        for i in (0..bytes.len()).step_by(97).chain([bytes.len() - 1]) {
            let mut b = bytes.to_vec();
            b[i] ^= 0x01;
            let err = Runtime::from_signed(&b, &sig, &pk).err().unwrap();
            assert_eq!(err, ArtifactError::SignatureInvalid, "artifact byte {i}");
            assert_eq!(err.code(), "safespec::A0011");
        }
        for i in 0..SIGNATURE_LEN {
            let mut s = sig;
            s[i] ^= 0x80;
            let err = Runtime::from_signed(bytes, &s, &pk).err().unwrap();
            assert_eq!(err, ArtifactError::SignatureInvalid, "signature byte {i}");
        }
    }

    #[test]
    fn another_key_is_refused() {
        let (sig, _) = signed(EGG.as_bytes(), &key(1));
        let other = public_key_file_text(&key(2).verifying_key());
        let err = Runtime::from_signed(EGG.as_bytes(), sig.as_bytes(), other.as_bytes()).err().unwrap();
        assert_eq!(err, ArtifactError::SignatureInvalid);
        assert!(!err.help().is_empty());
    }

    #[test]
    fn a_signed_but_invalid_artifact_is_still_refused_by_the_loader() {
        let k = key(3);
        let bad = EGG.replacen("\"seed\"", "\"seed\" ", 1);
        let (sig, pk) = signed(bad.as_bytes(), &k);
        let err = Runtime::from_signed(bad.as_bytes(), sig.as_bytes(), pk.as_bytes()).err().unwrap();
        assert_eq!(err.code(), "safespec::A0006", "{err}");
        let (sig, pk) = signed(b"\xff\xfe", &k);
        let err = Runtime::from_signed(b"\xff\xfe", sig.as_bytes(), pk.as_bytes()).err().unwrap();
        assert_eq!(err.code(), "safespec::A0001", "{err}");
    }

    #[test]
    fn malformed_key_and_signature_files_get_their_codes() {
        let k = key(4);
        let (sig, pk) = signed(EGG.as_bytes(), &k);
        let cases: Vec<(String, String, &str)> = vec![
            (sig.clone(), String::new(), "safespec::A0010"),
            (sig.clone(), pk.replace(PUBLIC_KEY_HEADER, "ssh-ed25519"), "safespec::A0010"),
            (sig.clone(), format!("{pk}extra\n"), "safespec::A0010"),
            (sig.clone(), format!("{PUBLIC_KEY_HEADER}\n{}zz\n", "0".repeat(62)), "safespec::A0010"),
            (sig.clone(), pk.replace(PUBLIC_KEY_HEADER, SIGNATURE_HEADER), "safespec::A0010"),
            (String::new(), pk.clone(), "safespec::A0009"),
            (sig[..sig.len() - 3].to_string(), pk.clone(), "safespec::A0009"),
            (sig.replace(SIGNATURE_HEADER, PUBLIC_KEY_HEADER), pk.clone(), "safespec::A0009"),
        ];
        for (s, p, code) in cases {
            let err = Runtime::from_signed(EGG.as_bytes(), s.as_bytes(), p.as_bytes()).err().unwrap();
            assert_eq!(err.code(), code, "{err} for sig {s:?} key {p:?}");
            assert!(!err.to_string().is_empty());
        }
        // Uppercase hex and CRLF line ends are the same file.
        let upper = pk.to_uppercase().replace(&PUBLIC_KEY_HEADER.to_uppercase(), PUBLIC_KEY_HEADER).replace('\n', "\r\n");
        assert!(Runtime::from_signed(EGG.as_bytes(), sig.as_bytes(), upper.as_bytes()).is_ok());
    }

    #[test]
    fn hex_round_trips() {
        let bytes: Vec<u8> = (0..=255).collect();
        let text = format!("h\n{}\n", to_hex(&bytes));
        assert_eq!(parse_tagged_hex(text.as_bytes(), "h", 256).unwrap(), bytes);
        assert!(parse_tagged_hex(text.as_bytes(), "h", 255).is_err());
    }
}
