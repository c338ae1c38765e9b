#![allow(clippy::unwrap_used)]
//! `ClientConfig::load` reading a real `dwave.conf` from disk (the pure resolution rules are
//! unit-tested in `config.rs`).

use dwave_client::{ClientConfig, ClientError, ConfigOptions};

#[test]
fn a_config_file_on_disk_is_read_with_its_profiles() {
    let dir = std::env::temp_dir().join(format!("dwave-client-conf-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("dwave.conf");
    std::fs::write(
        &path,
        "[defaults]\nrequest_timeout = 7\n\n[local]\nendpoint = http://localhost:8123/sapi/v2\ntoken = file-token\n\n[prod]\nregion = eu-central-1\ntoken = other\n",
    )
    .unwrap();
    let options = |profile: &str| ConfigOptions {
        config_file: Some(path.clone()),
        profile: Some(profile.into()),
        ..ConfigOptions::default()
    };
    let local = ClientConfig::load(options("local")).unwrap();
    // The environment outranks the file; on a machine that sets these, the file is shadowed.
    if std::env::var("DWAVE_API_ENDPOINT").is_err() && std::env::var("DWAVE_API_REGION").is_err() {
        assert_eq!(local.endpoint, "http://localhost:8123/sapi/v2/");
        let prod = ClientConfig::load(options("prod")).unwrap();
        assert_eq!(
            prod.endpoint,
            "https://eu-central-1.cloud.dwavesys.com/sapi/v2/"
        );
    }
    assert_eq!(local.request_timeout, std::time::Duration::from_secs(7));
    let missing = ConfigOptions {
        config_file: Some(dir.join("absent.conf")),
        ..ConfigOptions::default()
    };
    match ClientConfig::load(missing) {
        Err(ClientError::Config { field, detail }) => {
            assert_eq!(field, "config_file");
            assert!(detail.contains("absent.conf"), "{detail}");
        }
        other => panic!("{other:?}"),
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
