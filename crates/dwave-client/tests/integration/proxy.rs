#![allow(clippy::unwrap_used)]
//! The token never reaches a proxy in clear. A loopback listener stands in for the proxy: with
//! every proxy variable of the environment pointing at it, a request to a plain-`http` (loopback)
//! endpoint must go straight to its endpoint and never reach the listener; an `https` endpoint
//! goes through the proxy only as a `CONNECT` tunnel, whose head carries no token.
//!
//! The requests are made by this test binary re-run as a child with the proxy variables set, so
//! that no test changes its own process's environment.

use std::io::Read;
use std::net::{TcpListener, TcpStream};
use std::time::{Duration, Instant};

use dwave_client::{ApiToken, Client, ClientConfig, ClientError, ConfigOptions};

use crate::common;

const TOKEN: &str = "PROXY-CHECK-SECRET-TOKEN";

/// A port on loopback with nothing listening (bound, then released).
fn closed_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// Everything the stand-in proxy received within `wait`, one entry per connection.
fn received(proxy: &TcpListener, wait: Duration) -> Vec<String> {
    proxy.set_nonblocking(true).unwrap();
    let deadline = Instant::now() + wait;
    let mut seen = Vec::new();
    while Instant::now() < deadline {
        match proxy.accept() {
            Ok((stream, _)) => seen.push(head_of(stream)),
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                std::thread::sleep(Duration::from_millis(20));
            }
            Err(e) => panic!("accept: {e}"),
        }
    }
    seen
}

/// What a client sent on a connection before it went quiet for half a second.
fn head_of(mut stream: TcpStream) -> String {
    stream.set_nonblocking(false).unwrap();
    stream
        .set_read_timeout(Some(Duration::from_millis(500)))
        .unwrap();
    let mut bytes = Vec::new();
    let mut buf = [0u8; 4096];
    while let Ok(n) = stream.read(&mut buf) {
        if n == 0 {
            break;
        }
        bytes.extend_from_slice(&buf[..n]);
    }
    String::from_utf8_lossy(&bytes).into_owned()
}

/// The variable that tells the re-run test binary it is the child that makes the requests.
const CHILD: &str = "DWAVE_CLIENT_PROXY_CHECK_CHILD";

#[test]
fn no_proxy_ever_sees_the_token() {
    if std::env::var_os(CHILD).is_some() {
        return requests_as_a_user_would();
    }
    // The stand-in proxy lives here; the requests are made by this test binary re-run with
    // every proxy variable pointing at it (the environment is set for the child only).
    let proxy = TcpListener::bind("127.0.0.1:0").unwrap();
    let proxy_url = format!("http://user:proxy-password@{}", proxy.local_addr().unwrap());
    let mut child = std::process::Command::new(std::env::current_exe().unwrap());
    child.arg(common::libtest_name(
        module_path!(),
        "no_proxy_ever_sees_the_token",
    ));
    child.args(["--exact", "--nocapture"]);
    child.env(CHILD, "1");
    for var in [
        "HTTP_PROXY",
        "http_proxy",
        "ALL_PROXY",
        "all_proxy",
        "HTTPS_PROXY",
        "https_proxy",
    ] {
        child.env(var, &proxy_url);
    }
    for var in ["NO_PROXY", "no_proxy", "DWAVE_API_PROXY"] {
        child.env_remove(var);
    }
    let output = child.output().unwrap();
    assert!(
        output.status.success(),
        "{}{}",
        String::from_utf8_lossy(&output.stdout),
        String::from_utf8_lossy(&output.stderr)
    );
    // Connections the child made are queued here whether or not it is still alive.
    let seen = received(&proxy, Duration::from_millis(300));
    assert!(!seen.is_empty(), "the https request did not use the proxy");
    for head in &seen {
        assert!(head.starts_with("CONNECT 127.0.0.1:"), "{head}");
        assert!(!head.contains(TOKEN), "{head}");
    }
}

/// The child's part: requests configured from the environment, as a user's would be.
#[tokio::main(flavor = "current_thread")]
async fn requests_as_a_user_would() {
    let options = |endpoint: String| ConfigOptions {
        token: Some(ApiToken::new(TOKEN)),
        endpoint: Some(endpoint),
        no_config_file: true,
        request_timeout: Some(1.0),
        ..ConfigOptions::default()
    };
    // 1. A plain-http loopback endpoint: straight to the closed port, refused at once.
    let endpoint = format!("http://127.0.0.1:{}/sapi/v2/", closed_port());
    let mut config = ClientConfig::load(options(endpoint.clone())).unwrap();
    // One try a request: a retry would only repeat what is checked.
    config.retry.total = 0;
    let shown = format!("{config:?}");
    assert!(!shown.contains("proxy-password"), "{shown}");
    let error = Client::new(config).unwrap().solvers().await.unwrap_err();
    assert!(matches!(error, ClientError::Transport { .. }), "{error}");
    // The same with the constructor that reads no environment.
    let mut direct = ClientConfig::with_endpoint(&endpoint, ApiToken::new(TOKEN)).unwrap();
    direct.retry.total = 0;
    assert!(direct.proxy.is_none());
    assert!(Client::new(direct).unwrap().solvers().await.is_err());
    // 2. An https endpoint: HTTPS_PROXY carries it as a CONNECT tunnel (which nobody answers).
    let endpoint = format!("https://127.0.0.1:{}/sapi/v2/", closed_port());
    let mut config = ClientConfig::load(options(endpoint)).unwrap();
    config.retry.total = 0;
    assert!(config.proxy.is_some());
    assert!(Client::new(config).unwrap().solvers().await.is_err());
}

/// A redirect to another origin is not followed: the token travels in `X-Auth-Token`, which the
/// HTTP client would carry along to wherever the redirect points.
#[tokio::test(flavor = "current_thread")]
async fn a_redirect_to_another_origin_is_not_followed() {
    let elsewhere = TcpListener::bind("127.0.0.1:0").unwrap();
    let redirecting = TcpListener::bind("127.0.0.1:0").unwrap();
    let location = format!(
        "http://{}/sapi/v2/solvers/remote/",
        elsewhere.local_addr().unwrap()
    );
    let endpoint = format!("http://{}/sapi/v2/", redirecting.local_addr().unwrap());
    let server = std::thread::spawn(move || {
        let (mut stream, _) = redirecting.accept().unwrap();
        let head = head_of(stream.try_clone().unwrap());
        let reply = format!(
            "HTTP/1.1 307 Temporary Redirect\r\nLocation: {location}\r\nContent-Length: 0\r\n\
             Connection: close\r\n\r\n"
        );
        std::io::Write::write_all(&mut stream, reply.as_bytes()).unwrap();
        head
    });
    let mut config = ClientConfig::with_endpoint(&endpoint, ApiToken::new(TOKEN)).unwrap();
    config.retry.total = 0;
    config.request_timeout = Duration::from_secs(2);
    let error = Client::new(config).unwrap().solvers().await.unwrap_err();
    assert!(error.to_string().contains("307"), "{error}");
    assert!(server.join().unwrap().contains(TOKEN));
    let seen = received(&elsewhere, Duration::from_millis(300));
    assert!(seen.is_empty(), "the redirect was followed: {seen:?}");
}
