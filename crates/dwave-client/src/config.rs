//! Client configuration with the precedence users of the official client know: explicit
//! options, then environment variables (`DWAVE_API_TOKEN`, `DWAVE_API_ENDPOINT`,
//! `DWAVE_API_REGION`, `DWAVE_API_SOLVER`, `DWAVE_PROFILE`, `DWAVE_CONFIG_FILE`), then the
//! `dwave.conf` profile, then defaults.
//!
//! `dwave.conf` is INI: `[defaults]` is inherited by every profile; files are read from
//! `$XDG_CONFIG_DIRS/dwave/dwave.conf` (default `/etc/xdg`), `$XDG_CONFIG_HOME/dwave/dwave.conf`
//! (default `~/.config`) and `./dwave.conf`, later files overriding earlier ones key by key, or
//! from `DWAVE_CONFIG_FILE` alone. `endpoint` and `region` exclude each other across levels: a
//! level that sets one clears the other from the levels below it.
//!
//! ## Proxies
//!
//! The token travels only over TLS or to loopback itself. A proxy (the `proxy` key of
//! `dwave.conf`, `DWAVE_API_PROXY`, or else the environment's `HTTPS_PROXY` / `https_proxy` /
//! `ALL_PROXY` / `all_proxy`, with `NO_PROXY` / `no_proxy` honoured) carries only `https`
//! requests, as a `CONNECT` tunnel whose content the proxy cannot read. A plain-`http` endpoint
//! (allowed only on loopback) is always reached directly: `HTTP_PROXY` and `http_proxy` are never
//! used, so no proxy ever sees a request with the token in clear.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Duration;

use crate::error::{ClientError, Result};
use crate::solver::SolverFilter;

/// The SAPI endpoint used when neither endpoint nor region is set.
pub const DEFAULT_ENDPOINT: &str = "https://cloud.dwavesys.com/sapi/";
/// The Metadata API that maps regions to endpoints.
pub const DEFAULT_METADATA_ENDPOINT: &str = "https://cloud.dwavesys.com/metadata/v1/";
/// The default region.
pub const DEFAULT_REGION: &str = "na-west-1";
/// Region codes known without asking the Metadata API.
pub const KNOWN_REGIONS: [&str; 3] = ["na-west-1", "eu-central-1", "na-east-1"];

/// An API token. It is sent only in `X-Auth-Token`; it has no `Display`, and its `Debug` shows
/// nothing of it.
#[derive(Clone, PartialEq, Eq)]
pub struct ApiToken(String);

impl ApiToken {
    /// Wraps a token.
    pub fn new(token: impl Into<String>) -> Self {
        ApiToken(token.into())
    }

    pub(crate) fn expose(&self) -> &str {
        &self.0
    }
}

impl std::fmt::Debug for ApiToken {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("ApiToken(<redacted>)")
    }
}

/// How the client waits for problems.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PollStrategy {
    /// `GET problems/?id=...&timeout=N`, repeated at once while a problem is open.
    LongPolling,
    /// `GET problems/?id=...` after 0.05 s, then 1.3 times longer each time, up to 60 s.
    Backoff,
}

/// Retries of idempotent requests (GET, DELETE) on 413, 429 and 503 with `Retry-After`, and
/// on transport errors, as urllib3's `Retry(total=10, backoff_factor=0.01, backoff_max=60)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RetryPolicy {
    /// Retries per request.
    pub total: u32,
    /// Backoff `factor * 2^(n-1)` between transport retries.
    pub backoff_factor: f64,
    /// Upper bound on any wait, `Retry-After` included.
    pub backoff_max: Duration,
}

impl Default for RetryPolicy {
    fn default() -> Self {
        RetryPolicy {
            total: 10,
            backoff_factor: 0.01,
            backoff_max: Duration::from_secs(60),
        }
    }
}

impl RetryPolicy {
    /// The wait before transport retry `n` (1-based).
    pub fn backoff(&self, n: u32) -> Duration {
        let secs = self.backoff_factor * 2f64.powi(n.saturating_sub(1) as i32);
        Duration::from_secs_f64(secs.min(self.backoff_max.as_secs_f64()))
    }
}

/// A complete, validated configuration.
#[derive(Debug, Clone)]
pub struct ClientConfig {
    /// SAPI base URL, ending in `/`.
    pub endpoint: String,
    /// The token.
    pub token: ApiToken,
    /// Which solver to use by default.
    pub solver: SolverFilter,
    /// Connect and read timeout of one request.
    pub request_timeout: Duration,
    /// Overall deadline of one sampling call; `None` waits for ever.
    pub polling_timeout: Option<Duration>,
    /// Long-poll `timeout` sent with each status request.
    pub poll_wait: Duration,
    /// Long polling or backoff.
    pub poll_strategy: PollStrategy,
    /// Retries of idempotent requests.
    pub retry: RetryPolicy,
    /// Extra headers sent with every request.
    pub headers: Vec<(String, String)>,
    /// Send submissions zlib-compressed with `Content-Encoding: deflate`.
    pub compress: bool,
    /// The region the endpoint came from, when no endpoint was given.
    pub region: Option<String>,
    /// The Metadata API that maps regions to endpoints.
    pub metadata_endpoint: String,
    /// The proxy for `https` requests; plain-`http` requests never use one.
    pub proxy: Option<ProxyConfig>,
}

/// A proxy for `https` requests: its URL (whose user name and password never show in `Debug` or
/// an error) and the hosts reached without it (`NO_PROXY`'s list).
#[derive(Clone, PartialEq, Eq)]
pub struct ProxyConfig {
    url: reqwest::Url,
    no_proxy: Option<String>,
}

impl ProxyConfig {
    /// A proxy from its URL (`http://host:port`, `https://host:port`, optionally with
    /// `user:password@`) and an optional `NO_PROXY` list.
    pub fn new(url: &str, no_proxy: Option<String>) -> Result<Self> {
        let text = url.trim();
        let url = reqwest::Url::parse(text).map_err(|e| {
            config(
                "proxy",
                format!("{:?} is not a URL: {e}", redact_userinfo(text)),
            )
        })?;
        if !matches!(url.scheme(), "http" | "https") || url.host_str().is_none() {
            return Err(config(
                "proxy",
                format!("{:?} is not an http(s) proxy URL", redact_userinfo(text)),
            ));
        }
        Ok(ProxyConfig { url, no_proxy })
    }

    /// The proxy's URL without its user name and password.
    pub fn shown(&self) -> String {
        let mut url = self.url.clone();
        // Setting either only fails for URLs that cannot have them, which a proxy URL can.
        let _ = url.set_username("");
        let _ = url.set_password(None);
        url.to_string()
    }

    /// The proxy as the HTTP client takes it: for `https` requests only.
    pub(crate) fn for_https(&self) -> std::result::Result<reqwest::Proxy, reqwest::Error> {
        let proxy = reqwest::Proxy::https(self.url.as_str())?;
        Ok(proxy.no_proxy(
            self.no_proxy
                .as_deref()
                .and_then(reqwest::NoProxy::from_string),
        ))
    }
}

impl std::fmt::Debug for ProxyConfig {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ProxyConfig")
            .field("url", &self.shown())
            .field("no_proxy", &self.no_proxy)
            .finish()
    }
}

/// Options set explicitly by the caller; every `None` falls through to the environment, the
/// file and the defaults.
#[derive(Debug, Clone, Default)]
pub struct ConfigOptions {
    /// API token.
    pub token: Option<ApiToken>,
    /// SAPI endpoint (clears `region` from lower levels).
    pub endpoint: Option<String>,
    /// Region code (clears `endpoint` from lower levels).
    pub region: Option<String>,
    /// Solver name or JSON filter object.
    pub solver: Option<String>,
    /// Profile of `dwave.conf`.
    pub profile: Option<String>,
    /// Config file to read instead of the usual locations.
    pub config_file: Option<PathBuf>,
    /// Skip config files altogether.
    pub no_config_file: bool,
    /// Request timeout in seconds.
    pub request_timeout: Option<f64>,
    /// Overall deadline in seconds.
    pub polling_timeout: Option<f64>,
}

/// The raw key-value options of one level.
type Level = BTreeMap<String, String>;

impl ClientConfig {
    /// Loads the configuration from `explicit`, the process environment and `dwave.conf`.
    pub fn load(explicit: ConfigOptions) -> Result<Self> {
        let env = |key: &str| std::env::var(key).ok().filter(|v| !v.is_empty());
        let files = if explicit.no_config_file {
            Vec::new()
        } else {
            read_config_files(explicit.config_file.clone(), &env)?
        };
        Self::resolve(explicit, &env, &files)
    }

    /// Resolves a configuration from explicit options, an environment and config file texts
    /// (`(name, text)` in increasing priority). Pure: the tests use it with fake environments.
    pub fn resolve(
        explicit: ConfigOptions,
        env: &dyn Fn(&str) -> Option<String>,
        files: &[(String, String)],
    ) -> Result<Self> {
        let profile_name = explicit.profile.clone().or_else(|| env("DWAVE_PROFILE"));
        let file_level = file_level(files, profile_name.as_deref())?;
        let env_level: Level = [
            ("token", "DWAVE_API_TOKEN"),
            ("endpoint", "DWAVE_API_ENDPOINT"),
            ("region", "DWAVE_API_REGION"),
            ("solver", "DWAVE_API_SOLVER"),
            ("headers", "DWAVE_API_HEADERS"),
            ("metadata_api_endpoint", "DWAVE_METADATA_API_ENDPOINT"),
            ("proxy", "DWAVE_API_PROXY"),
        ]
        .into_iter()
        .filter_map(|(key, var)| env(var).map(|v| (key.to_string(), v)))
        .collect();
        let mut explicit_level = Level::new();
        let mut put = |k: &str, v: Option<String>| {
            if let Some(v) = v {
                explicit_level.insert(k.into(), v);
            }
        };
        put("endpoint", explicit.endpoint.clone());
        put("region", explicit.region.clone());
        put("solver", explicit.solver.clone());
        put(
            "request_timeout",
            explicit.request_timeout.map(|v| v.to_string()),
        );
        put(
            "polling_timeout",
            explicit.polling_timeout.map(|v| v.to_string()),
        );
        let merged = merge([file_level, env_level, explicit_level]);
        let token = match explicit.token {
            Some(token) => token,
            None => merged
                .get("token")
                .map(ApiToken::new)
                .ok_or(ClientError::MissingToken)?,
        };
        let mut resolved = Self::from_level(&merged, token)?;
        resolved.proxy = proxy(&merged, env)?;
        Ok(resolved)
    }

    fn from_level(level: &Level, token: ApiToken) -> Result<Self> {
        let metadata_endpoint = check_endpoint(
            level
                .get("metadata_api_endpoint")
                .map_or(DEFAULT_METADATA_ENDPOINT, String::as_str),
        )?;
        let custom_metadata = metadata_endpoint != DEFAULT_METADATA_ENDPOINT;
        let (endpoint, region) = match (level.get("endpoint"), level.get("region")) {
            (Some(endpoint), _) => (endpoint.clone(), None),
            // A region the default Metadata API does not know is an error now; with another
            // Metadata API it is resolved by `resolve_region`.
            (None, Some(region))
                if custom_metadata && !KNOWN_REGIONS.contains(&region.as_str()) =>
            {
                (DEFAULT_ENDPOINT.to_string(), Some(region.clone()))
            }
            (None, Some(region)) => (region_endpoint(region)?, Some(region.clone())),
            (None, None) => (
                DEFAULT_ENDPOINT.to_string(),
                Some(DEFAULT_REGION.to_string()),
            ),
        };
        let endpoint = check_endpoint(&endpoint)?;
        let seconds = |key: &str| -> Result<Option<Duration>> {
            level
                .get(key)
                .map(|v| {
                    v.trim()
                        .parse::<f64>()
                        .ok()
                        .filter(|s| s.is_finite() && *s > 0.0)
                        .map(Duration::from_secs_f64)
                        .ok_or_else(|| {
                            config(key, format!("{v:?} is not a positive number of seconds"))
                        })
                })
                .transpose()
        };
        let poll_strategy = match level.get("poll_strategy").map(String::as_str) {
            None | Some("long-polling") => PollStrategy::LongPolling,
            Some("backoff") => PollStrategy::Backoff,
            Some(other) => {
                return Err(config(
                    "poll_strategy",
                    format!("{other:?}: expected long-polling or backoff"),
                ));
            }
        };
        let compress = match level
            .get("compress_qpu_problem_data")
            .map(|s| s.to_lowercase())
        {
            None => true,
            Some(v) if ["true", "1", "yes", "on"].contains(&v.as_str()) => true,
            Some(v) if ["false", "0", "no", "off"].contains(&v.as_str()) => false,
            Some(v) => {
                return Err(config(
                    "compress_qpu_problem_data",
                    format!("{v:?} is not a boolean"),
                ));
            }
        };
        Ok(ClientConfig {
            endpoint,
            token,
            solver: level
                .get("solver")
                .map(|s| SolverFilter::parse(s))
                .transpose()?
                .unwrap_or_default(),
            request_timeout: seconds("request_timeout")?.unwrap_or(Duration::from_secs(60)),
            polling_timeout: seconds("polling_timeout")?,
            poll_wait: seconds("poll_wait_time")?.unwrap_or(Duration::from_secs(30)),
            poll_strategy,
            retry: RetryPolicy::default(),
            headers: level
                .get("headers")
                .map(|h| parse_headers(h))
                .transpose()?
                .unwrap_or_default(),
            compress,
            region,
            metadata_endpoint,
            proxy: None,
        })
    }

    /// Whether the endpoint must be asked of the Metadata API: a region was configured (not an
    /// endpoint), and it is not the default region with the default Metadata API, which the
    /// official client short-circuits without a call.
    pub fn needs_region_lookup(&self) -> bool {
        match &self.region {
            None => false,
            Some(region) => {
                region != DEFAULT_REGION || self.metadata_endpoint != DEFAULT_METADATA_ENDPOINT
            }
        }
    }

    /// A configuration for a known endpoint and token, everything else default (for tests and
    /// the local server).
    pub fn with_endpoint(endpoint: &str, token: ApiToken) -> Result<Self> {
        let level = Level::from([("endpoint".to_string(), endpoint.to_string())]);
        Self::from_level(&level, token)
    }
}

fn config(field: &str, detail: impl Into<String>) -> ClientError {
    ClientError::Config {
        field: field.into(),
        detail: detail.into(),
    }
}

/// Merges levels, lowest priority first; `endpoint` and `region` exclude each other.
fn merge(levels: [Level; 3]) -> Level {
    let mut merged = Level::new();
    for level in levels {
        if level.contains_key("endpoint") {
            merged.remove("region");
        }
        if level.contains_key("region") {
            merged.remove("endpoint");
        }
        merged.extend(level);
    }
    merged
}

/// The SAPI endpoint of a region without a Metadata API call: the default endpoint for the
/// default region, the regional endpoint for the other known regions.
pub fn region_endpoint(region: &str) -> Result<String> {
    if region == DEFAULT_REGION {
        Ok(DEFAULT_ENDPOINT.into())
    } else if KNOWN_REGIONS.contains(&region) {
        Ok(format!("https://{region}.cloud.dwavesys.com/sapi/v2/"))
    } else {
        Err(config(
            "region",
            format!(
                "unknown region {region:?}; known: {}",
                KNOWN_REGIONS.join(", ")
            ),
        ))
    }
}

/// The proxy for `https` requests: the configured `proxy` (file or `DWAVE_API_PROXY`), else the
/// environment's `HTTPS_PROXY`, `https_proxy`, `ALL_PROXY`, `all_proxy`, in that order (the
/// `http` ones are never read: see the module's docs).
fn proxy(level: &Level, env: &dyn Fn(&str) -> Option<String>) -> Result<Option<ProxyConfig>> {
    let url = level.get("proxy").cloned().or_else(|| {
        ["HTTPS_PROXY", "https_proxy", "ALL_PROXY", "all_proxy"]
            .into_iter()
            .find_map(env)
    });
    let no_proxy = env("NO_PROXY").or_else(|| env("no_proxy"));
    url.map(|url| ProxyConfig::new(&url, no_proxy)).transpose()
}

/// `text` with whatever sits between `scheme://` and an `@` before the path replaced by `***`, so
/// that an error about a URL never echoes a user name or password, even one the parser refused.
pub fn redact_userinfo(text: &str) -> String {
    let Some(start) = text.find("://").map(|i| i + 3) else {
        return text.to_string();
    };
    let authority_end = text[start..]
        .find(['/', '?', '#'])
        .map_or(text.len(), |i| start + i);
    match text[start..authority_end].rfind('@') {
        Some(at) => format!("{}***{}", &text[..start], &text[start + at..]),
        None => text.to_string(),
    }
}

/// Parses `endpoint` as the HTTP client will, appends the trailing `/` to its path and refuses
/// plain http unless the parsed host is loopback (`localhost`, `127.0.0.0/8`, `[::1]`). The
/// decision is on the host of the parsed URL, never on the text: in `http://evil.example?@localhost/`
/// and `http://evil.example\@localhost/` the host is `evil.example`. An endpoint with a user
/// name or password is refused (the token authenticates), and no error echoes them. Returns the
/// URL as parsed.
pub fn check_endpoint(endpoint: &str) -> Result<String> {
    let text = endpoint.trim();
    let shown = redact_userinfo(text);
    let mut url = reqwest::Url::parse(text)
        .map_err(|e| config("endpoint", format!("{shown:?} is not a URL: {e}")))?;
    match url.scheme() {
        "https" => {}
        "http" if is_loopback(url.host_str()) => {}
        "http" => return Err(ClientError::InsecureEndpoint { endpoint: shown }),
        _ => {
            return Err(config(
                "endpoint",
                format!("{shown:?} is not an http(s) URL"),
            ));
        }
    }
    if !url.username().is_empty() || url.password().is_some() {
        return Err(config(
            "endpoint",
            format!("{shown:?} must not carry a user name or password (the token authenticates)"),
        ));
    }
    if url.query().is_some() || url.fragment().is_some() {
        return Err(config(
            "endpoint",
            format!("{shown:?} must not have a query or fragment"),
        ));
    }
    if !url.path().ends_with('/') {
        let path = format!("{}/", url.path());
        url.set_path(&path);
    }
    Ok(url.into())
}

/// Whether a parsed URL's host is on the loopback interface.
fn is_loopback(host: Option<&str>) -> bool {
    let Some(host) = host else {
        return false;
    };
    host == "localhost"
        || host
            .trim_start_matches('[')
            .trim_end_matches(']')
            .parse::<std::net::IpAddr>()
            .is_ok_and(|ip| ip.is_loopback())
}

fn parse_headers(text: &str) -> Result<Vec<(String, String)>> {
    text.lines()
        .filter(|l| !l.trim().is_empty())
        .map(|line| {
            line.split_once(':')
                .map(|(k, v)| (k.trim().to_string(), v.trim().to_string()))
                .filter(|(k, _)| !k.is_empty())
                .ok_or_else(|| config("headers", format!("{line:?} is not `Name: value`")))
        })
        .collect()
}

/// Reads the config files in increasing priority.
fn read_config_files(
    explicit: Option<PathBuf>,
    env: &dyn Fn(&str) -> Option<String>,
) -> Result<Vec<(String, String)>> {
    if let Some(path) = explicit.or_else(|| env("DWAVE_CONFIG_FILE").map(PathBuf::from)) {
        let text = std::fs::read_to_string(&path)
            .map_err(|e| config("config_file", format!("{}: {e}", path.display())))?;
        return Ok(vec![(path.display().to_string(), text)]);
    }
    let mut paths: Vec<PathBuf> = Vec::new();
    let dirs = env("XDG_CONFIG_DIRS").unwrap_or_else(|| "/etc/xdg".into());
    // XDG_CONFIG_DIRS lists the most important first; read it last.
    for dir in dirs.split(':').rev().filter(|d| !d.is_empty()) {
        paths.push(PathBuf::from(dir).join("dwave/dwave.conf"));
    }
    let home = env("XDG_CONFIG_HOME")
        .map(PathBuf::from)
        .or_else(|| env("HOME").map(|h| PathBuf::from(h).join(".config")));
    if let Some(home) = home {
        paths.push(home.join("dwave/dwave.conf"));
    }
    paths.push(PathBuf::from("dwave.conf"));
    Ok(paths
        .into_iter()
        .filter_map(|p| {
            std::fs::read_to_string(&p)
                .ok()
                .map(|t| (p.display().to_string(), t))
        })
        .collect())
}

/// Sections of an INI text, in order: `(name, key-values)`.
fn parse_ini(name: &str, text: &str) -> Result<Vec<(String, Level)>> {
    let mut sections: Vec<(String, Level)> = Vec::new();
    for (number, raw) in text.lines().enumerate() {
        let line = raw.trim();
        if line.is_empty() || line.starts_with('#') || line.starts_with(';') {
            continue;
        }
        if let Some(section) = line.strip_prefix('[').and_then(|l| l.strip_suffix(']')) {
            sections.push((section.trim().to_string(), Level::new()));
            continue;
        }
        let (key, value) = line.split_once(['=', ':']).ok_or_else(|| {
            config(
                name,
                format!("line {}: {line:?} is not `key = value`", number + 1),
            )
        })?;
        let (_, values) = sections.last_mut().ok_or_else(|| {
            config(
                name,
                format!("line {}: {key:?} before any [section]", number + 1),
            )
        })?;
        values.insert(key.trim().to_lowercase(), value.trim().to_string());
    }
    Ok(sections)
}

/// The options of the selected profile of the merged files, `[defaults]` inherited.
fn file_level(files: &[(String, String)], profile: Option<&str>) -> Result<Level> {
    let mut defaults = Level::new();
    let mut profiles: Vec<(String, Level)> = Vec::new();
    for (name, text) in files {
        for (section, values) in parse_ini(name, text)? {
            if section == "defaults" {
                defaults.extend(values);
            } else if let Some((_, existing)) = profiles.iter_mut().find(|(s, _)| *s == section) {
                existing.extend(values);
            } else {
                profiles.push((section, values));
            }
        }
    }
    let chosen = profile
        .map(str::to_string)
        .or_else(|| defaults.get("profile").cloned())
        .or_else(|| profiles.first().map(|(s, _)| s.clone()));
    let mut level = defaults;
    level.remove("profile");
    if let Some(chosen) = chosen {
        match profiles.iter().find(|(s, _)| *s == chosen) {
            Some((_, values)) => level.extend(values.clone()),
            None if chosen == "defaults" => {}
            None if profile.is_some() => {
                return Err(config(
                    "profile",
                    format!("no profile [{chosen}] in the config files"),
                ));
            }
            None => {}
        }
    }
    Ok(level)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    fn env_of(pairs: &[(&str, &str)]) -> impl Fn(&str) -> Option<String> + use<> {
        let map: BTreeMap<String, String> = pairs
            .iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect();
        move |key: &str| map.get(key).cloned().filter(|v| !v.is_empty())
    }

    const FILE: &str = "\
[defaults]
token = file-token
request_timeout = 12
[prod]
region = eu-central-1
solver = {\"topology\": \"pegasus\"}
[local]
endpoint = http://127.0.0.1:9000/sapi/v2
";

    fn files() -> Vec<(String, String)> {
        vec![("dwave.conf".into(), FILE.into())]
    }

    #[test]
    fn precedence_is_explicit_then_env_then_file() {
        let cfg = ClientConfig::resolve(ConfigOptions::default(), &env_of(&[]), &files()).unwrap();
        assert_eq!(
            cfg.endpoint,
            "https://eu-central-1.cloud.dwavesys.com/sapi/v2/"
        );
        assert_eq!(cfg.request_timeout, Duration::from_secs(12));
        assert_eq!(cfg.token.expose(), "file-token");
        assert_eq!(cfg.solver.topology.as_deref(), Some("pegasus"));
        let env = env_of(&[
            ("DWAVE_API_TOKEN", "env-token"),
            ("DWAVE_API_ENDPOINT", "https://e.example/sapi"),
        ]);
        let cfg = ClientConfig::resolve(ConfigOptions::default(), &env, &files()).unwrap();
        assert_eq!(cfg.token.expose(), "env-token");
        // The environment's endpoint clears the file's region.
        assert_eq!(cfg.endpoint, "https://e.example/sapi/");
        let explicit = ConfigOptions {
            token: Some(ApiToken::new("arg-token")),
            region: Some("na-east-1".into()),
            ..ConfigOptions::default()
        };
        let cfg = ClientConfig::resolve(explicit, &env, &files()).unwrap();
        assert_eq!(cfg.token.expose(), "arg-token");
        assert_eq!(
            cfg.endpoint,
            "https://na-east-1.cloud.dwavesys.com/sapi/v2/"
        );
    }

    #[test]
    fn profiles_and_defaults() {
        let env = env_of(&[("DWAVE_PROFILE", "local")]);
        let cfg = ClientConfig::resolve(ConfigOptions::default(), &env, &files()).unwrap();
        assert_eq!(cfg.endpoint, "http://127.0.0.1:9000/sapi/v2/");
        assert_eq!(cfg.token.expose(), "file-token");
        let missing = ConfigOptions {
            profile: Some("staging".into()),
            ..ConfigOptions::default()
        };
        let err = ClientConfig::resolve(missing, &env_of(&[]), &files()).unwrap_err();
        assert!(err.to_string().contains("[staging]"), "{err}");
        let none = ClientConfig::resolve(ConfigOptions::default(), &env_of(&[]), &[]);
        assert!(matches!(none, Err(ClientError::MissingToken)));
        let env = env_of(&[("DWAVE_API_TOKEN", "t")]);
        let cfg = ClientConfig::resolve(ConfigOptions::default(), &env, &[]).unwrap();
        assert_eq!(cfg.endpoint, DEFAULT_ENDPOINT);
    }

    #[test]
    fn bad_values_name_their_field() {
        let env = env_of(&[("DWAVE_API_TOKEN", "t"), ("DWAVE_API_REGION", "mars-1")]);
        let err = ClientConfig::resolve(ConfigOptions::default(), &env, &[]).unwrap_err();
        assert!(
            err.to_string().contains("region") && err.to_string().contains("mars-1"),
            "{err}"
        );
        let bad = vec![(
            "x.conf".to_string(),
            "[p]\nrequest_timeout = soon\n".to_string(),
        )];
        let env = env_of(&[("DWAVE_API_TOKEN", "t")]);
        let err = ClientConfig::resolve(ConfigOptions::default(), &env, &bad).unwrap_err();
        assert!(err.to_string().contains("request_timeout"), "{err}");
        let garbled = vec![("x.conf".to_string(), "token\n".to_string())];
        let err = ClientConfig::resolve(ConfigOptions::default(), &env, &garbled).unwrap_err();
        assert!(err.to_string().contains("x.conf"), "{err}");
    }

    #[test]
    fn plain_http_only_to_loopback() {
        assert!(check_endpoint("http://127.0.0.1:8080/sapi/v2").is_ok());
        assert!(check_endpoint("http://localhost/sapi/").is_ok());
        assert!(check_endpoint("http://[::1]:80/sapi/").is_ok());
        // Forms a URL parser reads differently from a naive split on '@' or '/'.
        assert!(check_endpoint("HTTP://LOCALHOST:8080/sapi").is_ok());
        assert_eq!(
            check_endpoint("http://127.0.0.1:8080/sapi/v2").unwrap(),
            "http://127.0.0.1:8080/sapi/v2/"
        );
        for bad in [
            "http://cloud.dwavesys.com/sapi/",
            "http://127.0.0.1.evil.example/",
            "http://user@10.0.0.1/",
            "http://evil.example?@localhost/",
            "http://evil.example\\@localhost/",
            "http://evil.example#@localhost/",
            "http://evil.example/@localhost/",
            "http://127.0.0.1@evil.example/",
            "http://localhost.evil.example/",
            "http://localhost:80@evil.example/",
            "http://[::1]@evil.example/",
        ] {
            assert!(
                matches!(
                    check_endpoint(bad),
                    Err(ClientError::InsecureEndpoint { .. })
                ),
                "{bad}"
            );
        }
        assert!(check_endpoint("ftp://x/").is_err());
    }

    #[test]
    fn an_endpoints_user_name_and_password_are_refused_and_never_echoed() {
        for bad in [
            "http://user:pw@evil.example/",
            "https://user:pw@cloud.dwavesys.com/sapi/",
            "http://user:pw@127.0.0.1/",
            "https://user:pw@host/sapi?x=1",
            "http://user:pw@[not a host/",
            "gopher://user:pw@host/",
        ] {
            let err = check_endpoint(bad).unwrap_err().to_string();
            assert!(
                !err.contains("user:") && !err.contains("pw@"),
                "{bad}: {err}"
            );
            assert!(err.contains("***@"), "{bad}: {err}");
        }
        assert_eq!(
            redact_userinfo("https://a:b@host:1/p@q"),
            "https://***@host:1/p@q"
        );
        assert_eq!(redact_userinfo("https://host/p@q"), "https://host/p@q");
        assert_eq!(redact_userinfo("no scheme@x"), "no scheme@x");
    }

    #[test]
    fn a_proxy_carries_https_only_and_its_password_never_shows() {
        let base = [("DWAVE_API_TOKEN", "t")];
        let resolve = |pairs: &[(&str, &str)], files: &[(String, String)]| {
            let env = env_of(&[&base[..], pairs].concat());
            ClientConfig::resolve(ConfigOptions::default(), &env, files).unwrap()
        };
        // HTTP_PROXY and http_proxy are never read: they would carry plain-http requests.
        let cfg = resolve(
            &[
                ("HTTP_PROXY", "http://proxy:1"),
                ("http_proxy", "http://proxy:2"),
            ],
            &[],
        );
        assert!(cfg.proxy.is_none());
        // Ocean's `proxy` key, then DWAVE_API_PROXY above it, then the environment's https ones.
        let file = vec![(
            "x.conf".to_string(),
            "[p]\nproxy = http://me:secret@file-proxy:3128\n".to_string(),
        )];
        let cfg = resolve(&[("HTTPS_PROXY", "http://env-proxy:1")], &file);
        let proxy = cfg.proxy.as_ref().unwrap();
        assert_eq!(proxy.shown(), "http://file-proxy:3128/");
        for text in [format!("{cfg:?}"), format!("{proxy:?}")] {
            assert!(!text.contains("secret") && !text.contains("me:s"), "{text}");
        }
        let cfg = resolve(&[("DWAVE_API_PROXY", "http://dwave-proxy:8")], &file);
        assert_eq!(cfg.proxy.unwrap().shown(), "http://dwave-proxy:8/");
        for var in ["HTTPS_PROXY", "https_proxy", "ALL_PROXY", "all_proxy"] {
            let cfg = resolve(&[(var, "http://env-proxy:9")], &[]);
            assert_eq!(cfg.proxy.unwrap().shown(), "http://env-proxy:9/", "{var}");
        }
        let env = env_of(&[&base[..], &[("HTTPS_PROXY", "socks9://u:hidden@x")]].concat());
        let err = ClientConfig::resolve(ConfigOptions::default(), &env, &[]).unwrap_err();
        let text = err.to_string();
        assert!(text.contains("proxy") && !text.contains("hidden"), "{text}");
    }

    #[test]
    fn the_token_never_shows() {
        let env = env_of(&[("DWAVE_API_TOKEN", "SECRET-TOKEN-123")]);
        let cfg = ClientConfig::resolve(ConfigOptions::default(), &env, &[]).unwrap();
        let options = ConfigOptions {
            token: Some(ApiToken::new("SECRET-TOKEN-123")),
            ..ConfigOptions::default()
        };
        for text in [
            format!("{cfg:?}"),
            format!("{options:?}"),
            format!("{:?}", cfg.token),
        ] {
            assert!(!text.contains("SECRET"), "{text}");
        }
    }
}
