//! A recording as a console source: play, pause, rate 0.25x to 8x, seek; its markers.

use super::source::{Control, Health, Source, SourceKind, SourceMarker, SourceStatus};
use crate::model::Profile;
use crate::record::{Event, Recording};
use crate::sim::Sample;
use std::path::Path;

/// After a seek, this much signal before the new position is shown again, s.
pub const BACKFILL_S: f64 = 60.0;

pub struct ReplaySource {
    samples: Vec<Sample>,
    profile: Profile,
    name: String,
    model: String,
    markers: Vec<SourceMarker>,
    rate_hz: f64,
    t_first: f64,
    duration_s: f64,
    /// Playback position since the first sample, s.
    position_s: f64,
    next: usize,
    playing: bool,
    rate: f64,
    last_now_s: Option<f64>,
    backfill: bool,
}

impl ReplaySource {
    /// Opens a recording (a truncated one is shown up to where it stops). Errors name the file.
    pub fn open(path: &Path) -> Result<ReplaySource, String> {
        let rec = match Recording::open(path) {
            Ok(r) => r,
            Err(first) => Recording::open_partial(path).map_err(|_| first.to_string())?,
        };
        let profile = rec.profile().map_err(|e| e.to_string())?;
        let samples = rec.read_samples().map_err(|e| e.to_string())?;
        if samples.is_empty() {
            return Err(format!("{}: the recording has no samples", path.display()));
        }
        let model = rec
            .events()
            .iter()
            .find_map(|e| match &e.event {
                Event::ModelChanged { model } => Some(model.aero.label()),
                _ => None,
            })
            .unwrap_or_else(|| "recorded".to_string());
        let markers = rec
            .markers()
            .into_iter()
            .map(|m| SourceMarker {
                t_s: m.t_s,
                note: m.note,
            })
            .collect();
        let t_first = samples[0].t_s;
        let duration_s = samples[samples.len() - 1].t_s - t_first;
        let rate_hz = if duration_s > 0.0 {
            (samples.len() - 1) as f64 / duration_s
        } else {
            profile.rig.sample_rate_hz
        };
        Ok(ReplaySource {
            samples,
            name: path
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_else(|| path.display().to_string()),
            profile,
            model,
            markers,
            rate_hz,
            t_first,
            duration_s,
            position_s: 0.0,
            next: 0,
            playing: true,
            rate: 1.0,
            last_now_s: None,
            backfill: false,
        })
    }

    /// The profile the recording was made with.
    pub fn profile(&self) -> &Profile {
        &self.profile
    }

    fn index_at(&self, position_s: f64) -> usize {
        let t = self.t_first + position_s;
        self.samples.partition_point(|s| s.t_s <= t + 1e-9)
    }
}

impl Source for ReplaySource {
    fn sample_rate_hz(&self) -> f64 {
        self.rate_hz
    }

    fn poll(&mut self, now_s: f64, out: &mut Vec<Sample>) {
        let dt = self.last_now_s.map_or(0.0, |l| (now_s - l).max(0.0));
        self.last_now_s = Some(now_s);
        if self.backfill {
            self.backfill = false;
            let from = self.index_at(self.position_s - BACKFILL_S);
            self.next = self.index_at(self.position_s);
            out.extend_from_slice(&self.samples[from..self.next]);
        }
        if !self.playing {
            return;
        }
        self.position_s = (self.position_s + dt * self.rate).min(self.duration_s);
        let end = self.index_at(self.position_s);
        if end > self.next {
            out.extend_from_slice(&self.samples[self.next..end]);
            self.next = end;
        }
        if self.next >= self.samples.len() {
            self.playing = false;
        }
    }

    fn control(&mut self, control: &Control) -> Result<(), String> {
        match *control {
            Control::SetPlaying(p) => {
                if p && self.next >= self.samples.len() {
                    // At the end: play again from the start.
                    self.position_s = 0.0;
                    self.next = 0;
                }
                self.playing = p;
            }
            Control::SetRate(r) => {
                if !(0.25..=8.0).contains(&r) {
                    return Err(format!("playback rate {r}x is outside 0.25x..8x"));
                }
                self.rate = r;
            }
            Control::Seek(t) => {
                self.position_s = t.clamp(0.0, self.duration_s);
                self.backfill = true;
            }
            _ => return Err("not available in replay".into()),
        }
        Ok(())
    }

    fn status(&self) -> SourceStatus {
        SourceStatus {
            kind: SourceKind::Replay,
            name: self.name.clone(),
            model: self.model.clone(),
            speed_m_s: 0.0,
            plunge_locked: false,
            pitch_locked: false,
            health: Health::Replay {
                position_s: self.position_s,
                duration_s: self.duration_s,
                rate: self.rate,
                playing: self.playing,
            },
        }
    }

    fn markers(&self) -> Vec<SourceMarker> {
        self.markers.clone()
    }
}
