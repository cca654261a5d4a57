//! A controller with the model, before the wind is on (issue 24): the design
//! ([`design`]: LQR with observer or rate feedback at a design speed, the sniffer
//! feed-forward's gain, the verdict with the loop's delay), the closed-loop flutter speed
//! ([`closed_loop_flutter`], with the V-g table [`closed_loop_table`]) and the closed-loop gust
//! response ([`gust_prediction`]). The glue between the model (`model::flap::linear_model`,
//! linearised at each speed) and the control layer's matrices (`control::flutter`,
//! `control::analysis`); the numbers are the control layer's.
//!
//! The plant the controller sees: the linearised section with the flap (linear stiffness,
//! viscous damping), its encoders `alpha`, `h`, `flap` as the measured channels, zero-order
//! held at the controller's sample rate. The loop's delay is the loop's own (a sample's
//! arrival to its command's departure) plus the servo's pure delay from the profile's `[flap]`
//! table.

use crate::control::analysis::{self, Check, LinearLaw, Plant};
use crate::control::discretize::zoh_with_delay;
use crate::control::feedforward::FeedforwardGains;
use crate::control::file::{ControllerFile, FileError, Kind, Provenance};
use crate::control::flutter::{self as cf, ClosedLoopIo, Crossing, Pole};
use crate::control::observer::LqrDesign;
use crate::control::rate_feedback::RateGains;
use crate::control::{Channel, Controller, Limits, LqrObserver, Measured, SnifferFeedforward};
use crate::model::flap::{LinearModel, LinearModelError, linear_model_from};
use crate::model::structure::{ALPHA, H};
use crate::model::{AeroModel, GustModel, ModelConfig, Params, Profile};
use nalgebra::{Complex, DMatrix, DVector};
use std::f64::consts::TAU;

/// The loop's own delay by default: one sample period at the rig's 1 kHz (the command leaves
/// with the next sample), s. The servo's pure delay is added to it.
pub const DEFAULT_LOOP_DELAY_S: f64 = 0.001;
/// Default LQR state weights on `h` (1/m^2), `h'` (1/(m/s)^2), `alpha` (1/rad^2),
/// `alpha'` (1/(rad/s)^2): Bryson's rule for 1 mm, 20 mm/s, 0.01 rad, 0.2 rad/s.
pub const DEFAULT_Q: [f64; 4] = [1.0e6, 2.5e3, 1.0e4, 25.0];
/// Default LQR weight on the flap command, 1/rad^2 (Bryson's rule for 0.1 rad).
pub const DEFAULT_R: f64 = 100.0;
/// Default rate-feedback gains: flap rad per rad/s of pitch rate and per m/s of plunge rate,
/// the rate filter's cut-off. Pitch-rate feedback alone, trailing edge up as the nose rises
/// (`flap = -k_alpha_dot alpha' = 0.2 alpha'`): on profiles/nata2-flap.toml
/// stable with 2 ms of delay up to 30 m/s at least (section-6.2); plunge-rate feedback of
/// either sign destabilises it there.
pub const DEFAULT_RATE_GAINS: RateGains = RateGains {
    k_alpha_dot_s: -0.2,
    k_h_dot_rad_s_per_m: 0.0,
    k_alpha: 0.0,
    k_h_rad_per_m: 0.0,
    cutoff_hz: 25.0,
};
/// The gust band the feed-forward's gain is chosen over, Hz (the dissertation's Fig 46).
pub const FEEDFORWARD_BAND_HZ: (f64, f64) = (1.5, 4.5);
/// The gust lift model of the feed-forward's design and of the demonstrations.
pub const DESIGN_GUST_MODEL: GustModel = GustModel::Kussner;
/// The channels the plant offers a law (no feed-through from the command).
pub const PLANT_CHANNELS: [Channel; 3] = [Channel::Alpha, Channel::H, Channel::Flap];
/// Speed resolution of the closed-loop flutter speed's bisection, m/s.
pub const CROSSING_TOL_M_S: f64 = 1e-4;

/// Why an analysis with a controller could not be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ControlAnalysisError {
    #[error("{0}")]
    Model(#[from] LinearModelError),
    #[error("{0}")]
    Control(#[from] crate::control::ControlError),
    #[error("the controller file: {0}")]
    File(#[from] FileError),
    #[error(
        "the controller runs at {file_hz} Hz but the profile's rig samples at {profile_hz} Hz \
         (rig.sample_rate_hz): design it for the rig's rate"
    )]
    SampleRate { file_hz: f64, profile_hz: f64 },
    #[error("{0}")]
    Invalid(String),
}

type Result<T> = std::result::Result<T, ControlAnalysisError>;

/// The linearised plant at `speed`: the flap's linear model (linear stiffness, viscous
/// damping, the gust lift `gust`), its encoders the channels, sampled every `dt_s`; with the
/// gust's input column.
pub fn plant_at(
    profile: &Profile,
    aero: AeroModel,
    gust: GustModel,
    speed: f64,
    dt_s: f64,
) -> Result<(Plant, LinearModel)> {
    let flap = profile.flap.as_ref().ok_or(LinearModelError::NoFlap)?;
    flap.validate(profile.rig.sample_rate_hz)
        .map_err(LinearModelError::BadFlap)?;
    let lm = linear_model_from(
        &Params::from_profile(profile),
        flap,
        ModelConfig::linear(aero).with_gust(gust),
        speed,
    )?;
    // the outputs are h, alpha, flap, then the accelerometers
    let rows = [1usize, 0, 2];
    let mut c = DMatrix::zeros(rows.len(), lm.dim());
    for (i, r) in rows.iter().enumerate() {
        c.row_mut(i).copy_from(&lm.c.row(*r));
    }
    let plant = Plant {
        a: lm.a.clone(),
        b: DMatrix::from_column_slice(lm.dim(), 1, lm.b.as_slice()),
        c,
        channels: PLANT_CHANNELS.to_vec(),
        dt_s,
    };
    Ok((plant, lm))
}

/// The loop's whole delay: its own and the servo's pure delay.
pub fn total_delay_s(profile: &Profile, loop_delay_s: f64) -> f64 {
    loop_delay_s + profile.flap.as_ref().map_or(0.0, |f| f.servo_delay_s)
}

/// How a controller is designed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Method {
    /// LQR on `h, h', alpha, alpha'` (weights `q`) and the command (`r`), with a Kalman
    /// observer from the encoders
    Lqr { q: [f64; 4], r: f64 },
    /// output feedback on the rates, the gains as given
    RateFeedback(RateGains),
}

/// A design's inputs.
#[derive(Debug, Clone, PartialEq)]
pub struct DesignSpec {
    pub speed_m_s: f64,
    pub aero: AeroModel,
    pub method: Method,
    /// add the sniffer feed-forward, its gain chosen for the least peak plunge over
    /// [`FEEDFORWARD_BAND_HZ`] at the design speed
    pub gust_feedforward: bool,
    /// the loop's own delay, s (the servo's is added)
    pub loop_delay_s: f64,
    /// how far the sniffer's reading leads the gust at the wing, s (0: the simulator's
    /// sniffer, which reads the gust angle at the wing)
    pub sniffer_lead_s: f64,
    pub provenance: Provenance,
}

/// A design and what it does at its design speed.
#[derive(Debug, Clone)]
pub struct Design {
    pub file: ControllerFile,
    /// the closed loop's poles at the design speed with the loop's delay (all of them)
    pub poles: Vec<Pole>,
    pub check: Check,
    /// the loop's delay the check used (the loop's own and the servo's), s
    pub delay_s: f64,
}

fn diag(v: &[f64]) -> DMatrix<f64> {
    DMatrix::from_diagonal(&DVector::from_column_slice(v))
}

/// The Kalman observer's noise: the encoders' quantisation (`count^2 / 12`) on the channels,
/// and on the plant a process noise on the rates (1 mm/s and 0.01 rad/s per sample) and a
/// small one on every other state (so every mode is excited).
fn observer_noise(profile: &Profile, lm: &LinearModel) -> (DMatrix<f64>, DMatrix<f64>) {
    let s = &profile.sensors;
    let flap = profile
        .flap
        .as_ref()
        .map_or(1e-3, |f| f.encoder_rad_per_count);
    let q = |c: f64| c * c / 12.0;
    let v = diag(&[
        q(s.pitch_encoder_rad_per_count),
        q(s.plunge_encoder_m_per_count),
        q(flap),
    ]);
    let n = lm.dim();
    let mut w = vec![1e-12; n];
    w[crate::model::structure::HD] = 1e-6;
    w[crate::model::structure::AD] = 1e-4;
    (diag(&w), v)
}

/// The limits a design writes: the profile's flap's.
fn limits_of(profile: &Profile) -> Result<Limits> {
    let f = profile.flap.as_ref().ok_or(LinearModelError::NoFlap)?;
    Ok(Limits {
        deflection_rad: f.deflection_limit_rad,
        rate_rad_s: f.rate_limit_rad_s,
    })
}

/// Designs a controller at the spec's speed on the profile's flap model.
pub fn design(profile: &Profile, spec: &DesignSpec) -> Result<Design> {
    let rate = profile.rig.sample_rate_hz;
    let dt = 1.0 / rate;
    let delay_s = total_delay_s(profile, spec.loop_delay_s);
    let (plant, lm) = plant_at(
        profile,
        spec.aero,
        GustModel::QuasiSteady,
        spec.speed_m_s,
        dt,
    )?;
    let limits = limits_of(profile)?;
    let mut file = match spec.method {
        Method::Lqr { q, r } => {
            let n = lm.dim();
            let mut qd = vec![0.0; n];
            qd[H] = q[0];
            qd[crate::model::structure::HD] = q[1];
            qd[ALPHA] = q[2];
            qd[crate::model::structure::AD] = q[3];
            let (w, v) = observer_noise(profile, &lm);
            let delay_samples = (delay_s / dt).round() as usize;
            let obs = LqrObserver::design(&LqrDesign {
                plant: plant.clone(),
                delay_samples,
                q: diag(&qd),
                r: diag(&[r]),
                w,
                v,
            })?;
            ControllerFile::from_lqr(&obs, limits, spec.speed_m_s, spec.provenance.clone())
        }
        Method::RateFeedback(gains) => {
            crate::control::RateFeedback::new(gains, dt)?;
            ControllerFile {
                kind: Kind::RateFeedback,
                parts: Vec::new(),
                sample_rate_hz: rate,
                design_speed_m_s: spec.speed_m_s,
                limits,
                provenance: spec.provenance.clone(),
                lqr: None,
                rate_feedback: Some(gains),
                feedforward: None,
            }
        }
    };
    let law = file
        .linear()?
        .ok_or_else(|| ControlAnalysisError::Invalid("the design has no feedback".into()))?;
    let check = analysis::check(&plant, &law, delay_s)?;
    let poles = cf::poles(&analysis::closed_loop(&plant, &law, delay_s)?, dt)?;
    if spec.gust_feedforward {
        let (gain, lag_s) = feedforward_design(profile, spec, &file, delay_s)?;
        let feedback = file.kind;
        file.kind = Kind::Sum;
        file.parts = vec![feedback, Kind::Feedforward];
        file.feedforward = Some(FeedforwardGains {
            gain,
            delay_s: 0.0,
            lead_s: 0.0,
            lag_s,
        });
    }
    // what the file says reads back as the same controller
    let text = file.to_toml()?;
    ControllerFile::parse(&text)?;
    Ok(Design {
        file,
        poles,
        check,
        delay_s,
    })
}

/// The share of the flap's rate limit the sniffer's noise may take through the
/// feed-forward: three standard deviations of the command's change per sample stay within it
/// (the loop's rate limit would otherwise hold the command, sample after sample: saturation,
/// which the armed loop's safety counts and disarms on).
pub const FEEDFORWARD_NOISE_RATE_SHARE: f64 = 0.25;

/// The sniffer's angle noise, rad (1 sd): its voltage noise and its quantisation through its
/// slope.
pub fn sniffer_noise_rad(profile: &Profile) -> f64 {
    let s = &profile.sensors;
    let q = s.sniffer_v_per_count / 12f64.sqrt();
    (s.sniffer_noise_v.powi(2) + q * q).sqrt() / s.sniffer_v_per_rad.abs()
}

/// The standard deviation of a unit-gain lag filter's (`lag_s`, Tustin) change per sample,
/// for white noise of unit standard deviation on its input: `sqrt(sum (h[k] - h[k-1])^2)`
/// over its impulse response `h`.
fn lag_step_sd(lag_s: f64, dt: f64) -> Result<f64> {
    let mut f = SnifferFeedforward::new(
        FeedforwardGains {
            gain: 1.0,
            delay_s: 0.0,
            lead_s: 0.0,
            lag_s,
        },
        dt,
    )?;
    let n = ((20.0 * lag_s / dt).ceil() as usize).max(4);
    let m = |x: f64| Measured {
        alpha_rad: 0.0,
        h_m: 0.0,
        flap_rad: 0.0,
        sniffer_rad: Some(x),
        speed_m_s: 0.0,
        accel_h_m_s2: None,
        accel_alpha_rad_s2: None,
    };
    let (mut prev, mut sum) = (0.0, 0.0);
    for k in 0..n {
        let h = f.demand(&m(if k == 0 { 1.0 } else { 0.0 }));
        sum += (h - prev) * (h - prev);
        prev = h;
    }
    Ok(sum.sqrt())
}

/// The feed-forward's gain and its lag: the lag the least that keeps the sniffer's noise
/// through the gain within [`FEEDFORWARD_NOISE_RATE_SHARE`] of the rate limit, and the gain
/// the best with that lag ([`feedforward_gain`]); a few rounds, as each depends on the other.
fn feedforward_design(
    profile: &Profile,
    spec: &DesignSpec,
    feedback: &ControllerFile,
    delay_s: f64,
) -> Result<(f64, f64)> {
    let dt = feedback.dt_s();
    let sigma = sniffer_noise_rad(profile);
    let allowed = FEEDFORWARD_NOISE_RATE_SHARE * feedback.limits.rate_rad_s * dt;
    let mut lag = 0.0;
    let mut gain = feedforward_gain(profile, spec, feedback, delay_s, lag)?;
    for _ in 0..6 {
        let fits = |lag: f64| -> Result<bool> {
            Ok(3.0 * gain.abs() * sigma * lag_step_sd(lag, dt)? <= allowed)
        };
        if fits(lag)? {
            break;
        }
        // the least lag that fits, by bisection (the change per sample falls with the lag)
        let (mut lo, mut hi) = (lag, 0.5);
        if !fits(hi)? {
            return Err(ControlAnalysisError::Invalid(format!(
                "the sniffer's noise ({:.3} mrad) through the feed-forward's gain {gain:.3} \
                 moves the command faster than {:.0} % of the flap's rate limit even behind a \
                 0.5 s lag: no feed-forward",
                sigma * 1e3,
                FEEDFORWARD_NOISE_RATE_SHARE * 100.0
            )));
        }
        while hi - lo > 1e-5 {
            let mid = 0.5 * (lo + hi);
            if fits(mid)? {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        lag = hi;
        gain = feedforward_gain(profile, spec, feedback, delay_s, lag)?;
    }
    Ok((gain, lag))
}

/// The feed-forward gain with the least peak closed-loop plunge over [`FEEDFORWARD_BAND_HZ`]
/// (0.1 Hz steps) at the design speed, the feedback in place, the sniffer's reading behind a
/// lag of `lag_s`: the peak is the largest of moduli affine in the gain, so convex in it, and
/// a golden-section search over -10..10 finds it (to 1e-4).
fn feedforward_gain(
    profile: &Profile,
    spec: &DesignSpec,
    feedback: &ControllerFile,
    delay_s: f64,
    lag_s: f64,
) -> Result<f64> {
    let filter = SnifferFeedforward::new(
        FeedforwardGains {
            gain: 1.0,
            delay_s: 0.0,
            lead_s: 0.0,
            lag_s,
        },
        feedback.dt_s(),
    )?;
    let dt = feedback.dt_s();
    let (plant, lm) = plant_at(profile, spec.aero, DESIGN_GUST_MODEL, spec.speed_m_s, dt)?;
    let law = feedback.linear()?;
    let applied = law_applied(feedback)?;
    let io = cf::closed_loop_io(&plant, law.as_ref(), delay_s, &lm.g, applied.as_ref())?;
    let (lo, hi) = FEEDFORWARD_BAND_HZ;
    let n = ((hi - lo) / 0.1).round() as usize;
    // per frequency: the plunge with no feed-forward (a) and per unit of feed-forward (b)
    let mut ab = Vec::with_capacity(n + 1);
    for i in 0..=n {
        let w = TAU * (lo + (hi - lo) * i as f64 / n as f64);
        let lead =
            Complex::new(0.0, w * spec.sniffer_lead_s).exp() * filter.frequency_response(w, dt);
        let a = io.disturbance_response(w, Complex::new(0.0, 0.0))?[H];
        let b = io.disturbance_response(w, lead)?[H] - a;
        ab.push((a, b));
    }
    let peak = |g: f64| {
        ab.iter()
            .map(|(a, b)| (a + b * g).norm())
            .fold(0.0, f64::max)
    };
    let (mut x0, mut x1) = (-10.0f64, 10.0f64);
    let phi = 0.5 * (5f64.sqrt() - 1.0);
    let mut c = x1 - phi * (x1 - x0);
    let mut d = x0 + phi * (x1 - x0);
    while x1 - x0 > 1e-4 {
        if peak(c) < peak(d) {
            x1 = d;
        } else {
            x0 = c;
        }
        c = x1 - phi * (x1 - x0);
        d = x0 + phi * (x1 - x0);
    }
    Ok(0.5 * (x0 + x1))
}

/// How the feedback law's state takes the command applied: an observer's model input column
/// (it predicts with the command sent, the feed-forward's included); `None` for a law that
/// ignores it.
pub fn law_applied(file: &ControllerFile) -> Result<Option<DVector<f64>>> {
    let Some(s) = &file.lqr else {
        return Ok(None);
    };
    let Some(plant) = file.lqr_plant()? else {
        return Ok(None);
    };
    let model = zoh_with_delay(
        &plant.a,
        &plant.b,
        plant.dt_s,
        s.delay_samples as f64 * plant.dt_s,
    )?;
    Ok(Some(model.b.column(0).into_owned()))
}

/// A controller file checked against a profile: its sample rate the rig's.
pub fn check_file(profile: &Profile, file: &ControllerFile) -> Result<()> {
    let profile_hz = profile.rig.sample_rate_hz;
    if (file.sample_rate_hz - profile_hz).abs() > 1e-9 * profile_hz {
        return Err(ControlAnalysisError::SampleRate {
            file_hz: file.sample_rate_hz,
            profile_hz,
        });
    }
    Ok(())
}

/// The closed-loop flutter speed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClosedFlutter {
    pub crossing: Crossing,
    /// the crossing pole's continuous equivalent (just above the crossing)
    pub pole: Option<Pole>,
    /// the loop's delay used, s
    pub delay_s: f64,
}

/// The closed-loop spectral radius at `speed`.
pub fn closed_loop_rho(
    profile: &Profile,
    aero: AeroModel,
    file: &ControllerFile,
    law: Option<&LinearLaw>,
    delay_s: f64,
    speed: f64,
) -> Result<f64> {
    Ok(crate::control::riccati::spectral_radius(&closed_matrix(
        profile, aero, file, law, delay_s, speed,
    )?)?)
}

fn closed_matrix(
    profile: &Profile,
    aero: AeroModel,
    file: &ControllerFile,
    law: Option<&LinearLaw>,
    delay_s: f64,
    speed: f64,
) -> Result<DMatrix<f64>> {
    let (plant, _) = plant_at(profile, aero, GustModel::QuasiSteady, speed, file.dt_s())?;
    Ok(match law {
        Some(l) => analysis::closed_loop(&plant, l, delay_s)?,
        None => zoh_with_delay(&plant.a, &plant.b, plant.dt_s, delay_s)?.a,
    })
}

/// The closed loop's flutter speed over `speeds` (ascending): where its spectral radius first
/// reaches 1, bisected to [`CROSSING_TOL_M_S`]; the frequency from the crossing pole.
pub fn closed_loop_flutter(
    profile: &Profile,
    aero: AeroModel,
    file: &ControllerFile,
    loop_delay_s: f64,
    speeds: &[f64],
) -> Result<ClosedFlutter> {
    check_file(profile, file)?;
    let delay_s = total_delay_s(profile, loop_delay_s);
    let law = file.linear()?;
    let crossing = cf::find_crossing(speeds, CROSSING_TOL_M_S, |u| {
        closed_loop_rho(profile, aero, file, law.as_ref(), delay_s, u)
    })?;
    let pole = match crossing.speed {
        Some(u) => {
            let m = closed_matrix(
                profile,
                aero,
                file,
                law.as_ref(),
                delay_s,
                u + CROSSING_TOL_M_S,
            )?;
            cf::dominant(&cf::poles(&m, file.dt_s())?)
        }
        None => None,
    };
    Ok(ClosedFlutter {
        crossing,
        pole,
        delay_s,
    })
}

/// The closed loop's V-g table: per speed, the structural modes' poles (followed from the
/// open loop's structural modes `start` (continuous, 1/s) at the first speed, then by
/// continuity), `None` where none is left.
pub fn closed_loop_table(
    profile: &Profile,
    aero: AeroModel,
    file: &ControllerFile,
    loop_delay_s: f64,
    speeds: &[f64],
    start: &[Complex<f64>],
) -> Result<Vec<Vec<Option<Pole>>>> {
    check_file(profile, file)?;
    let delay_s = total_delay_s(profile, loop_delay_s);
    let law = file.linear()?;
    let mut reference = start.to_vec();
    let mut rows = Vec::with_capacity(speeds.len());
    for &u in speeds {
        let m = closed_matrix(profile, aero, file, law.as_ref(), delay_s, u)?;
        let poles = cf::poles(&m, file.dt_s())?;
        let row = cf::track_nearest(&reference, &poles);
        for (r, p) in reference.iter_mut().zip(&row) {
            if let Some(p) = p {
                *r = p.s;
            }
        }
        rows.push(row);
    }
    Ok(rows)
}

/// The response at one gust frequency, per rad of gust angle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GustPoint {
    pub frequency_hz: f64,
    pub plunge: Complex<f64>,
    pub pitch: Complex<f64>,
    pub flap: Complex<f64>,
}

/// The gust response open and closed loop.
#[derive(Debug, Clone, PartialEq)]
pub struct GustPrediction {
    pub speed_m_s: f64,
    pub gust: GustModel,
    pub open: Vec<GustPoint>,
    pub closed: Vec<GustPoint>,
    pub open_rho: f64,
    pub closed_rho: f64,
    /// the 1-cos gust: its length (s), the peak plunge per rad of gust open and closed loop
    /// (m), and the closed loop's peak flap (rad)
    pub one_cos_length_s: f64,
    pub one_cos_open_peak_m: f64,
    pub one_cos_closed_peak_m: f64,
    pub one_cos_closed_flap_peak_rad: f64,
    pub delay_s: f64,
}

impl GustPrediction {
    /// The largest plunge per rad over the frequencies, open and closed loop.
    pub fn peak_plunge(&self) -> (f64, f64) {
        let peak = |p: &[GustPoint]| p.iter().map(|q| q.plunge.norm()).fold(0.0, f64::max);
        (peak(&self.open), peak(&self.closed))
    }
}

/// How long the 1-cos gust's response is followed after the gust, s.
pub const ONE_COS_FOLLOW_S: f64 = 10.0;

/// The linear gust response at `speed` with the controller (feedback and sniffer
/// feed-forward) next to the open loop's (the flap held at centre): harmonic gusts at
/// `freqs_hz`, and a 1-cos gust lasting `one_cos_length_s` (by default one period of the open
/// loop's peak plunge frequency among `freqs_hz`; its peak plunge over the gust and
/// [`ONE_COS_FOLLOW_S`] after, on the discrete closed loop). The sniffer reads the gust angle
/// `sniffer_lead_s` ahead of the wing.
#[allow(clippy::too_many_arguments)]
pub fn gust_prediction(
    profile: &Profile,
    aero: AeroModel,
    gust: GustModel,
    file: &ControllerFile,
    speed: f64,
    freqs_hz: &[f64],
    loop_delay_s: f64,
    sniffer_lead_s: f64,
    one_cos_length_s: Option<f64>,
) -> Result<GustPrediction> {
    check_file(profile, file)?;
    if !(sniffer_lead_s.is_finite() && (0.0..=1.0).contains(&sniffer_lead_s)) {
        return Err(ControlAnalysisError::Invalid(format!(
            "the sniffer's lead must be between 0 and 1 s, got {sniffer_lead_s}"
        )));
    }
    if let Some(one_cos_length_s) = one_cos_length_s
        && !(one_cos_length_s.is_finite() && one_cos_length_s > 0.0 && one_cos_length_s <= 60.0)
    {
        return Err(ControlAnalysisError::Invalid(format!(
            "the 1-cos gust's length must be > 0 and at most 60 s, got {one_cos_length_s}"
        )));
    }
    let dt = file.dt_s();
    let delay_s = total_delay_s(profile, loop_delay_s);
    let (plant, lm) = plant_at(profile, aero, gust, speed, dt)?;
    let law = file.linear()?;
    let applied = law_applied(file)?;
    let open = cf::closed_loop_io(&plant, None, delay_s, &lm.g, None)?;
    let closed = cf::closed_loop_io(&plant, law.as_ref(), delay_s, &lm.g, applied.as_ref())?;
    let ff = match &file.feedforward {
        Some(g) => Some(SnifferFeedforward::new(*g, dt)?),
        None => None,
    };
    let fi = lm.flap_index();
    let point = |f: f64, x: &DVector<Complex<f64>>| GustPoint {
        frequency_hz: f,
        plunge: x[H],
        pitch: x[ALPHA],
        flap: x[fi],
    };
    let mut open_pts = Vec::with_capacity(freqs_hz.len());
    let mut closed_pts = Vec::with_capacity(freqs_hz.len());
    for &f in freqs_hz {
        let w = TAU * f;
        open_pts.push(point(
            f,
            &open.disturbance_response(w, Complex::new(0.0, 0.0))?,
        ));
        let u = ff.as_ref().map_or(Complex::new(0.0, 0.0), |ff| {
            ff.frequency_response(w, dt) * Complex::new(0.0, w * sniffer_lead_s).exp()
        });
        closed_pts.push(point(f, &closed.disturbance_response(w, u)?));
    }
    let open_rho = crate::control::riccati::spectral_radius(&open.a)?;
    let closed_rho = crate::control::riccati::spectral_radius(&closed.a)?;
    // by default the 1-cos gust lasts one period of the open loop's peak plunge frequency
    let one_cos_length_s = match one_cos_length_s {
        Some(l) => l,
        None => open_pts
            .iter()
            .max_by(|a, b| a.plunge.norm().total_cmp(&b.plunge.norm()))
            .map_or(1.0, |p| 1.0 / p.frequency_hz),
    };
    let (open_peak, _) = one_cos_peak(&open, None, one_cos_length_s, sniffer_lead_s, H, fi);
    let (closed_peak, flap_peak) =
        one_cos_peak(&closed, ff, one_cos_length_s, sniffer_lead_s, H, fi);
    Ok(GustPrediction {
        speed_m_s: speed,
        gust,
        open: open_pts,
        closed: closed_pts,
        open_rho,
        closed_rho,
        one_cos_length_s,
        one_cos_open_peak_m: open_peak,
        one_cos_closed_peak_m: closed_peak,
        one_cos_closed_flap_peak_rad: flap_peak,
        delay_s,
    })
}

/// The peak |plunge| and |flap| for a 1-cos gust of 1 rad lasting `len_s`, from rest.
fn one_cos_peak(
    io: &ClosedLoopIo,
    mut ff: Option<SnifferFeedforward>,
    len_s: f64,
    lead_s: f64,
    h: usize,
    flap: usize,
) -> (f64, f64) {
    let gust = |t: f64| {
        if (0.0..=len_s).contains(&t) {
            0.5 * (1.0 - (TAU * t / len_s).cos())
        } else {
            0.0
        }
    };
    let dt = io.dt_s;
    let steps = ((len_s + ONE_COS_FOLLOW_S) / dt).ceil() as usize;
    let n = io.a.nrows();
    let mut x = DVector::zeros(n);
    let mut next = DVector::zeros(n);
    let (mut peak_h, mut peak_f) = (0.0f64, 0.0f64);
    for k in 0..steps {
        let t = k as f64 * dt;
        let u = match ff.as_mut() {
            Some(ff) => {
                let m = Measured {
                    sniffer_rad: Some(gust(t + lead_s)),
                    ..Measured::default()
                };
                let u = ff.demand(&m);
                ff.applied(u);
                u
            }
            None => 0.0,
        };
        io.step(&x, gust(t + 0.5 * dt), u, &mut next);
        std::mem::swap(&mut x, &mut next);
        peak_h = peak_h.max(x[h].abs());
        peak_f = peak_f.max(x[flap].abs());
    }
    (peak_h, peak_f)
}
