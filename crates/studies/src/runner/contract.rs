//! The annealer's stream contract ([`sqa::STREAM_CONTRACT`]) recorded beside a result folder's
//! config, so that runs sampled under two contracts (the same config and seed, different
//! numbers) never end up in one folder or one merge.

use std::path::Path;

use anyhow::{Context, bail};

/// The file beside `config.toml` that names the stream contract of the folder's runs.
pub const CONTRACT_FILE: &str = "stream-contract";

/// The contract the runs in `folder` were sampled under: its file's; 1 for a folder that holds
/// results (runs or a search journal) but no file (written before contracts were recorded);
/// `None` for a folder without results.
pub(crate) fn recorded(folder: &Path) -> anyhow::Result<Option<u32>> {
    let path = folder.join(CONTRACT_FILE);
    match std::fs::read_to_string(&path) {
        Ok(text) => text.trim().parse().map(Some).map_err(|_| {
            anyhow::anyhow!(
                "{} should hold the annealer's stream contract (a number such as {}), not `{}`",
                path.display(),
                sqa::STREAM_CONTRACT,
                text.trim()
            )
        }),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            let holds_results = ["runs.jsonl", "journal.jsonl"]
                .iter()
                .any(|name| std::fs::metadata(folder.join(name)).is_ok_and(|m| m.len() > 0));
            Ok(holds_results.then_some(1))
        }
        Err(e) => Err(e).with_context(|| format!("reading {}", path.display())),
    }
}

/// Refuses `folder` if its runs were sampled under another contract than this build's.
pub(crate) fn check(folder: &Path) -> anyhow::Result<()> {
    match recorded(folder)? {
        Some(theirs) if theirs != sqa::STREAM_CONTRACT => bail!(
            "{} holds runs sampled under the annealer's stream contract {theirs} (its {CONTRACT_FILE} \
             file; a result folder without one predates the recording: 1), and this build samples \
             under contract {}: the same config and seed give other numbers, so the two are never \
             mixed; choose another --out (sqa::STREAM_CONTRACT's docs say what each version \
             changed: where it changed nothing your config uses, write {} into that file to go on)",
            folder.display(),
            sqa::STREAM_CONTRACT,
            sqa::STREAM_CONTRACT
        ),
        _ => Ok(()),
    }
}

/// Records this build's contract in `folder`.
pub(crate) fn record(folder: &Path) -> anyhow::Result<()> {
    let path = folder.join(CONTRACT_FILE);
    std::fs::write(&path, format!("{}\n", sqa::STREAM_CONTRACT))
        .with_context(|| format!("writing {}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_folder_of_another_contract_is_refused_and_an_empty_one_taken() {
        let dir = std::env::temp_dir().join(format!("contract-test-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        // No results yet: nothing to mix.
        assert_eq!(recorded(&dir).unwrap(), None);
        check(&dir).unwrap();
        // Results without the file: written before contracts were recorded, version 1.
        std::fs::write(dir.join("runs.jsonl"), "{}\n").unwrap();
        assert_eq!(recorded(&dir).unwrap(), Some(1));
        let refused = format!("{:#}", check(&dir).unwrap_err());
        assert!(refused.contains("stream contract 1"), "{refused}");
        assert!(refused.contains(CONTRACT_FILE), "{refused}");
        // Recorded by this build: taken.
        record(&dir).unwrap();
        check(&dir).unwrap();
        // A file that names no number is an error naming the file.
        std::fs::write(dir.join(CONTRACT_FILE), "two\n").unwrap();
        let bad = format!("{:#}", check(&dir).unwrap_err());
        assert!(
            bad.contains(CONTRACT_FILE) && bad.contains("`two`"),
            "{bad}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
