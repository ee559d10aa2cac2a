//! The bearer token: when the server has one, every call (House, health and reflection alike)
//! must carry `authorization: Bearer <token>`, or it gets UNAUTHENTICATED.

use tonic::{Request, Status};

/// Checks one call's metadata against the token.
#[derive(Clone)]
pub struct TokenCheck {
    expected: Option<String>,
}

impl TokenCheck {
    /// A check for this token; `None` lets every call through.
    pub fn new(token: Option<String>) -> TokenCheck {
        TokenCheck {
            expected: token.map(|t| format!("Bearer {t}")),
        }
    }
}

/// Compares in time that depends only on the lengths, so the token cannot be guessed byte by
/// byte (`subtle` keeps the compiler from turning the comparison back into an early exit).
fn same(a: &[u8], b: &[u8]) -> bool {
    use subtle::ConstantTimeEq;
    a.ct_eq(b).into()
}

impl tonic::service::Interceptor for TokenCheck {
    fn call(&mut self, request: Request<()>) -> Result<Request<()>, Status> {
        let Some(expected) = &self.expected else {
            return Ok(request);
        };
        match request.metadata().get("authorization") {
            None => Err(Status::unauthenticated(
                "this server needs a token: send the metadata `authorization: Bearer <token>`",
            )),
            Some(given) if same(given.as_bytes(), expected.as_bytes()) => Ok(request),
            Some(_) => Err(Status::unauthenticated("the bearer token is wrong")),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tonic::service::Interceptor;

    fn call(check: &mut TokenCheck, header: Option<&str>) -> Result<(), tonic::Code> {
        let mut r = Request::new(());
        if let Some(h) = header {
            r.metadata_mut().insert("authorization", h.parse().unwrap());
        }
        check.call(r).map(|_| ()).map_err(|s| s.code())
    }

    #[test]
    fn only_the_exact_bearer_token_passes() {
        let mut check = TokenCheck::new(Some("s3cret".into()));
        assert_eq!(call(&mut check, Some("Bearer s3cret")), Ok(()));
        for bad in [
            None,
            Some("Bearer s3cre"),
            Some("Bearer s3cret2"),
            Some("s3cret"),
            Some("Basic s3cret"),
        ] {
            assert_eq!(
                call(&mut check, bad),
                Err(tonic::Code::Unauthenticated),
                "{bad:?}"
            );
        }
        assert_eq!(call(&mut TokenCheck::new(None), None), Ok(()));
    }
}
