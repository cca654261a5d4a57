//! Prediction bands by Monte Carlo: the bifurcation diagram ([`super::predict`]) of `N`
//! parameter sets drawn from the profile's uncertainties, and per speed the percentiles of the
//! stable amplitude and of the unstable boundary, and the distribution of the LCO onset.
//!
//! **The draws.** Each `[uncertainty]` key with a spread is a normal with the profile's value
//! as its mean and its standard uncertainty (`U / k`, [`Profile::standard_uncertainty`]) as its
//! sd, independent of the others; the keys of the profile's `[covariance]` are drawn together
//! from that covariance (multivariate normal, `x = mu + L z` with `L` its Cholesky factor,
//! [`crate::model::profile::Covariance::cholesky`]). A draw that makes the profile invalid (a
//! negative mass, stiffness or damping, a cam that pushes: [`Profile::validate`]) is **redrawn**
//! from the same sample's stream, at most [`MAX_ATTEMPTS`] times; the number of redraws is
//! reported (the distribution sampled is then the normal truncated to the physical
//! parameters).
//!
//! **Determinism.** Sample `i`'s random stream is derived from `(seed, i)` only
//! ([`SampleStream`]), and the samples' results are collected in index order, so the result is
//! the same whatever the number of threads, and a shard (the samples `i` with
//! `i % shards == k - 1`) holds exactly the samples the unsharded run has at those indices.
//!
//! **Percentiles.** Of the values a quantity has over the samples that have one (a speed
//! without an LCO in a sample has no stable amplitude in it): the median and the ends of the
//! central interval of the coverage `c` (the `(1 - c)/2` and `(1 + c)/2` quantiles, linear
//! interpolation between order statistics). The Monte Carlo standard error of a `q` quantile
//! from `n` values is half the distance between the order statistics at `n q -/+ sqrt(n q (1 -
//! q))` (the binomial's 1 sd of the count below the quantile: distribution-free). A set of
//! fewer than [`min_samples`] values is refused for that coverage (no percentiles, the reason
//! said): each end of the interval must have at least [`MIN_TAIL_SAMPLES`] samples beyond it
//! expected, so that its standard error is bracketed by the sample.

use super::predict::{PredictError, PredictPlan, predict_checked};
use crate::model::{Param, Params, Profile};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Samples expected beyond each end of the central interval, at least.
pub const MIN_TAIL_SAMPLES: f64 = 3.0;
/// Most samples a study may ask for.
pub const MAX_SAMPLES: usize = 10_000_000;
/// Draws of one sample before an unphysical parameter set refuses the study.
pub const MAX_ATTEMPTS: u32 = 1000;

/// The default seed of a study (`flutterlab predict --monte-carlo`, the console's band).
pub const DEFAULT_SEED: u64 = 1;
/// The default coverage of a study's central interval.
pub const DEFAULT_COVERAGE: f64 = 0.95;

/// The fewest values the central interval of `coverage` is given for: `N (1 - c) / 2 >=`
/// [`MIN_TAIL_SAMPLES`].
pub fn min_samples(coverage: f64) -> usize {
    (2.0 * MIN_TAIL_SAMPLES / (1.0 - coverage) - 1e-9)
        .ceil()
        .max(1.0) as usize
}

/// Why a Monte Carlo study was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum McError {
    #[error("the coverage must be a fraction between 0 and 1 (e.g. 0.95), got {coverage}")]
    Coverage { coverage: f64 },
    #[error(
        "{n} samples are too few for a coverage of {coverage}: each end of the central \
         interval needs at least {MIN_TAIL_SAMPLES} samples beyond it expected \
         (N (1 - c) / 2 >= {MIN_TAIL_SAMPLES}), so N >= {min}"
    )]
    TooFew { n: usize, coverage: f64, min: usize },
    #[error("{n} samples is more than the {MAX_SAMPLES} a study takes")]
    TooMany { n: usize },
    #[error("the profile's [uncertainty] gives no parameter a spread: nothing to draw")]
    NothingUncertain,
    #[error(
        "sample {index}: {MAX_ATTEMPTS} draws in a row made the profile invalid (the last: \
         {field}: {reason}); the uncertainties are too wide for the values"
    )]
    Unphysical {
        index: usize,
        field: String,
        reason: String,
    },
    #[error("covariance.matrix: {reason}")]
    Covariance { reason: String },
    #[error("shard {k}/{shards}: a shard is K/N with 1 <= K <= N")]
    Shard { k: usize, shards: usize },
    #[error("{0}")]
    Plan(#[from] PredictError),
}

/// The Monte Carlo study: how many samples, the seed, the coverage of the interval.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct McSpec {
    pub n: usize,
    pub seed: u64,
    pub coverage: f64,
}

impl McSpec {
    pub fn validate(&self) -> Result<(), McError> {
        let c = self.coverage;
        if !(c.is_finite() && c > 0.0 && c < 1.0) {
            return Err(McError::Coverage { coverage: c });
        }
        if self.n > MAX_SAMPLES {
            return Err(McError::TooMany { n: self.n });
        }
        let min = min_samples(c);
        if self.n < min {
            return Err(McError::TooFew {
                n: self.n,
                coverage: c,
                min,
            });
        }
        Ok(())
    }

    /// The sample indices of shard `k` of `shards` (1-based `k`): `i % shards == k - 1`.
    pub fn shard_indices(&self, k: usize, shards: usize) -> Result<Vec<usize>, McError> {
        if shards == 0 || k == 0 || k > shards {
            return Err(McError::Shard { k, shards });
        }
        Ok((k - 1..self.n).step_by(shards).collect())
    }
}

/// SplitMix64's output function.
fn mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

const GOLDEN: u64 = 0x9E37_79B9_7F4A_7C15;

/// The random stream of one sample: SplitMix64 from a state derived from `(seed, index)`
/// only.
#[derive(Debug, Clone)]
pub struct SampleStream {
    state: u64,
    spare: Option<f64>,
}

impl SampleStream {
    pub fn new(seed: u64, index: usize) -> SampleStream {
        SampleStream {
            state: mix(mix(seed ^ GOLDEN).wrapping_add((index as u64).wrapping_mul(GOLDEN))),
            spare: None,
        }
    }

    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(GOLDEN);
        mix(self.state)
    }

    /// Uniform in (0, 1), never 0 or 1.
    pub fn uniform(&mut self) -> f64 {
        ((self.next_u64() >> 11) as f64 + 0.5) * (1.0 / (1u64 << 53) as f64)
    }

    /// Standard normal (Box-Muller, both values used).
    pub fn normal(&mut self) -> f64 {
        if let Some(z) = self.spare.take() {
            return z;
        }
        let (u1, u2) = (self.uniform(), self.uniform());
        let r = (-2.0 * u1.ln()).sqrt();
        let t = std::f64::consts::TAU * u2;
        self.spare = Some(r * t.sin());
        r * t.cos()
    }
}

/// The distribution the parameters are drawn from.
#[derive(Debug, Clone, PartialEq)]
pub struct Sampler {
    nominal: Params,
    /// The drawn keys, in the order of the profile's `[uncertainty]`.
    pub keys: Vec<String>,
    params: Vec<Param>,
    /// Standard uncertainty of each key (1 sd).
    pub sd: Vec<f64>,
    /// `x = mu + factor z`: rows by key, columns by normal deviate.
    factor: Vec<Vec<f64>>,
    /// The keys drawn together from the `[covariance]`.
    pub correlated: Vec<String>,
}

impl Sampler {
    /// The profile's distribution (the profile is checked: its `[covariance]` is symmetric
    /// positive semi-definite and agrees with its `[uncertainty]`).
    pub fn new(profile: &Profile) -> Result<Sampler, McError> {
        let nominal = Params::from_profile(profile);
        let mut keys = Vec::new();
        let mut params = Vec::new();
        let mut sd = Vec::new();
        for key in profile.uncertainty.keys() {
            let Some(p) = Param::from_key(key) else {
                continue;
            };
            let s = profile.standard_uncertainty(key);
            if s > 0.0 {
                keys.push(key.clone());
                params.push(p);
                sd.push(s);
            }
        }
        if keys.is_empty() {
            return Err(McError::NothingUncertain);
        }
        let n = keys.len();
        let mut factor = vec![vec![0.0; n]; n];
        for (i, (row, &s)) in factor.iter_mut().zip(&sd).enumerate() {
            row[i] = s;
        }
        let mut correlated = Vec::new();
        if let Some(c) = &profile.covariance {
            // Checked by the profile's validation; a profile built in code is checked here.
            let l = c
                .cholesky()
                .map_err(|reason| McError::Covariance { reason })?;
            let at: Vec<Option<usize>> = c
                .keys
                .iter()
                .map(|k| keys.iter().position(|x| x == k))
                .collect();
            for (a, ia) in at.iter().enumerate() {
                let Some(ia) = *ia else { continue };
                correlated.push(c.keys[a].clone());
                factor[ia] = vec![0.0; n];
                for (b, ib) in at.iter().enumerate() {
                    if let Some(ib) = *ib {
                        factor[ia][ib] = l[a][b];
                    }
                }
            }
        }
        Ok(Sampler {
            nominal,
            keys,
            params,
            sd,
            factor,
            correlated,
        })
    }

    /// The profile's values of the drawn keys.
    pub fn mean(&self) -> Vec<f64> {
        self.params.iter().map(|&p| self.nominal[p]).collect()
    }

    /// The drawn keys, as the summary reports them.
    pub fn key_info(&self) -> Vec<KeyInfo> {
        let mean = self.mean();
        self.keys
            .iter()
            .enumerate()
            .map(|(k, key)| KeyInfo {
                key: key.clone(),
                nominal: mean[k],
                sd: self.sd[k],
                correlated: self.correlated.contains(key),
            })
            .collect()
    }

    /// One draw of the keys from `stream` (not checked).
    pub fn draw_values(&self, stream: &mut SampleStream) -> Vec<f64> {
        let z: Vec<f64> = (0..self.keys.len()).map(|_| stream.normal()).collect();
        self.params
            .iter()
            .zip(&self.factor)
            .map(|(&p, row)| self.nominal[p] + row.iter().zip(&z).map(|(a, b)| a * b).sum::<f64>())
            .collect()
    }

    /// Sample `index` of the study with `seed`: the first draw of its stream that gives a valid
    /// profile, the values drawn, and how many draws that took.
    pub fn draw(
        &self,
        profile: &Profile,
        seed: u64,
        index: usize,
    ) -> Result<(Profile, Vec<f64>, u32), McError> {
        let mut stream = SampleStream::new(seed, index);
        let mut last = None;
        for attempt in 1..=MAX_ATTEMPTS {
            let values = self.draw_values(&mut stream);
            let mut params = self.nominal;
            for (&p, &v) in self.params.iter().zip(&values) {
                params[p] = v;
            }
            let mut drawn = profile.clone();
            params.write_to(&mut drawn);
            match drawn.validate() {
                Ok(()) => return Ok((drawn, values, attempt)),
                Err(e) => last = Some(e),
            }
        }
        let e = last.expect("at least one attempt");
        Err(McError::Unphysical {
            index,
            field: e.field,
            reason: e.problem,
        })
    }
}

/// What one sample gives: its draw and its prediction's per-speed summary.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Sample {
    pub index: usize,
    /// Draws it took to get a valid profile (1: the first was).
    pub attempts: u32,
    /// The drawn values, in the order of [`Sampler::keys`].
    pub values: Vec<f64>,
    /// Per plan speed, the stable amplitude, m.
    pub stable_amplitude_m: Vec<Option<f64>>,
    /// Per plan speed, the unstable boundary, m.
    pub unstable_boundary_m: Vec<Option<f64>>,
    pub onset_speed_m_s: Option<f64>,
    /// Simulator runs it took.
    pub runs: usize,
}

/// The samples at `indices` of the study: each drawn from its own stream and predicted, in
/// parallel, in the order of `indices`.
pub fn run_samples(
    profile: &Profile,
    plan: &PredictPlan,
    spec: &McSpec,
    indices: &[usize],
) -> Result<Vec<Sample>, McError> {
    plan.validate(profile)?;
    let sampler = Sampler::new(profile)?;
    indices
        .par_iter()
        .map(|&i| {
            let (drawn, values, attempts) = sampler.draw(profile, spec.seed, i)?;
            plan.validate(&drawn)?;
            let p = predict_checked(&drawn, plan);
            Ok(Sample {
                index: i,
                attempts,
                values,
                stable_amplitude_m: p.speeds.iter().map(|s| s.stable_amplitude_m).collect(),
                unstable_boundary_m: p.speeds.iter().map(|s| s.unstable_boundary_m).collect(),
                onset_speed_m_s: p.onset_speed_m_s,
                runs: p.runs.len(),
            })
        })
        .collect()
}

/// A quantile of a set of values, with its Monte Carlo standard error.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Quantile {
    /// The probability, e.g. 0.025.
    pub q: f64,
    pub value: f64,
    /// Monte Carlo standard error of the value (see the module documentation).
    pub mc_se: f64,
}

/// The percentiles of one quantity over the samples that have it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Percentiles {
    /// Samples that have a value.
    pub n: usize,
    /// The `(1 - c)/2` quantile; `None` with [`Percentiles::refused`].
    pub low: Option<Quantile>,
    pub median: Option<Quantile>,
    /// The `(1 + c)/2` quantile.
    pub high: Option<Quantile>,
    /// Why there are no percentiles.
    pub refused: Option<String>,
}

/// The `q` quantile of sorted `x` (linear between order statistics) with its standard error.
pub fn quantile(sorted: &[f64], q: f64) -> Quantile {
    let n = sorted.len();
    let at = |h: f64| {
        let h = h.clamp(0.0, (n - 1) as f64);
        let (f, c) = (h.floor() as usize, h.ceil() as usize);
        sorted[f] + (h - f as f64) * (sorted[c] - sorted[f])
    };
    let value = at((n - 1) as f64 * q);
    let nf = n as f64;
    let s = (nf * q * (1.0 - q)).sqrt();
    // 1-based order statistics at n q -/+ s, as 0-based positions.
    let lo = (nf * q - s).floor().max(1.0) - 1.0;
    let hi = (nf * q + s).ceil().min(nf) - 1.0;
    Quantile {
        q,
        value,
        mc_se: 0.5 * (at(hi) - at(lo)),
    }
}

/// The percentiles of `values` for `coverage` (refused below [`min_samples`]).
pub fn percentiles(values: impl Iterator<Item = f64>, coverage: f64) -> Percentiles {
    let mut x: Vec<f64> = values.collect();
    x.sort_by(f64::total_cmp);
    let n = x.len();
    let min = min_samples(coverage);
    if n < min {
        return Percentiles {
            n,
            low: None,
            median: None,
            high: None,
            refused: Some(format!(
                "{n} samples have a value here, fewer than the {min} a {coverage} interval needs"
            )),
        };
    }
    let a = 0.5 * (1.0 - coverage);
    Percentiles {
        n,
        low: Some(quantile(&x, a)),
        median: Some(quantile(&x, 0.5)),
        high: Some(quantile(&x, 1.0 - a)),
        refused: None,
    }
}

/// The percentiles at one speed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct McSpeed {
    pub speed_m_s: f64,
    pub stable_amplitude_m: Percentiles,
    pub unstable_boundary_m: Percentiles,
}

/// How many samples had their onset at one speed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OnsetCount {
    pub speed_m_s: f64,
    pub count: usize,
}

/// One key the study draws: the profile's value, its sd, whether it is drawn with others.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct KeyInfo {
    pub key: String,
    pub nominal: f64,
    pub sd: f64,
    /// Drawn together with other keys from the profile's `[covariance]`.
    pub correlated: bool,
}

/// One drawn key: the profile's value and sd, and the mean and sd of the draws.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DrawnKey {
    pub key: String,
    pub nominal: f64,
    pub sd: f64,
    pub drawn_mean: f64,
    pub drawn_sd: f64,
    /// Drawn together with other keys from the profile's `[covariance]`.
    pub correlated: bool,
}

/// The study's result.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct McSummary {
    pub samples: usize,
    pub seed: u64,
    pub coverage: f64,
    /// Monte Carlo standard error of the probability the central interval holds:
    /// `sqrt(c (1 - c) / N)`.
    pub coverage_mc_se: f64,
    /// Unphysical draws redrawn, in all, and the samples that needed one.
    pub redraws: u64,
    pub samples_redrawn: usize,
    pub parameters: Vec<DrawnKey>,
    pub speeds: Vec<McSpeed>,
    /// The onset speed's percentiles over the samples with an onset in the speeds.
    pub onset_speed_m_s: Percentiles,
    /// Per plan speed, the samples whose onset is there.
    pub onset_histogram: Vec<OnsetCount>,
    /// Samples without an onset in the speeds.
    pub onset_none: usize,
    /// Simulator runs, in all.
    pub runs: u64,
}

impl McSummary {
    /// The band as the sweep screen draws one ([`super::predict::Envelope`]): per speed the
    /// central interval of the stable amplitude and of the boundary (none where they were
    /// refused), "in all" when every sample has one there; the onset's interval.
    pub fn envelope(&self) -> super::predict::Envelope {
        let interval = |p: &Percentiles| match (&p.low, &p.high) {
            (Some(l), Some(h)) => Some((l.value, h.value)),
            _ => None,
        };
        super::predict::Envelope {
            speeds: self
                .speeds
                .iter()
                .map(|s| super::predict::EnvelopeAt {
                    speed_m_s: s.speed_m_s,
                    stable_amplitude_m: interval(&s.stable_amplitude_m),
                    stable_in_all: s.stable_amplitude_m.n == self.samples,
                    unstable_boundary_m: interval(&s.unstable_boundary_m),
                    boundary_in_all: s.unstable_boundary_m.n == self.samples,
                })
                .collect(),
            onset_speed_m_s: interval(&self.onset_speed_m_s),
            onset_in_all: self.onset_none == 0,
        }
    }
}

/// The summary of the study's `samples` (all of them, in index order) at the plan's `speeds`
/// for the drawn `keys` ([`Sampler::key_info`]).
pub fn summarise(
    keys: &[KeyInfo],
    speeds_m_s: &[f64],
    spec: &McSpec,
    samples: &[Sample],
) -> McSummary {
    let c = spec.coverage;
    let speeds = speeds_m_s
        .iter()
        .enumerate()
        .map(|(j, &u)| McSpeed {
            speed_m_s: u,
            stable_amplitude_m: percentiles(
                samples.iter().filter_map(|s| s.stable_amplitude_m[j]),
                c,
            ),
            unstable_boundary_m: percentiles(
                samples.iter().filter_map(|s| s.unstable_boundary_m[j]),
                c,
            ),
        })
        .collect();
    let onset_histogram = speeds_m_s
        .iter()
        .map(|&u| OnsetCount {
            speed_m_s: u,
            count: samples
                .iter()
                .filter(|s| s.onset_speed_m_s == Some(u))
                .count(),
        })
        .collect();
    let nf = samples.len() as f64;
    let parameters = keys
        .iter()
        .enumerate()
        .map(|(k, info)| {
            let m = samples.iter().map(|s| s.values[k]).sum::<f64>() / nf;
            let v = samples
                .iter()
                .map(|s| (s.values[k] - m).powi(2))
                .sum::<f64>()
                / (nf - 1.0).max(1.0);
            DrawnKey {
                key: info.key.clone(),
                nominal: info.nominal,
                sd: info.sd,
                drawn_mean: m,
                drawn_sd: v.sqrt(),
                correlated: info.correlated,
            }
        })
        .collect();
    McSummary {
        samples: samples.len(),
        seed: spec.seed,
        coverage: c,
        coverage_mc_se: (c * (1.0 - c) / nf).sqrt(),
        redraws: samples.iter().map(|s| u64::from(s.attempts - 1)).sum(),
        samples_redrawn: samples.iter().filter(|s| s.attempts > 1).count(),
        parameters,
        speeds,
        onset_speed_m_s: percentiles(samples.iter().filter_map(|s| s.onset_speed_m_s), c),
        onset_histogram,
        onset_none: samples
            .iter()
            .filter(|s| s.onset_speed_m_s.is_none())
            .count(),
        runs: samples.iter().map(|s| s.runs as u64).sum(),
    }
}

/// The whole study in one go: every sample, then the summary.
pub fn monte_carlo(
    profile: &Profile,
    plan: &PredictPlan,
    spec: &McSpec,
) -> Result<(McSummary, Vec<Sample>), McError> {
    spec.validate()?;
    let sampler = Sampler::new(profile)?;
    let indices: Vec<usize> = (0..spec.n).collect();
    let samples = run_samples(profile, plan, spec, &indices)?;
    Ok((
        summarise(&sampler.key_info(), &plan.speeds_m_s, spec, &samples),
        samples,
    ))
}

/// FNV-1a, 64 bits: the fingerprint of a study's inputs (not a cryptographic hash: it tells
/// shards of different studies apart).
pub fn fingerprint(text: &str) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in text.bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01B3);
    }
    format!("{h:016x}")
}
