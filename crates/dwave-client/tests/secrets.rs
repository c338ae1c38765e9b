#![allow(clippy::unwrap_used)]
//! The API token never reaches a log line, an error message or a `Debug` output: every
//! request of a session (failures included) runs under a captured TRACE subscriber, and every
//! error and configuration value met on the way is formatted both ways and searched.

mod common;

use std::io::Write;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use dwave_client::codec::{ProblemType, StructuredProblem};
use dwave_client::server::{ArmedFault, Fault, Route};
use dwave_client::{ApiToken, Client, ClientConfig, ConfigOptions, Job};

#[derive(Clone, Default)]
struct Capture(Arc<Mutex<Vec<u8>>>);

impl Write for Capture {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.0.lock().unwrap().extend_from_slice(buf);
        Ok(buf.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_token_appears_nowhere() {
    let capture = Capture::default();
    let writer = capture.clone();
    tracing::subscriber::set_global_default(
        tracing_subscriber::fmt()
            .with_max_level(tracing::Level::TRACE)
            .with_ansi(false)
            .with_writer(move || writer.clone())
            .finish(),
    )
    .unwrap();

    let server = common::server().await;
    let client = common::client(&server);
    let mut shown: Vec<String> = vec![format!("{client:?}"), format!("{:?}", client.config())];
    let solver = client.solver("sim_chimera_2").await.unwrap();
    let problem =
        StructuredProblem::new(ProblemType::Ising, [(0, 0.5)], [(0, 4, -1.0)], 0.0).unwrap();
    // A good call, a retried one, a lost submission, and failures of every kind.
    server.arm(ArmedFault {
        route: Route::Poll,
        fault: Fault::RateLimited { retry_after_s: 0 },
        count: 1,
    });
    server.arm(ArmedFault {
        route: Route::Submit,
        fault: Fault::DropAfterAccept,
        count: 1,
    });
    let jobs = [Job::new(problem.clone()).param("num_reads", 3)];
    client.sample(&solver, &jobs, None).await.unwrap()[0]
        .as_ref()
        .unwrap();
    server.arm(ArmedFault {
        route: Route::Answer,
        fault: Fault::MalformedBody,
        count: 1,
    });
    let fail = ArmedFault {
        route: Route::Submit,
        fault: Fault::FailProblem {
            message: "no".into(),
        },
        count: 1,
    };
    for armed in [None, Some(fail)] {
        if let Some(a) = armed {
            server.arm(a);
        }
        for result in client.sample(&solver, &jobs, None).await.unwrap() {
            if let Err(e) = result {
                shown.push(format!("{e} {e:?}"));
            }
        }
    }
    let bad = Job::new(problem.clone()).param("not_a_parameter", 1);
    let e = client.sample(&solver, &[bad], None).await.unwrap_err();
    shown.push(format!("{e} {e:?}"));
    // The wrong token of a stranger, and a refused connection, with the real token.
    let mut config = client.config().clone();
    config.token = ApiToken::new(format!("{}-wrong", common::TOKEN));
    let e = Client::new(config).unwrap().solvers().await.unwrap_err();
    shown.push(format!("{e} {e:?}"));
    let mut closed =
        ClientConfig::with_endpoint("http://127.0.0.1:9/sapi/v2/", ApiToken::new(common::TOKEN))
            .unwrap();
    closed.retry.total = 1;
    closed.request_timeout = Duration::from_secs(1);
    let e = Client::new(closed).unwrap().solvers().await.unwrap_err();
    shown.push(format!("{e} {e:?}"));
    // Configuration values and their errors.
    let options = ConfigOptions {
        token: Some(ApiToken::new(common::TOKEN)),
        region: Some("mars".into()),
        ..ConfigOptions::default()
    };
    shown.push(format!("{options:?}"));
    let e = ClientConfig::resolve(options, &|_| None, &[]).unwrap_err();
    shown.push(format!("{e} {e:?}"));
    server.shutdown().await;

    let log = String::from_utf8(capture.0.lock().unwrap().clone()).unwrap();
    assert!(
        log.contains("SAPI reply"),
        "the capture saw the client's own logs:\n{log}"
    );
    assert!(log.contains("reconciling"), "{log}");
    for text in shown.iter().chain(std::iter::once(&log)) {
        assert!(!text.contains(common::TOKEN), "token leaked in: {text}");
        assert!(
            !text.contains("do-not-log"),
            "token fragment leaked in: {text}"
        );
    }
    assert!(shown.len() >= 9, "{shown:?}");
}
