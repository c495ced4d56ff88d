//! API tokens: `Authorization: Bearer <token>`. Only a token's SHA-256 is stored; a token
//! is 32 random bytes, shown once when it is made. Each token is a user, who sees only
//! their own scenes and jobs (another user's ids answer 404, as ids that do not exist).

use crate::error::ApiError;
use crate::store::{Store, User};
use crate::Shared;
use axum::extract::FromRequestParts;
use axum::http::request::Parts;
use axum::http::StatusCode;
use sha2::{Digest, Sha256};

/// Random bytes as lowercase hex.
pub fn random_hex(bytes: usize) -> String {
    let mut b = vec![0u8; bytes];
    getrandom::fill(&mut b).expect("the system's random source");
    hex(&b)
}

fn hex(b: &[u8]) -> String {
    b.iter().map(|x| format!("{x:02x}")).collect()
}

pub fn hash_token(token: &str) -> String {
    hex(&Sha256::digest(token.as_bytes()))
}

/// A new user `name` and its token.
pub async fn create_user(store: &Store, name: &str) -> anyhow::Result<String> {
    let name = name.trim();
    if name.is_empty() || name.len() > 100 || name.chars().any(char::is_control) {
        anyhow::bail!("a user's name is 1 to 100 printable characters");
    }
    let token = format!("mlt_{}", random_hex(32));
    store
        .add_user(&random_hex(8), name, &hash_token(&token))
        .await?;
    Ok(token)
}

/// The one user of `--open` mode (made the first time).
pub async fn local_user(store: &Store) -> anyhow::Result<User> {
    const ID: &str = "local";
    if let Some(u) = store.user_by_id(ID).await? {
        return Ok(u);
    }
    // its token is random and never shown: open mode needs none
    store
        .add_user(ID, "local", &hash_token(&random_hex(32)))
        .await?;
    Ok(User {
        id: ID.into(),
        name: "local".into(),
    })
}

/// The user a request comes from: an extractor that answers 401 without a valid token.
pub struct Auth(pub User);

impl FromRequestParts<Shared> for Auth {
    type Rejection = ApiError;

    async fn from_request_parts(parts: &mut Parts, state: &Shared) -> Result<Auth, ApiError> {
        let header = parts
            .headers
            .get(axum::http::header::AUTHORIZATION)
            .and_then(|v| v.to_str().ok());
        let token = header.and_then(|h| h.strip_prefix("Bearer ").map(str::trim));
        match (token, &state.open_user) {
            (None, Some(u)) => Ok(Auth(u.clone())),
            (None, None) => Err(ApiError::new(
                StatusCode::UNAUTHORIZED,
                "an API token is needed: send 'Authorization: Bearer <token>' \
                 (make one with 'manylights serve token create NAME')",
            )),
            (Some(t), _) => match state.store.user_by_token(&hash_token(t)).await? {
                Some(u) => Ok(Auth(u)),
                None => Err(ApiError::new(
                    StatusCode::UNAUTHORIZED,
                    "the API token is not valid",
                )),
            },
        }
    }
}
