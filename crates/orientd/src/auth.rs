//! Bearer-token authentication with scopes, from the `--auth-file` TOML.
//!
//! Every token is kept only as its SHA-256 digest; a presented token is hashed
//! and compared against every known digest in constant time (no early exit),
//! so neither timing nor the table's order reveals anything about secrets.

use anyhow::{Context, bail};
use serde::Deserialize;
use sha2::{Digest, Sha256};
use std::path::Path;
use subtle::ConstantTimeEq;

/// A permission a token can carry.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Scope {
    /// GET routes (attitudes, forces, streams, WebSocket, /metrics).
    Read,
    /// Sample ingest.
    Write,
    /// PUT, PATCH and DELETE of streams.
    Admin,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawToken {
    name: String,
    token: Option<String>,
    sha256: Option<String>,
    scopes: Vec<Scope>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFile {
    #[serde(default)]
    token: Vec<RawToken>,
}

#[derive(Clone)]
struct Entry {
    name: String,
    digest: [u8; 32],
    scopes: Vec<Scope>,
}

/// The loaded token table.
#[derive(Clone)]
pub struct AuthTable {
    entries: Vec<Entry>,
}

impl std::fmt::Debug for AuthTable {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let names: Vec<&str> = self.entries.iter().map(|e| e.name.as_str()).collect();
        f.debug_struct("AuthTable").field("tokens", &names).finish()
    }
}

/// The outcome of checking a request's credentials.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum AuthDecision {
    /// Allowed (as the named token).
    Allow(String),
    /// No or unknown token: 401.
    Unauthenticated,
    /// Known token without the scope: 403.
    Forbidden(String),
}

/// The WebSocket subprotocol the daemon selects when a client offers it.
pub const WS_PROTOCOL: &str = "orientd.v1";

/// The prefix of the WebSocket subprotocol that carries a token
/// (`bearer.TOKEN`), for browsers, which cannot set `Authorization` on a
/// WebSocket. It is read, never selected.
pub const WS_BEARER_PREFIX: &str = "bearer.";

/// The token of the first `bearer.TOKEN` entry among `Sec-WebSocket-Protocol`
/// header values (each a comma-separated list), or `None`.
pub fn subprotocol_token<'a>(values: impl Iterator<Item = &'a [u8]>) -> Option<&'a [u8]> {
    let prefix = WS_BEARER_PREFIX.as_bytes();
    values
        .flat_map(|v| v.split(|&b| b == b','))
        .map(<[u8]>::trim_ascii)
        .find_map(|p| p.strip_prefix(prefix))
        .filter(|t| !t.is_empty())
}

/// The token of a `Bearer` credential (RFC 6750 §2.1: `"Bearer" 1*SP
/// b64token`; the scheme is case-insensitive, RFC 9110 §11.1), or `None`.
#[must_use]
pub fn bearer_token(header: &[u8]) -> Option<&[u8]> {
    const SCHEME: &[u8] = b"bearer";
    if header.len() <= SCHEME.len() || !header[..SCHEME.len()].eq_ignore_ascii_case(SCHEME) {
        return None;
    }
    let rest = &header[SCHEME.len()..];
    if !rest.starts_with(b" ") {
        return None;
    }
    let token = rest.trim_ascii();
    if token.is_empty() || token.iter().any(u8::is_ascii_whitespace) {
        return None;
    }
    Some(token)
}

fn sha256(bytes: &[u8]) -> [u8; 32] {
    Sha256::digest(bytes).into()
}

impl AuthTable {
    /// Reads and validates an auth file.
    pub fn load(path: &Path) -> anyhow::Result<Self> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("reading auth file {}", path.display()))?;
        Self::parse(&text).with_context(|| format!("in auth file {}", path.display()))
    }

    /// Parses the TOML text of an auth file.
    pub fn parse(text: &str) -> anyhow::Result<Self> {
        let raw: RawFile = toml::from_str(text)?;
        let mut entries = Vec::new();
        for t in raw.token {
            let digest = match (&t.token, &t.sha256) {
                (Some(secret), None) => {
                    if secret.len() < 16 {
                        bail!(
                            "token {:?}: the secret must be at least 16 characters",
                            t.name
                        );
                    }
                    sha256(secret.as_bytes())
                }
                (None, Some(hex_digest)) => {
                    let bytes = hex::decode(hex_digest.trim())
                        .with_context(|| format!("token {:?}: sha256 is not hex", t.name))?;
                    bytes.try_into().map_err(|_| {
                        anyhow::anyhow!("token {:?}: sha256 must be 64 hex digits", t.name)
                    })?
                }
                _ => bail!(
                    "token {:?}: give exactly one of `token` or `sha256`",
                    t.name
                ),
            };
            if t.scopes.is_empty() {
                bail!("token {:?} has no scopes", t.name);
            }
            entries.push(Entry {
                name: t.name,
                digest,
                scopes: t.scopes,
            });
        }
        if entries.is_empty() {
            bail!("the auth file defines no [[token]]");
        }
        Ok(Self { entries })
    }

    /// Checks an `Authorization` header value for `scope`.
    #[must_use]
    pub fn check(&self, authorization: Option<&[u8]>, scope: Scope) -> AuthDecision {
        self.check_token(authorization.and_then(bearer_token), scope)
    }

    /// Checks a presented token (from `Authorization` or a WebSocket
    /// subprotocol) for `scope`.
    #[must_use]
    pub fn check_token(&self, token: Option<&[u8]>, scope: Scope) -> AuthDecision {
        let Some(token) = token else {
            return AuthDecision::Unauthenticated;
        };
        let d = sha256(token);
        let mut found: Option<&Entry> = None;
        for e in &self.entries {
            if bool::from(e.digest.ct_eq(&d)) {
                found = Some(e);
            }
        }
        match found {
            None => AuthDecision::Unauthenticated,
            Some(e) if e.scopes.contains(&scope) => AuthDecision::Allow(e.name.clone()),
            Some(e) => AuthDecision::Forbidden(e.name.clone()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plain_and_hashed_tokens() {
        let digest = hex::encode(sha256(b"reader-secret-0123456789"));
        let t = AuthTable::parse(&format!(
            "[[token]]\nname='w'\ntoken='writer-secret-0123456789'\nscopes=['write']\n\
             [[token]]\nname='r'\nsha256='{digest}'\nscopes=['read']\n"
        ))
        .unwrap();
        assert_eq!(
            t.check(Some(b"Bearer writer-secret-0123456789"), Scope::Write),
            AuthDecision::Allow("w".into())
        );
        assert_eq!(
            t.check(Some(b"Bearer writer-secret-0123456789"), Scope::Read),
            AuthDecision::Forbidden("w".into())
        );
        assert_eq!(
            t.check(Some(b"Bearer reader-secret-0123456789"), Scope::Read),
            AuthDecision::Allow("r".into())
        );
        assert_eq!(
            t.check(Some(b"Bearer nope"), Scope::Read),
            AuthDecision::Unauthenticated
        );
        assert_eq!(
            t.check(Some(b"Basic abc"), Scope::Read),
            AuthDecision::Unauthenticated
        );
        assert_eq!(t.check(None, Scope::Read), AuthDecision::Unauthenticated);
    }

    #[test]
    fn bearer_scheme_is_case_insensitive_with_one_or_more_spaces() {
        let t = AuthTable::parse(
            "[[token]]\nname='r'\ntoken='reader-secret-0123456789'\nscopes=['read']\n",
        )
        .unwrap();
        let allow = AuthDecision::Allow("r".into());
        for ok in [
            "Bearer reader-secret-0123456789",
            "bearer reader-secret-0123456789",
            "BEARER reader-secret-0123456789",
            "Bearer   reader-secret-0123456789",
            "Bearer reader-secret-0123456789 ",
        ] {
            assert_eq!(t.check(Some(ok.as_bytes()), Scope::Read), allow, "{ok:?}");
        }
        for bad in [
            "Bearerreader-secret-0123456789",
            "Bearer",
            "Bearer ",
            "Bearer reader-secret-0123456789 x",
            "Bearer reader-secret-012345678",
            "Bearer READER-SECRET-0123456789",
            "Basic reader-secret-0123456789",
            "reader-secret-0123456789",
        ] {
            assert_eq!(
                t.check(Some(bad.as_bytes()), Scope::Read),
                AuthDecision::Unauthenticated,
                "{bad:?}"
            );
        }
    }

    #[test]
    fn the_token_comes_from_the_bearer_subprotocol() {
        let tok = |vals: &[&'static str]| subprotocol_token(vals.iter().map(|v| v.as_bytes()));
        assert_eq!(
            tok(&["orientd.v1, bearer.reader-secret-0123456789"]),
            Some(&b"reader-secret-0123456789"[..])
        );
        assert_eq!(
            tok(&["orientd.v1", "bearer.abc"]),
            Some(&b"abc"[..]),
            "several header lines"
        );
        assert_eq!(tok(&["bearer.abc,orientd.v1"]), Some(&b"abc"[..]));
        assert_eq!(tok(&["orientd.v1"]), None);
        assert_eq!(tok(&["orientd.v1, bearer."]), None);
        assert_eq!(tok(&["Bearer abc"]), None);
        assert_eq!(tok(&[]), None);
    }

    #[test]
    fn bad_files() {
        for bad in [
            "",
            "[[token]]\nname='a'\nscopes=['read']\n",
            "[[token]]\nname='a'\ntoken='short'\nscopes=['read']\n",
            "[[token]]\nname='a'\ntoken='long-enough-secret-1'\nscopes=[]\n",
            "[[token]]\nname='a'\ntoken='long-enough-secret-1'\nscopes=['root']\n",
            "[[token]]\nname='a'\nsha256='zz'\nscopes=['read']\n",
        ] {
            assert!(AuthTable::parse(bad).is_err(), "{bad}");
        }
    }
}
