//! `flutterlab predict-merge`: the shards of a Monte Carlo study (`predict --monte-carlo N
//! --shard K/S --out part-K.json`) combined into the document the unsharded run gives, byte
//! for byte. Shards of different studies (their inputs' fingerprints differ), a missing or
//! repeated shard, a file that is not a whole shard are refused with the file named.

use super::predict::{
    SHARD_FORMAT, ShardFile, inputs_fingerprint, mc_document, mc_error, mc_table,
};
use super::{CliError, emit};
use crate::analysis::monte_carlo::{self as mc, KeyInfo, McSpec};
use clap::Args;
use serde_json::Value;
use std::path::PathBuf;

/// Combine the shards of a Monte Carlo prediction into its document.
#[derive(Debug, Args)]
pub struct PredictMergeArgs {
    /// The shard files (`predict --monte-carlo N --shard K/S --out FILE`), every K once.
    #[arg(value_name = "FILE", required = true)]
    pub files: Vec<PathBuf>,
    /// Write the document to this file (never overwritten; written beside it and renamed
    /// when whole).
    #[arg(long, value_name = "PATH")]
    pub out: Option<PathBuf>,
    /// Print the JSON document instead of the table.
    #[arg(long)]
    pub json: bool,
}

/// The inputs' entries that differ between two studies.
fn differences(a: &Value, b: &Value) -> Vec<String> {
    let (Some(a), Some(b)) = (a.as_object(), b.as_object()) else {
        return vec!["inputs".to_string()];
    };
    let mut keys: Vec<&String> = a.keys().chain(b.keys()).collect();
    keys.sort();
    keys.dedup();
    keys.into_iter()
        .filter(|k| a.get(*k) != b.get(*k))
        .map(|k| k.to_string())
        .collect()
}

/// Reads and checks one shard file.
fn read_shard(path: &std::path::Path) -> Result<ShardFile, CliError> {
    let shown = path.display();
    let text = std::fs::read_to_string(path)
        .map_err(|e| CliError::usage(format!("{shown}: cannot read the shard file: {e}")))?;
    let file: ShardFile = serde_json::from_str(&text).map_err(|e| {
        CliError::usage(format!(
            "{shown}: not a whole shard file of `predict --monte-carlo --shard`: {e}"
        ))
    })?;
    if file.format != SHARD_FORMAT {
        return Err(CliError::usage(format!(
            "{shown}: format {:?}, not {SHARD_FORMAT:?}",
            file.format
        )));
    }
    if inputs_fingerprint(&file.inputs) != file.fingerprint {
        return Err(CliError::usage(format!(
            "{shown}: its fingerprint {} does not match its inputs (the file was edited or \
             damaged)",
            file.fingerprint
        )));
    }
    Ok(file)
}

/// The study's spec, keys and speeds from a shard's inputs.
fn study(shown: &str, inputs: &Value) -> Result<(McSpec, Vec<KeyInfo>, Vec<f64>), CliError> {
    let bad = |what: &str| CliError::usage(format!("{shown}: inputs.{what} is missing or wrong"));
    let spec = McSpec {
        n: inputs["samples"].as_u64().ok_or_else(|| bad("samples"))? as usize,
        seed: inputs["seed"].as_u64().ok_or_else(|| bad("seed"))?,
        coverage: inputs["coverage"].as_f64().ok_or_else(|| bad("coverage"))?,
    };
    spec.validate()
        .map_err(|e| CliError::usage(format!("{shown}: {}", mc_error(e).message)))?;
    let keys: Vec<KeyInfo> =
        serde_json::from_value(inputs["parameters"].clone()).map_err(|_| bad("parameters"))?;
    let speeds: Vec<f64> =
        serde_json::from_value(inputs["speeds_m_s"].clone()).map_err(|_| bad("speeds_m_s"))?;
    Ok((spec, keys, speeds))
}

/// Merges the shard files into the study's document (its JSON text) and table.
pub fn merge(files: &[PathBuf]) -> Result<(String, String), CliError> {
    let mut shards: Vec<(PathBuf, ShardFile)> = Vec::with_capacity(files.len());
    for path in files {
        let file = read_shard(path)?;
        let shown = path.display();
        if let Some((first_path, first)) = shards.first() {
            if file.fingerprint != first.fingerprint {
                return Err(CliError::usage(format!(
                    "{shown}: a shard of another study than {} (fingerprint {} against {}; \
                     differs in {})",
                    first_path.display(),
                    file.fingerprint,
                    first.fingerprint,
                    differences(&first.inputs, &file.inputs).join(", ")
                )));
            }
            if file.shards != first.shards {
                return Err(CliError::usage(format!(
                    "{shown}: shard {}/{}, but {} is shard {}/{}: the shards of one merge \
                     split the samples the same way",
                    file.shard,
                    file.shards,
                    first_path.display(),
                    first.shard,
                    first.shards
                )));
            }
        }
        if let Some((other, _)) = shards.iter().find(|(_, s)| s.shard == file.shard) {
            return Err(CliError::usage(format!(
                "{shown}: shard {}/{} again (also {}): each shard once",
                file.shard,
                file.shards,
                other.display()
            )));
        }
        shards.push((path.clone(), file));
    }
    let (first_path, first) = shards.first().expect("clap requires a file");
    let shown0 = first_path.display().to_string();
    let inputs = first.inputs.clone();
    let (spec, keys, speeds) = study(&shown0, &inputs)?;
    let total = first.shards;
    let missing: Vec<String> = (1..=total)
        .filter(|k| !shards.iter().any(|(_, s)| s.shard == *k))
        .map(|k| format!("{k}/{total}"))
        .collect();
    if !missing.is_empty() {
        return Err(CliError::usage(format!(
            "shard {} missing: the files given ({}) hold {} of the {total} shards",
            missing.join(", "),
            shards
                .iter()
                .map(|(p, s)| format!("{} = {}/{total}", p.display(), s.shard))
                .collect::<Vec<_>>()
                .join(", "),
            shards.len()
        )));
    }
    let mut all: Vec<Option<mc::Sample>> = vec![None; spec.n];
    for (path, file) in shards {
        let shown = path.display();
        let want = spec
            .shard_indices(file.shard, file.shards)
            .map_err(|e| CliError::usage(format!("{shown}: {e}")))?;
        let got: Vec<usize> = file.samples.iter().map(|s| s.index).collect();
        if got != want {
            return Err(CliError::usage(format!(
                "{shown}: shard {}/{} holds {} samples, not the {} with i % {} == {} in order \
                 (the file was cut or edited)",
                file.shard,
                file.shards,
                got.len(),
                want.len(),
                file.shards,
                file.shard - 1
            )));
        }
        for s in file.samples {
            if s.values.len() != keys.len()
                || s.stable_amplitude_m.len() != speeds.len()
                || s.unstable_boundary_m.len() != speeds.len()
                || s.attempts == 0
            {
                return Err(CliError::usage(format!(
                    "{shown}: sample {} does not fit the study's {} keys and {} speeds",
                    s.index,
                    keys.len(),
                    speeds.len()
                )));
            }
            let i = s.index;
            all[i] = Some(s);
        }
    }
    let samples: Vec<mc::Sample> = all
        .into_iter()
        .map(|s| s.expect("every index is in its shard"))
        .collect();
    let summary = mc::summarise(&keys, &speeds, &spec, &samples);
    Ok((mc_document(&inputs, &summary), mc_table(&inputs, &summary)))
}

/// Runs `flutterlab predict-merge`.
pub fn run(args: PredictMergeArgs) -> Result<(), CliError> {
    // An existing file is never replaced, so an input named as --out is refused here.
    let out = match &args.out {
        Some(p) => Some(super::plan_file(p, false, "--out")?),
        None => None,
    };
    let (doc, table) = merge(&args.files)?;
    if let Some(out) = out {
        super::write_planned(out, &doc, "--out")?;
    }
    if args.json { emit(&doc) } else { emit(&table) }
}
