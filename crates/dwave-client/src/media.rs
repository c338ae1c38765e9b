//! SAPI's vendor media types and the version ranges the client accepts (spec §1.2).

/// One vendor media type and the versions accepted in answers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MediaType {
    /// The type without parameters.
    pub essence: &'static str,
    /// Lowest accepted `(major, minor)`.
    pub min: (u32, u32),
    /// First major version not accepted.
    pub below_major: u32,
}

/// `GET solvers/remote/`.
pub const SOLVER_LIST: MediaType = v3("application/vnd.dwave.sapi.solver-definition-list+json");
/// `GET solvers/remote/{name}`.
pub const SOLVER: MediaType = v3("application/vnd.dwave.sapi.solver-definition+json");
/// `POST problems/`, `GET problems/?id=`, `DELETE problems/`.
pub const PROBLEMS: MediaType = v3("application/vnd.dwave.sapi.problems+json");
/// `GET problems/{id}/`.
pub const PROBLEM: MediaType = v3("application/vnd.dwave.sapi.problem+json");
/// `GET problems/{id}/info`.
pub const PROBLEM_INFO: MediaType = v3("application/vnd.dwave.sapi.problem-data+json");
/// `GET problems/{id}/messages`.
pub const PROBLEM_MESSAGES: MediaType = MediaType {
    essence: "application/vnd.dwave.sapi.problem-message+json",
    min: (2, 1),
    below_major: 4,
};
/// `GET problems/{id}/answer`.
pub const ANSWER: MediaType = MediaType {
    essence: "application/vnd.dwave.sapi.problem-answer+json",
    min: (2, 1),
    below_major: 4,
};

/// `GET {metadata}/regions/` (the Metadata API).
pub const REGIONS: MediaType = MediaType {
    essence: "application/vnd.dwave.metadata.regions+json",
    min: (1, 0),
    below_major: 2,
};

const fn v3(essence: &'static str) -> MediaType {
    MediaType {
        essence,
        min: (3, 0),
        below_major: 4,
    }
}

impl MediaType {
    /// The `Accept` header value (`...; version=3.0.0`, or the type's own major version).
    pub fn accept(&self) -> String {
        format!(
            "{}; version={}.0.0",
            self.essence,
            self.min.0.max(self.below_major - 1)
        )
    }

    /// The `Content-Type` a server sends with a 2xx answer.
    pub fn content_type(&self) -> String {
        self.accept()
    }

    /// Checks a 2xx answer's `Content-Type` (strict mode): the same essence and a `version`
    /// parameter within the accepted range.
    pub fn check(&self, content_type: Option<&str>) -> Result<(), String> {
        let value = content_type.ok_or("no Content-Type")?;
        let mut parts = value.split(';').map(str::trim);
        let essence = parts.next().unwrap_or_default();
        if !essence.eq_ignore_ascii_case(self.essence) {
            return Err(format!("Content-Type {value:?}, expected {}", self.essence));
        }
        let version = parts
            .filter_map(|p| p.split_once('='))
            .find(|(k, _)| k.trim().eq_ignore_ascii_case("version"))
            .map(|(_, v)| v.trim().trim_matches('"'))
            .ok_or_else(|| format!("Content-Type {value:?} has no version"))?;
        let mut numbers = version.split('.').map(|n| n.parse::<u32>());
        let (Some(Ok(major)), minor) = (numbers.next(), numbers.next()) else {
            return Err(format!("version {version:?} is not a number"));
        };
        let minor = match minor {
            Some(Ok(m)) => m,
            None => 0,
            Some(Err(_)) => return Err(format!("version {version:?} is not a number")),
        };
        if (major, minor) >= self.min && major < self.below_major {
            Ok(())
        } else {
            Err(format!("version {version} outside the accepted range"))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn versions_are_checked() {
        assert!(
            PROBLEMS
                .check(Some(
                    "application/vnd.dwave.sapi.problems+json; version=3.0.0"
                ))
                .is_ok()
        );
        assert!(
            PROBLEMS
                .check(Some(
                    "application/vnd.dwave.sapi.problems+json; version=3.4"
                ))
                .is_ok()
        );
        assert!(
            PROBLEMS
                .check(Some(
                    "application/vnd.dwave.sapi.problems+json; version=2.9"
                ))
                .is_err()
        );
        assert!(
            PROBLEMS
                .check(Some(
                    "application/vnd.dwave.sapi.problems+json; version=4.0.0"
                ))
                .is_err()
        );
        assert!(
            PROBLEMS
                .check(Some("application/vnd.dwave.sapi.problems+json"))
                .is_err()
        );
        assert!(PROBLEMS.check(Some("application/json")).is_err());
        assert!(PROBLEMS.check(None).is_err());
        assert!(
            ANSWER
                .check(Some(
                    "application/vnd.dwave.sapi.problem-answer+json; version=2.1.0"
                ))
                .is_ok()
        );
    }
}
